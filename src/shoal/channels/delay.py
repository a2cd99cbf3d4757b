"""A channel that delays what each receiver holds by one constant delay tau.

Two information models (the names a scenario uses):

- ``messages``: a packet carries the sender's navigation state and the time it was
  measured; the receiver, which knows the formation, forms the sender's formation errors
  at that time and holds them (zero-order hold): held_ij(t) = e_j(t - tau), or extrapolates
  the position part with the sent velocity to now (``hold = "first-order"``):
  held_ij,x(t) = e_j,x(t - tau) + tau e_j,v(t - tau). Its own state
  is current.
- ``relative``: the receiver senses the relative state to the neighbour, delayed as a
  whole (ranging): the protocol's term is e_j(t - tau) - e_i(t - tau), its own part
  delayed too.

Before the first packet arrives (t < tau) a receiver holds the sender's errors at t = 0
(the constant initial history of a delay equation). The engine keeps the senders' errors
at every step end and interpolates them at t - tau by a cubic through the four nearest
step ends, fourth order like RK4, which needs steps of at most tau / 3; the certificate is
:mod:`shoal.certify.delay_margin`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numba import njit, prange
from pydantic import BaseModel, Field

from shoal.certify.links import DelayLinks, Hold, Information
from shoal.channels.base import Channel, ChannelFastPath
from shoal.channels.delay_history import HISTORY_POINTS, STEPS_PER_DELAY, DelayHistory, cubic_nodes
from shoal.channels.ideal import IDEAL
from shoal.errors import ScenarioError
from shoal.graph.topology import Topology
from shoal.limits import MAX_DURATION
from shoal.options import STRICT, validated


class DelayOptions(BaseModel):
    """``[channel]`` with ``kind = "delay"``."""

    model_config = STRICT
    delay: float = Field(ge=0, le=MAX_DURATION, allow_inf_nan=False)
    information: Literal["messages", "relative"] = "messages"
    hold: Literal["zero-order", "first-order"] = "zero-order"


def edge_delay_rows(
    rows: list[list[int | float]], n_agents: int
) -> tuple[tuple[int, int, float], ...]:
    """``edge_delays`` as 0-based (sender, receiver, seconds), each row checked.

    Parameters
    ----------
    rows : list of [sender, receiver, seconds]
        The scenario's ``channel.edge_delays`` (agents from 1).
    n_agents : int
        The fleet's size.
    """
    out = []
    seen: dict[tuple[int, int], int] = {}
    for k, row in enumerate(rows):
        where = f"channel.edge_delays[{k}]"
        if len(row) != 3:
            raise ScenarioError(where, f"expected [sender, receiver, seconds], got {row}")
        sender, receiver, seconds = row
        for agent in (sender, receiver):
            if isinstance(agent, bool) or not isinstance(agent, int) or not 1 <= agent <= n_agents:
                raise ScenarioError(where, f"agents are integers 1..{n_agents}, got {agent!r}")
        if sender == receiver:
            raise ScenarioError(where, f"agent {sender} cannot hear itself")
        if not (isinstance(seconds, int | float) and 0 <= seconds <= MAX_DURATION):
            raise ScenarioError(
                where, f"the delay must be in [0, {MAX_DURATION:g}] s, got {seconds!r}"
            )
        if (sender, receiver) in seen:
            raise ScenarioError(
                where,
                f"edge {sender} -> {receiver} already has a delay in "
                f"channel.edge_delays[{seen[sender, receiver]}]: one row per edge",
            )
        seen[sender, receiver] = k
        out.append((sender - 1, receiver - 1, float(seconds)))
    return tuple(out)


@njit(cache=True, nogil=True, inline="always")
def delay_heard(ex, ev, state, t):
    """What each receiver holds at stage time t: :meth:`Delay.heard`, compiled.

    The cubic through the four step ends nearest t - tau (the same nodes and the same
    order of operations as :meth:`DelayHistory.at`); per sender for ``messages``, per edge
    for ``relative``.

    Parameters
    ----------
    ex, ev : (B, N, A)
        Every agent's current errors.
    state : tuple
        :meth:`DelayHistory.compiled_state`.
    t : float
        The stage time (s).
    """
    times, values, count, flags, senders, receivers, held, per_edge = state
    tau = flags[0]
    s = t - tau
    if s > 0.0:
        lo, m, weights = cubic_nodes(times, count[0], s)
    else:  # the constant initial history: the errors at t = 0
        lo, m, weights = 0, 1, np.ones(HISTORY_POINTS)
    n_batch, n_agents, n_axes = ex.shape
    for b in range(n_batch):
        for j in prange(n_agents):
            for a in range(n_axes):
                px = 0.0
                pv = 0.0
                for q in range(m):
                    px += weights[q] * values[lo + q, 0, b, j, a]
                    pv += weights[q] * values[lo + q, 1, b, j, a]
                if flags[1] != 0.0:  # first-order: the sent position moved on
                    px = px + tau * pv
                held[0, b, j, a] = px
                held[1, b, j, a] = pv
    if flags[2] == 0.0:
        return held[0], held[1]
    for b in range(n_batch):
        for e in prange(senders.size):
            i, j = receivers[e], senders[e]
            for a in range(n_axes):
                per_edge[0, b, e, a] = held[0, b, j, a] - held[0, b, i, a] + ex[b, i, a]
                per_edge[1, b, e, a] = held[1, b, j, a] - held[1, b, i, a] + ev[b, i, a]
    return per_edge[0], per_edge[1]


@njit(cache=True, nogil=True, inline="always")
def delay_record(t, ex, ev, state):
    """Keep the errors at a step end: :meth:`DelayHistory.add`, compiled.

    Parameters
    ----------
    t : float
        The step end (s).
    ex, ev : (B, N, A)
        The errors there.
    state : tuple
        :meth:`DelayHistory.compiled_state`.
    """
    times, values, count = state[0], state[1], state[2]
    n = count[0]
    times[n] = t
    values[n, 0] = ex
    values[n, 1] = ev
    count[0] = n + 1


@dataclass(frozen=True)
class Delay(Channel):
    """Links that deliver every packet after ``delay`` seconds (module docstring).

    Attributes
    ----------
    delay : float
        tau (s), at least 0.
    information : Information
        What a packet carries.
    hold : Hold
        ``zero-order`` or ``first-order`` (certified by the proven age bound, not by the exact
        margin).
    """

    delay: float
    information: Information = Information.MESSAGES
    hold: Hold = Hold.ZERO_ORDER

    #: The registry name.
    kind = "delay"

    @classmethod
    def from_scenario(cls, options: dict, context: Any) -> Delay:
        """One delay for every edge, from a ``[channel]`` table (:meth:`Channel.from_scenario`).

        Per-edge and propagation delays are their own kind, ``edge-delay``
        (:class:`~shoal.channels.edge_delay.EdgeDelay`).
        """
        for key in ("edge_delays", "sound_speed"):
            if key in options:
                raise ScenarioError(
                    f"channel.{key}",
                    'per-edge and propagation delays are kind = "edge-delay"; '
                    'kind = "delay" is one delay for every edge',
                )
        spec = validated(DelayOptions, options, "channel")
        return cls(spec.delay, Information(spec.information), Hold(spec.hold))

    def memoryless(self) -> bool:
        """Whether what is heard depends only on the present (a delay of zero)."""
        return self.delay == 0.0

    def max_step(self) -> float | None:
        """The longest RK4 step the interpolation allows (None: any), in seconds."""
        return None if self.delay == 0.0 else self.delay / STEPS_PER_DELAY

    def links(self, topology: Topology) -> DelayLinks:
        """The delay, information and hold (:meth:`Channel.links`)."""
        return DelayLinks(self.kind, self.describe(), self.delay, self.information, self.hold)

    def memory_parts(
        self, steps: int, duration: float, agents: int, axes: int, edges: int, outputs: int
    ) -> dict[str, int]:
        """The senders' past errors at every step end (:meth:`Channel.memory_parts`)."""
        return {"delay history": 16 * steps * agents * axes} if self.delay > 0 else {}

    def history(
        self,
        ex: np.ndarray,
        ev: np.ndarray,
        edges: Any,
        position: np.ndarray | None = None,
        velocity: np.ndarray | None = None,
    ) -> DelayHistory | None:
        """The errors from t = 0 on; None for no delay (:meth:`Channel.history`)."""
        return None if self.delay == 0.0 else DelayHistory(ex, ev)

    def heard(
        self,
        ex: np.ndarray,
        ev: np.ndarray,
        edges: Any,
        t: float = 0.0,
        history: DelayHistory | None = None,
    ) -> tuple[np.ndarray | None, np.ndarray | None]:
        """The senders' errors ``delay`` ago, interpolated (:meth:`Channel.heard`)."""
        if history is None:
            return None, None
        if np.ndim(t) == 0:
            dx, dv = history.at(float(t) - self.delay)
        else:  # the output times of a time-stacked state (the commands after the run)
            past = [history.at(float(s) - self.delay) for s in np.asarray(t)]
            dx, dv = np.stack([p[0] for p in past]), np.stack([p[1] for p in past])
        if self.hold == Hold.FIRST_ORDER:  # the sent position moved on with the sent velocity
            dx = dx + self.delay * dv
        senders = edges.senders
        if self.information == Information.MESSAGES:
            return dx[..., senders, :], dv[..., senders, :]
        receivers = edges.receivers
        return (
            dx[..., senders, :] - dx[..., receivers, :] + ex[..., receivers, :],
            dv[..., senders, :] - dv[..., receivers, :] + ev[..., receivers, :],
        )

    def fast_path(self) -> ChannelFastPath:
        """The compiled twin: the cubic of the history, read and written in the loop.

        A delay of zero holds the present: the ideal channel's twin.
        """
        if self.delay == 0.0:
            return IDEAL.fast_path()
        return ChannelFastPath(
            "delay",
            delay_heard,
            None,
            per_edge=self.information == Information.RELATIVE,
            record=delay_record,
            bind=lambda history, steps, edges: history.compiled_state(
                steps, edges, self.delay, self.hold, self.information
            ),
        )

    def knots(self, duration: float) -> np.ndarray:
        """Times the channel adds to the step grid (none) (:meth:`Channel.knots`)."""
        return np.empty(0)

    def describe(self) -> str:
        """One line for summaries."""
        return f"delay {self.delay:g} s ({self.information}, {self.hold} hold)"
