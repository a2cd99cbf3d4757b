"""Delays that differ from edge to edge, or follow the distance between the vehicles.

``kind = "edge-delay"``, with ``edge_delays`` (a delay per listed edge, ``delay`` for the rest) or
``sound_speed`` (the propagation delay): edge e (receiver i, sender j) holds what j measured
tau_e(t) ago, with

    tau_e(t) = delay_e + |p_i - p_j| / sound_speed   (the second term with ``sound_speed``),

the distance taken at the last step end before t (quasi-static: the vehicles move by
v tau in the packet's flight, a relative error of v / sound_speed, about 1e-3, on tau).
Information models and the hold as for one uniform delay
(:mod:`shoal.channels.delay`); the past is interpolated by the same cubic, per edge
(:mod:`shoal.channels.edge_delay_history`). Delays shorter than three steps read the last four
step ends by extrapolation (propagation over a few metres takes milliseconds).

The certificate is the proven age bound (:mod:`shoal.certify.age_tolerance`): every delay below h*
keeps the fleet stable, so per-edge delays are proven when the longest is below h*, and
propagation delays for every spacing below sound_speed (h* - the longest constant part).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, Field

from shoal.certify.links import EdgeDelayLinks, Hold, Information
from shoal.channels.base import Channel
from shoal.channels.delay import edge_delay_rows
from shoal.channels.delay_history import STEPS_PER_DELAY
from shoal.channels.edge_delay_history import EdgeDelayHistory
from shoal.errors import ScenarioError
from shoal.graph.topology import Topology
from shoal.limits import MAX_DURATION
from shoal.options import STRICT, validated


class EdgeDelayOptions(BaseModel):
    """``[channel]`` with ``kind = "edge-delay"``."""

    model_config = STRICT
    delay: float = Field(default=0.0, ge=0, le=MAX_DURATION, allow_inf_nan=False)
    information: Literal["messages", "relative"] = "messages"
    hold: Literal["zero-order"] = "zero-order"
    edge_delays: list[list[int | float]] | None = None
    #: At least 1 m/s: the model takes the vehicles' speed as small beside it (water: 1500).
    sound_speed: float | None = Field(default=None, ge=1.0, le=1e6, allow_inf_nan=False)


@dataclass(frozen=True)
class EdgeDelay(Channel):
    """Per-edge and propagation delays (module docstring).

    Attributes
    ----------
    delay : float
        The constant delay of every edge not listed (s).
    edge_delays : tuple of (int, int, float)
        0-based (sender, receiver, seconds) of the listed edges.
    sound_speed : float or None
        With it, each edge adds its distance over it (m/s).
    information : Information
        What a packet carries.
    hold : Hold
        ``zero-order`` (the only hold certified and simulated per edge).
    """

    delay: float = 0.0
    edge_delays: tuple[tuple[int, int, float], ...] = ()
    sound_speed: float | None = None
    information: Information = Information.MESSAGES
    hold: Hold = Hold.ZERO_ORDER

    #: The registry name.
    kind = "edge-delay"

    @classmethod
    def from_scenario(cls, options: dict, context: Any) -> EdgeDelay:
        """Build from a ``[channel]`` table (:meth:`Channel.from_scenario`).

        ``delay`` (0 by default) is the constant part of every edge not listed in
        ``edge_delays``; ``sound_speed`` adds each edge's distance over it.
        """
        spec = validated(EdgeDelayOptions, options, "channel")
        if spec.edge_delays is None and spec.sound_speed is None:
            raise ScenarioError(
                "channel.edge_delays",
                'required, or sound_speed (one delay for every edge is kind = "delay")',
            )
        rows = edge_delay_rows(spec.edge_delays or [], context.n_agents)
        return cls(spec.delay, rows, spec.sound_speed, Information(spec.information))

    def constant_delays(self, senders: np.ndarray, receivers: np.ndarray) -> np.ndarray:
        """Each edge's constant part (s), (edge,); a listed pair must be an edge.

        Parameters
        ----------
        senders, receivers : numpy.ndarray
            0-based ends of every edge of the graph.
        """
        out = np.full(senders.size, float(self.delay))
        index = {
            (int(j), int(i)): e for e, (j, i) in enumerate(zip(senders, receivers, strict=True))
        }
        for k, (j, i, seconds) in enumerate(self.edge_delays):
            if (j, i) not in index:
                raise ScenarioError(
                    f"channel.edge_delays[{k}]",
                    f"agent {i + 1} does not hear agent {j + 1}: no such edge in the topology",
                )
            out[index[(j, i)]] = seconds
        return out

    def delays_at(self, edges: Any, position: np.ndarray | None) -> np.ndarray:
        """tau_e (s) of every edge, (..., edge): the constant part plus the flight time.

        Parameters
        ----------
        edges : EdgeList
            The graph's edges.
        position : numpy.ndarray or None
            The positions the flight time is measured at, (..., agent, axis).
        """
        tau = self.constant_delays(edges.senders, edges.receivers)
        if self.sound_speed is None or position is None:
            return tau
        gap = position[..., edges.senders, :] - position[..., edges.receivers, :]
        return tau + np.sqrt((gap**2).sum(axis=-1)) / self.sound_speed

    def links(self, topology: Topology) -> EdgeDelayLinks:
        """The longest constant delay on this graph (:meth:`Channel.links`).

        A listed edge that is not one of the graph's is refused here.
        """
        receivers, senders, _ = topology.edges
        longest = float(self.constant_delays(senders, receivers).max(initial=0.0))
        return EdgeDelayLinks(
            self.kind, self.describe(), self.information, longest, self.sound_speed
        )

    def memory_parts(
        self, steps: int, duration: float, agents: int, axes: int, edges: int, outputs: int
    ) -> dict[str, int]:
        """The senders' past errors at every step end (:meth:`Channel.memory_parts`)."""
        return {"delay history": 16 * steps * agents * axes}

    def memoryless(self) -> bool:
        """Never: what is heard is the past."""
        return False

    def max_step(self) -> float | None:
        """The longest step: a third of the shortest positive constant delay (None: any)."""
        values = [self.delay, *(d for _, _, d in self.edge_delays)]
        positive = [v for v in values if v > 0]
        return min(positive) / STEPS_PER_DELAY if positive else None

    def knots(self, duration: float) -> np.ndarray:
        """Times the channel adds to the step grid (none) (:meth:`Channel.knots`)."""
        return np.empty(0)

    def history(
        self,
        ex: np.ndarray,
        ev: np.ndarray,
        edges: Any,
        position: np.ndarray | None = None,
        velocity: np.ndarray | None = None,
    ) -> EdgeDelayHistory:
        """A fresh history from the errors (and positions) at t = 0 (:meth:`Channel.history`)."""
        self.constant_delays(edges.senders, edges.receivers)
        return EdgeDelayHistory(ex, ev, position, keep_positions=self.sound_speed is not None)

    def heard(
        self,
        ex: np.ndarray,
        ev: np.ndarray,
        edges: Any,
        t: float | np.ndarray = 0.0,
        history: EdgeDelayHistory | None = None,
    ) -> tuple[np.ndarray | None, np.ndarray | None]:
        """Each sender's errors its edge's delay ago, interpolated (:meth:`Channel.heard`)."""
        if history is None:
            return None, None
        if np.ndim(t) == 0:
            return self._heard_at(ex, ev, edges, float(t), history)
        parts = [
            self._heard_at(ex[k], ev[k], edges, float(s), history)
            for k, s in enumerate(np.asarray(t))
        ]
        return np.stack([p[0] for p in parts]), np.stack([p[1] for p in parts])

    def _heard_at(
        self, ex: np.ndarray, ev: np.ndarray, edges: Any, t: float, history: EdgeDelayHistory
    ) -> tuple[np.ndarray, np.ndarray]:
        tau = self.delays_at(edges, history.position_before(t))
        dx, dv = history.at(t - tau, edges.senders)
        if self.information == Information.MESSAGES:
            return dx, dv
        receivers = edges.receivers
        rx, rv = history.at(t - tau, receivers)
        return dx - rx + ex[..., receivers, :], dv - rv + ev[..., receivers, :]

    def describe(self) -> str:
        """One line for summaries."""
        text = f"delay {self.delay:g} s"
        if self.edge_delays:
            text += f", {len(self.edge_delays)} edge(s) their own"
        if self.sound_speed is not None:
            text += f", plus distance / {self.sound_speed:g} m/s"
        return text + f" ({self.information}, {self.hold} hold)"
