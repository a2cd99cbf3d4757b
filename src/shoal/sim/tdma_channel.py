"""Time-slotted acoustic links (TDMA): each vehicle broadcasts in its slot, once per round.

Acoustic modems share the water by time slots: with N vehicles and a slot of length T_s a
round lasts N T_s, and every vehicle is heard once per round. The slot length is given
(``slot``) or follows from the packet (``packet_bytes`` at ``bit_rate`` bits per second, plus
a ``guard`` time). Vehicle ``order[k]`` sends at the start of slot k of every round; every
receiver keeps the last packet it got from each sender (zero-order hold). Information is
``messages`` (the packet carries the sender's navigation state, the receiver forms its
formation errors at the send time; its own state is current) or ``relative`` (in the
sender's slot each receiver senses the relative state to it, and holds that until the next
round: its own part is held too). At t = 0 every receiver holds every sender's initial
errors.

The slot starts are step-grid knots, so RK4 steps never straddle an update and integrate the
piecewise-constant held values exactly at its order; the certificate is
:mod:`shoal.tdma_certificate` (the monodromy over one round).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, Field

from shoal.errors import ScenarioError
from shoal.limits import MAX_DURATION
from shoal.options import STRICT, validated

#: Most slot starts a run may have (each is a step-grid knot).
MAX_SLOTS = 2_000_000


class TdmaOptions(BaseModel):
    """``[channel]`` with ``kind = "tdma"``."""

    model_config = STRICT
    slot: float | None = Field(default=None, gt=0, le=MAX_DURATION, allow_inf_nan=False)
    packet_bytes: int | None = Field(default=None, gt=0, le=1_000_000)
    bit_rate: float | None = Field(default=None, gt=0, le=1e9, allow_inf_nan=False)
    guard: float = Field(default=0.0, ge=0, le=MAX_DURATION, allow_inf_nan=False)
    order: list[int] | None = None
    information: Literal["messages", "relative"] = "messages"
    hold: Literal["zero-order"] = "zero-order"


class TdmaHistory:
    """What each edge's receiver last got from its sender, and every packet of the run.

    Per edge e (receiver i, sender j) it holds e_j at j's last slot (``messages``) or the
    relative errors e_j - e_i sensed then (``relative``).

    Parameters
    ----------
    ex, ev : numpy.ndarray
        The errors at t = 0, (..., agent, axis): what every receiver holds at first.
    channel : Tdma
        The channel (its slot, order and information model).
    edges : EdgeList
        The graph's edges.
    """

    def __init__(self, ex: np.ndarray, ev: np.ndarray, channel: Tdma, edges: Any) -> None:
        self.channel = channel
        self.senders = edges.senders
        self.receivers = np.repeat(np.arange(edges.n_agents), np.diff(edges.indptr))
        self.first = (self._sensed(ex), self._sensed(ev))
        self.held = (self.first[0].copy(), self.first[1].copy())
        self.packets: list[tuple[float, np.ndarray, np.ndarray, np.ndarray]] = []

    def _sensed(self, e: np.ndarray, edges: np.ndarray | None = None) -> np.ndarray:
        """Per edge (all, or ``edges``): e_j, or e_j - e_i for relative information."""
        index = slice(None) if edges is None else edges
        value = e[..., self.senders[index], :]
        if self.channel.information == "relative":
            value = value - e[..., self.receivers[index], :]
        return np.array(value, dtype=float)

    def add(self, t: float, ex: np.ndarray, ev: np.ndarray) -> None:
        """At a step end that starts a slot, the slot's sender is heard by its receivers.

        Parameters
        ----------
        t : float
            The step end (s).
        ex, ev : numpy.ndarray
            Every agent's errors there, (..., agent, axis).
        """
        sender = self.channel.sender_at(t)
        if sender is None:
            return
        edges = np.flatnonzero(self.senders == sender)
        px, pv = self._sensed(ex, edges), self._sensed(ev, edges)
        self.held[0][..., edges, :] = px
        self.held[1][..., edges, :] = pv
        self.packets.append((t, edges, px, pv))

    def held_at(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """What was held at each of ``times`` (the output times, after the run).

        Parameters
        ----------
        times : numpy.ndarray
            Non-decreasing times (s), (T,).

        Returns
        -------
        hx, hv : numpy.ndarray
            (T, ..., edge, axis) each.
        """
        hx, hv = self.first[0].copy(), self.first[1].copy()
        out_x, out_v = [], []
        k = 0
        for t in np.asarray(times, dtype=float):
            while k < len(self.packets) and self.packets[k][0] <= t + 1e-12:
                _, edges, px, pv = self.packets[k]
                hx[..., edges, :], hv[..., edges, :] = px, pv
                k += 1
            out_x.append(hx.copy())
            out_v.append(hv.copy())
        return np.stack(out_x), np.stack(out_v)


@dataclass(frozen=True)
class Tdma:
    """Broadcast slots, one per vehicle per round (module docstring).

    Attributes
    ----------
    slot : float
        The slot length T_s (s).
    order : tuple of int
        0-based: ``order[k]`` sends in slot k of every round.
    information : str
        ``messages`` or ``relative``.
    """

    slot: float
    order: tuple[int, ...]
    information: str = "messages"

    #: The registry name.
    kind = "tdma"

    @property
    def round(self) -> float:
        """The round length N T_s (s): how often each vehicle is heard."""
        return self.slot * len(self.order)

    @classmethod
    def from_scenario(cls, options: dict, context: Any) -> Tdma:
        """Build from a ``[channel]`` table (without its ``kind`` key).

        Parameters
        ----------
        options : dict
            The ``[channel]`` table without its ``kind`` key.
        context : BuildContext
            Fleet size, axes, duration and environment.
        """
        spec = validated(TdmaOptions, options, "channel")
        n = context.n_agents
        if spec.slot is not None:
            if spec.packet_bytes is not None or spec.bit_rate is not None:
                raise ScenarioError(
                    "channel.slot", "give slot or packet_bytes and bit_rate, not both"
                )
            slot = spec.slot + spec.guard
        elif spec.packet_bytes is not None and spec.bit_rate is not None:
            slot = 8.0 * spec.packet_bytes / spec.bit_rate + spec.guard
        else:
            raise ScenarioError(
                "channel.slot", "required (or packet_bytes and bit_rate, from which it follows)"
            )
        order = list(range(1, n + 1)) if spec.order is None else spec.order
        if sorted(order) != list(range(1, n + 1)):
            raise ScenarioError(
                "channel.order",
                f"must be a permutation of 1..{n} (each vehicle one slot), got {order}",
            )
        if context.duration / slot > MAX_SLOTS:
            raise ScenarioError(
                "channel.slot",
                f"{context.duration / slot:.3g} slots in the run, more than {MAX_SLOTS} (each is a step)",
            )
        return cls(slot, tuple(k - 1 for k in order), spec.information)

    def sender_at(self, t: float) -> int | None:
        """The vehicle whose slot starts at ``t`` (None when no slot starts there).

        Parameters
        ----------
        t : float
            A time (s).
        """
        k = round(t / self.slot)
        if abs(t - k * self.slot) > 1e-9 * max(self.slot, 1.0):
            return None
        return self.order[k % len(self.order)]

    def max_step(self) -> float | None:
        """Any step: the slot starts are knots of the step grid."""
        return None

    def knots(self, duration: float) -> np.ndarray:
        """Every slot start inside the run (s).

        Parameters
        ----------
        duration : float
            The run's duration (s).
        """
        count = int(np.floor(duration / self.slot + 1e-9))
        return np.arange(1, count + 1) * self.slot

    def certify(
        self, K1: np.ndarray, K2: np.ndarray, topology: Any, eigenvalues: Any, stable: Any
    ) -> Any:
        """Stability over the slots from the round's monodromy (:mod:`shoal.tdma_certificate`).

        Parameters
        ----------
        K1, K2 : numpy.ndarray
            The gains.
        topology : Topology
            The communication graph.
        eigenvalues : numpy.ndarray or None
            The non-zero Laplacian eigenvalues (unused).
        stable : bool or None
            Theorem 1's stability over ideal links (unused).
        """
        from shoal.channel_certificate import tdma_certificate

        return tdma_certificate(self, K1, K2, topology, eigenvalues, stable)

    def history(self, ex: np.ndarray, ev: np.ndarray, edges: Any) -> TdmaHistory:
        """The run's held packets, starting from the initial errors.

        Parameters
        ----------
        ex, ev : numpy.ndarray
            The errors at t = 0, (..., agent, axis).
        edges : EdgeList
            The graph's edges.
        """
        return TdmaHistory(ex, ev, self, edges)

    def heard(
        self,
        ex: np.ndarray,
        ev: np.ndarray,
        edges: Any,
        t: float | np.ndarray = 0.0,
        history: TdmaHistory | None = None,
    ) -> tuple[np.ndarray | None, np.ndarray | None]:
        """The last packet each edge's receiver got from its sender, (..., edge, axis) each.

        Parameters
        ----------
        ex, ev : numpy.ndarray
            Every agent's current errors, (..., agent, axis).
        edges : EdgeList
            The graph's edges.
        t : float or numpy.ndarray
            The time (s), or the output times of a time-stacked state.
        history : TdmaHistory or None
            The run's packets (None: before the run, the current errors).
        """
        if history is None:
            return None, None
        hx, hv = history.held if np.ndim(t) == 0 else history.held_at(np.asarray(t))
        if self.information == "messages":
            return hx, hv
        # the protocol forms held - e_i(t): add the receiver's current errors back
        return hx + ex[..., history.receivers, :], hv + ev[..., history.receivers, :]

    def describe(self) -> str:
        """One line for summaries."""
        return f"tdma slot {self.slot:g} s, round {self.round:g} s ({self.information})"
