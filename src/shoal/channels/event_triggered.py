"""Event-triggered broadcasts: a vehicle sends only when its own error has drifted.

``kind = "event-triggered"``: vehicle j broadcasts its formation errors (e_jx, e_jv) at a
step end t when its position error has moved by at least ``threshold`` (m) from the one it
last sent, |e_jx(t) - e_jx(t_j)| >= threshold, and at least ``min_interval`` (s) has passed
since t_j; at t = 0 every vehicle sends. Every receiver holds the last packet of each sender:
zero-order (the sent errors), or first-order (the sent position error moved on with the
sent velocity error, e_jx(t_j) + (t - t_j) e_jv(t_j)). Information is ``messages``: a
receiver's own errors are current (relative sensing needs a measurement per edge, which
is what a broadcast saves). A packet is instant and never lost.

Between its packets a sender's held position error stays within ``threshold`` of its true
one (where ``min_interval`` does not hold it back), a bounded disturbance of the protocol;
no exact certificate of the closed loop with its events is built here, so ``shoal design``
says "not certified" (stable: null) with that reason, beside Theorem 1's verdict over
ideal links. The run records ``packets_sent`` per vehicle: the acoustic bandwidth saved.
The simulation runs on fixed-step RK4 in numpy (no compiled twin); events are decided at
step ends, so a finer ``dt`` decides them more finely.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, Field

from shoal.certify.channel import ChannelCertificate
from shoal.certify.links import Hold, Information
from shoal.channels.base import Channel
from shoal.formation.base import Formation
from shoal.graph.topology import Topology
from shoal.limits import MAX_DURATION, MAX_STATE
from shoal.options import STRICT, validated


class EventTriggeredOptions(BaseModel):
    """``[channel]`` with ``kind = "event-triggered"``."""

    model_config = STRICT
    threshold: float = Field(gt=0, le=MAX_STATE, allow_inf_nan=False)
    min_interval: float = Field(default=0.0, ge=0, le=MAX_DURATION, allow_inf_nan=False)
    information: Literal["messages"] = "messages"
    hold: Literal["zero-order", "first-order"] = "zero-order"


class EventHistory:
    """The packets of a run: after each step end with a send, every sender's last packet.

    Parameters
    ----------
    ex, ev : numpy.ndarray
        The errors at t = 0, (..., agent, axis): every vehicle's first packet.
    channel : EventTriggered
        The channel (its threshold and minimum interval).
    """

    def __init__(self, ex: np.ndarray, ev: np.ndarray, channel: EventTriggered) -> None:
        shape = np.broadcast_shapes(ex.shape, ev.shape)
        self.channel = channel
        self.sent_x = np.broadcast_to(ex, shape).copy()
        self.sent_v = np.broadcast_to(ev, shape).copy()
        self.sent_t = np.zeros(shape[:-1])
        self.count = np.ones(shape[:-1], dtype=np.int64)
        self.times = [0.0]
        self.snapshots = [
            (self.sent_x.copy(), self.sent_v.copy(), self.sent_t.copy(), self.count.copy())
        ]

    def add(
        self,
        t: float,
        ex: np.ndarray,
        ev: np.ndarray,
        position: np.ndarray | None = None,
        velocity: np.ndarray | None = None,
    ) -> None:
        """The fleet at a step end: every vehicle whose error has drifted sends.

        Parameters
        ----------
        t : float
            The step end (s).
        ex, ev : numpy.ndarray
            The errors there, (..., agent, axis).
        position, velocity : numpy.ndarray, optional
            The vehicles' states there (unused: a packet is never lost).
        """
        drift = np.sqrt(((ex - self.sent_x) ** 2).sum(axis=-1))
        rested = t - self.sent_t >= self.channel.min_interval * (1.0 - 1e-12)
        due = (drift >= self.channel.threshold) & rested
        if not due.any():
            return
        self.sent_x = np.where(due[..., None], ex, self.sent_x)
        self.sent_v = np.where(due[..., None], ev, self.sent_v)
        self.sent_t = np.where(due, t, self.sent_t)
        self.count = self.count + due
        self.times.append(float(t))
        self.snapshots.append((self.sent_x, self.sent_v, self.sent_t, self.count))

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The last packets sent at or before ``t``: errors, send times and counts.

        Parameters
        ----------
        t : float
            The time (s).
        """
        return self.snapshots[max(bisect.bisect_right(self.times, float(t) + 1e-12) - 1, 0)]


@dataclass(frozen=True)
class EventTriggered(Channel):
    """Broadcasts when a vehicle's own error has drifted (module docstring).

    Attributes
    ----------
    threshold : float
        The drift of the position error that triggers a packet (m).
    min_interval : float
        The shortest time between two packets of one vehicle (s).
    hold : Hold
        Zero-order (the packet) or first-order (extrapolated with its velocity error).
    """

    threshold: float
    min_interval: float = 0.0
    hold: Hold = Hold.ZERO_ORDER

    #: The registry name.
    kind = "event-triggered"
    #: What a packet carries (the sender's own errors).
    information = Information.MESSAGES

    @classmethod
    def from_scenario(cls, options: dict, context: Any) -> EventTriggered:
        """Build from a ``[channel]`` table (:meth:`Channel.from_scenario`)."""
        spec = validated(EventTriggeredOptions, options, "channel")
        return cls(spec.threshold, spec.min_interval, Hold(spec.hold))

    def history(
        self,
        ex: np.ndarray,
        ev: np.ndarray,
        edges: Any,
        position: np.ndarray | None = None,
        velocity: np.ndarray | None = None,
    ) -> EventHistory:
        """Every vehicle's first packet, at t = 0 (:meth:`Channel.history`)."""
        return EventHistory(ex, ev, self)

    def heard(
        self,
        ex: np.ndarray,
        ev: np.ndarray,
        edges: Any,
        t: float | np.ndarray = 0.0,
        history: EventHistory | None = None,
    ) -> tuple[np.ndarray | None, np.ndarray | None]:
        """Each edge's sender's last packet, held (:meth:`Channel.heard`).

        ``t`` may be the output times of a time-stacked state (the commands after the run).
        """
        if history is None:
            return None, None
        times = np.asarray(t, dtype=float)
        if times.ndim == 0:  # a stage of the run: the packets held now
            hx, hv, sent, _ = history.at(float(times))
        else:
            packets = [history.at(s) for s in times]
            hx, hv, sent = (np.stack([p[k] for p in packets]) for k in range(3))
        if self.hold == Hold.FIRST_ORDER:
            age = times.reshape(times.shape + (1,) * (sent.ndim - times.ndim)) - sent
            hx = hx + age[..., None] * hv
        return hx[..., edges.senders, :], hv[..., edges.senders, :]

    def links(self, topology: Topology) -> None:
        """None: no certificate reads event-triggered links (:meth:`Channel.links`)."""
        return None

    def certify(
        self,
        K1: np.ndarray,
        K2: np.ndarray,
        topology: Topology,
        eigenvalues: np.ndarray | None,
        stable: bool | None,
        formation: Formation | None = None,
    ) -> ChannelCertificate:
        """Not certified, with the reason (:meth:`Channel.certify`)."""
        why = (
            "not certified (event-triggered links: each held error stays within "
            f"{self.threshold:g} m of the sender's between packets, a bounded disturbance "
            "no exact certificate here covers; Theorem 1 holds over ideal links only)"
        )
        return ChannelCertificate(
            kind=self.kind, description=self.describe(), information=self.information, notes=(why,)
        )

    def memoryless(self) -> bool:
        """False: what is held depends on the packets sent (:meth:`Channel.memoryless`)."""
        return False

    def memory_parts(
        self, steps: int, duration: float, agents: int, axes: int, edges: int, outputs: int
    ) -> dict[str, int]:
        """At most one set of packets per step end (:meth:`Channel.memory_parts`)."""
        return {"packet history": 8 * (2 * axes + 2) * agents * steps}

    def outputs(
        self, history: EventHistory, times: np.ndarray, position: np.ndarray
    ) -> dict[str, Any]:
        """``packets_sent`` so far by each vehicle, (time, agent) (:meth:`Channel.outputs`)."""
        counts = np.stack([history.at(float(s))[3] for s in np.asarray(times)])
        return {
            "packets_sent": (
                ("time", "agent"),  # a batch's run axes follow time
                counts,
                {"units": "1", "long_name": "packets sent so far (the first at t = 0)"},
            )
        }

    def describe(self) -> str:
        """One line for summaries."""
        text = f"event-triggered (threshold {self.threshold:g} m"
        if self.min_interval > 0:
            text += f", at most one packet per {self.min_interval:g} s"
        return text + f", {self.hold} hold)"
