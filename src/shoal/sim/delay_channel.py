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
:mod:`shoal.delay_margin`.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, Field

from shoal.errors import ScenarioError
from shoal.limits import MAX_DURATION
from shoal.options import STRICT, validated

#: Step ends the interpolation reads (a cubic).
HISTORY_POINTS = 4
#: Steps per delay at least (the interpolation's four nodes must all be in the past).
STEPS_PER_DELAY = 3


class DelayOptions(BaseModel):
    """``[channel]`` with ``kind = "delay"``."""

    model_config = STRICT
    delay: float | None = Field(default=None, ge=0, le=MAX_DURATION, allow_inf_nan=False)
    information: Literal["messages", "relative"] = "messages"
    hold: Literal["zero-order", "first-order"] = "zero-order"
    edge_delays: list[list[int | float]] | None = None
    sound_speed: float | None = Field(default=None, gt=0, le=1e6, allow_inf_nan=False)


def _edge_delays(
    rows: list[list[int | float]], n_agents: int
) -> tuple[tuple[int, int, float], ...]:
    """``edge_delays`` as 0-based (sender, receiver, seconds), each row checked."""
    out = []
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
        out.append((sender - 1, receiver - 1, float(seconds)))
    return tuple(out)


class DelayHistory:
    """The senders' formation errors at past step ends, interpolated at any past time.

    Parameters
    ----------
    ex, ev : numpy.ndarray
        The errors at t = 0, (..., agent, axis); they are also the history before it.
    """

    def __init__(self, ex: np.ndarray, ev: np.ndarray) -> None:
        self.first = (ex, ev)
        self.times: list[float] = [0.0]
        self.values: list[tuple[np.ndarray, np.ndarray]] = [(ex, ev)]

    def add(
        self, t: float, ex: np.ndarray, ev: np.ndarray, position: np.ndarray | None = None,
        velocity: np.ndarray | None = None,
    ) -> None:  # fmt: skip
        """Remember the errors at a step end.

        All of them are kept: the commands at the output times are formed from this
        history after the run (about 32 bytes per agent and axis per step).

        Parameters
        ----------
        t : float
            The step end (s).
        ex, ev : numpy.ndarray
            The errors there, (..., agent, axis).
        position, velocity : numpy.ndarray, optional
            The vehicles' states there (unused: a constant delay needs only the errors).
        """
        self.times.append(t)
        self.values.append((ex, ev))

    def at(self, s: float) -> tuple[np.ndarray, np.ndarray]:
        """The errors at time ``s`` (s): the initial ones before 0, else the cubic.

        Parameters
        ----------
        s : float
            A past time (s), at most the last step end.
        """
        if s <= 0.0:
            return self.first
        k = bisect.bisect_right(self.times, s) - 1
        lo = min(max(k - 1, 0), max(len(self.times) - HISTORY_POINTS, 0))
        nodes = self.times[lo : lo + HISTORY_POINTS]
        weights = [
            np.prod([(s - b) / (a - b) for b in nodes if b != a]) if len(nodes) > 1 else 1.0
            for a in nodes
        ]
        picked = self.values[lo : lo + HISTORY_POINTS]
        ex = sum(w * v[0] for w, v in zip(weights, picked, strict=True))
        ev = sum(w * v[1] for w, v in zip(weights, picked, strict=True))
        return ex, ev


@dataclass(frozen=True)
class Delay:
    """Links that deliver every packet after ``delay`` seconds (module docstring).

    Attributes
    ----------
    delay : float
        tau (s), at least 0.
    information : str
        ``messages`` or ``relative``.
    hold : str
        ``zero-order`` or ``first-order`` (certified by the proven age bound, not by the exact
        margin).
    """

    delay: float
    information: str = "messages"
    hold: str = "zero-order"

    #: The registry name.
    kind = "delay"

    @classmethod
    def from_scenario(cls, options: dict, context: Any) -> Any:
        """Build from a ``[channel]`` table (without its ``kind`` key).

        With ``edge_delays`` or ``sound_speed`` the delays differ from edge to edge: an
        :class:`~shoal.sim.edge_delay_channel.EdgeDelay` (``delay``, 0 by default, is then
        every other edge's constant part).

        Parameters
        ----------
        options : dict
            The ``[channel]`` table without its ``kind`` key.
        context : BuildContext
            Fleet size, axes, duration and environment.
        """
        spec = validated(DelayOptions, options, "channel")
        if spec.edge_delays is not None or spec.sound_speed is not None:
            if spec.hold != "zero-order":
                raise ScenarioError(
                    "channel.hold",
                    'per-edge and propagation delays take hold = "zero-order" only',
                )
            from shoal.sim.edge_delay_channel import EdgeDelay

            rows = _edge_delays(spec.edge_delays or [], context.n_agents)
            return EdgeDelay(spec.delay or 0.0, rows, spec.sound_speed, spec.information)
        if spec.delay is None:
            raise ScenarioError(
                "channel.delay", "required (or edge_delays, or sound_speed for propagation)"
            )
        return cls(spec.delay, spec.information, spec.hold)

    def memoryless(self) -> bool:
        """Whether what is heard depends only on the present (a delay of zero)."""
        return self.delay == 0.0

    def max_step(self) -> float | None:
        """The longest RK4 step the interpolation allows (None: any), in seconds."""
        return None if self.delay == 0.0 else self.delay / STEPS_PER_DELAY

    def certify(
        self, K1: np.ndarray, K2: np.ndarray, topology: Any, eigenvalues: Any, stable: Any
    ) -> Any:
        """The exact delay margin and the verdict at this delay (:mod:`shoal.delay_margin`).

        Parameters
        ----------
        K1, K2 : numpy.ndarray
            The gains.
        topology : Topology
            The communication graph.
        eigenvalues : numpy.ndarray or None
            The non-zero Laplacian eigenvalues (None above the dense limit).
        stable : bool or None
            Theorem 1's stability (without delay).
        """
        from shoal.channel_certificate import delay_certificate

        return delay_certificate(self, K1, K2, topology, eigenvalues, stable)

    def history(
        self, ex: np.ndarray, ev: np.ndarray, edges: Any, position: np.ndarray | None = None,
        velocity: np.ndarray | None = None,
    ) -> DelayHistory | None:  # fmt: skip
        """A fresh history starting from the errors at t = 0 (None for no delay).

        Parameters
        ----------
        ex, ev : numpy.ndarray
            The errors at t = 0, (..., agent, axis).
        edges : EdgeList
            The graph's edges (unused: the history is per sender).
        position, velocity : numpy.ndarray, optional
            The vehicles' states at t = 0 (unused).
        """
        return None if self.delay == 0.0 else DelayHistory(ex, ev)

    def heard(
        self,
        ex: np.ndarray,
        ev: np.ndarray,
        edges: Any,
        t: float = 0.0,
        history: DelayHistory | None = None,
    ) -> tuple[np.ndarray | None, np.ndarray | None]:
        """What each edge's receiver holds of its sender at ``t``, (..., edge, axis) each.

        Parameters
        ----------
        ex, ev : numpy.ndarray
            Every agent's current errors, (..., agent, axis).
        edges : EdgeList
            The graph's edges.
        t : float
            The time (s).
        history : DelayHistory or None
            The run's history (None: no delay, the current errors).
        """
        if history is None:
            return None, None
        if np.ndim(t) == 0:
            dx, dv = history.at(float(t) - self.delay)
        else:  # the output times of a time-stacked state (the commands after the run)
            past = [history.at(float(s) - self.delay) for s in np.asarray(t)]
            dx, dv = np.stack([p[0] for p in past]), np.stack([p[1] for p in past])
        if self.hold == "first-order":  # the sent position moved on with the sent velocity
            dx = dx + self.delay * dv
        senders = edges.senders
        if self.information == "messages":
            return dx[..., senders, :], dv[..., senders, :]
        receivers = edges.receivers
        return (
            dx[..., senders, :] - dx[..., receivers, :] + ex[..., receivers, :],
            dv[..., senders, :] - dv[..., receivers, :] + ev[..., receivers, :],
        )

    def knots(self, duration: float) -> np.ndarray:
        """Times the channel adds to the step grid (none).

        Parameters
        ----------
        duration : float
            The run's duration (s).
        """
        return np.empty(0)

    def describe(self) -> str:
        """One line for summaries."""
        return f"delay {self.delay:g} s ({self.information}, {self.hold} hold)"
