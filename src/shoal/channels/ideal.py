"""Ideal links (the paper's assumption): every receiver holds every sender's current errors."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit
from pydantic import BaseModel

from shoal.certify.links import DelayLinks
from shoal.channels.base import Channel, ChannelFastPath
from shoal.graph.topology import Topology
from shoal.options import STRICT, validated


@njit(cache=True, nogil=True, inline="always")
def ideal_heard(ex, ev, channel_state, t):
    """Every receiver holds the senders' current errors.

    Parameters
    ----------
    ex, ev : (B, N, A)
        The senders' current errors.
    channel_state : tuple
        The channel's state arrays (none for ideal links).
    t : float
        The stage time (s); unused.
    """
    return ex, ev


class IdealOptions(BaseModel):
    """``[channel]`` with ``kind = "ideal"``: no options."""

    model_config = STRICT


@dataclass(frozen=True)
class Ideal(Channel):
    """Instant, lossless, continuous links (the paper's assumption)."""

    #: The registry name.
    kind = "ideal"

    @classmethod
    def from_scenario(cls, options: dict, context: Any) -> Ideal:
        """Build from a ``[channel]`` table (:meth:`Channel.from_scenario`): no options."""
        validated(IdealOptions, options, "channel")
        return IDEAL

    def heard(
        self,
        ex: np.ndarray,
        ev: np.ndarray,
        edges: Any,
        t: float | np.ndarray = 0.0,
        history: Any = None,
    ) -> tuple[np.ndarray | None, np.ndarray | None]:
        """The senders' own current values (``None, None``; :meth:`Channel.heard`)."""
        return None, None

    def links(self, topology: Topology) -> DelayLinks:
        """No delay; the delay margin of messages beside Theorem 1 (:meth:`Channel.links`).

        The whole-system analysis is skipped: over ideal links the margin is a bonus, and it
        costs seconds at 12 agents.
        """
        return DelayLinks(self.kind, self.describe(), whole_system=False)

    def fast_path(self) -> ChannelFastPath:
        """The compiled twin: holds nothing of its own."""
        return ChannelFastPath("ideal", ideal_heard, np.empty(0), holds_own=True)

    def describe(self) -> str:
        """One line for summaries."""
        return "ideal (instant, lossless, continuous)"


#: The default channel.
IDEAL = Ideal()
