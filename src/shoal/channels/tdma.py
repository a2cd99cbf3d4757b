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
:mod:`shoal.certify.tdma` (the monodromy over one round). In the compiled loop the
blocks of steps end at the slot starts, where :meth:`TdmaHistory.add` (losses, range,
quantisation) runs in numpy once per slot; between them :func:`tdma_heard` reads the held
packets.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numba import njit, prange

from shoal.certify.links import Hold, Information, TdmaLinks
from shoal.channels.base import Channel, ChannelFastPath
from shoal.channels.packet_loss import LossKind, LossModel, Quantizer
from shoal.channels.tdma_history import TdmaHistory
from shoal.channels.tdma_options import loss_model, quantizer, validated_tdma
from shoal.errors import ScenarioError
from shoal.graph.topology import Topology

#: Most slot starts a run may have (each is a step-grid knot).
MAX_SLOTS = 2_000_000


@njit(cache=True, nogil=True, inline="always")
def tdma_heard(ex, ev, state, t):
    """What each edge's receiver holds at stage time t: :meth:`Tdma.heard`, compiled.

    Parameters
    ----------
    ex, ev : (B, N, A)
        Every agent's current errors.
    state : tuple
        :meth:`TdmaHistory.compiled_state`.
    t : float
        The stage time (s).
    """
    held_x, held_v, measured, receivers, flags, out = state
    first_order, relative = flags[0] != 0, flags[1] != 0
    if not (first_order or relative):
        return held_x, held_v
    n_batch, n_edges, n_axes = held_x.shape
    for b in range(n_batch):
        for e in prange(n_edges):
            i = receivers[e]
            for a in range(n_axes):
                hx = held_x[b, e, a]
                hv = held_v[b, e, a]
                if first_order:  # extrapolate with the sent velocity errors
                    hx = hx + (t - measured[b, e]) * hv
                if relative:  # the protocol forms held - e_i(t): add e_i back
                    hx = hx + ex[b, i, a]
                    hv = hv + ev[b, i, a]
                out[0, b, e, a] = hx
                out[1, b, e, a] = hv
    return out[0], out[1]


@dataclass(frozen=True)
class Tdma(Channel):
    """Broadcast slots, one per vehicle per round (module docstring).

    Attributes
    ----------
    slot : float
        The slot length T_s (s).
    order : tuple of int
        0-based: ``order[k]`` sends in slot k of every round.
    information : Information
        What a packet carries.
    hold : Hold
        ``zero-order`` (keep the packet's errors) or ``first-order`` (extrapolate the
        position errors with the sent velocity errors to now).
    loss : LossModel
        Which packets are lost (none by default).
    quantizer : Quantizer or None
        The packet's fixed-point fields (None: exact values).
    """

    slot: float
    order: tuple[int, ...]
    information: Information = Information.MESSAGES
    hold: Hold = Hold.ZERO_ORDER
    loss: LossModel = field(default_factory=LossModel)
    quantizer: Quantizer | None = None

    #: The registry name.
    kind = "tdma"

    @property
    def round(self) -> float:
        """The round length N T_s (s): how often each vehicle is heard."""
        return self.slot * len(self.order)

    @classmethod
    def from_scenario(cls, options: dict, context: Any) -> Tdma:
        """Build from a ``[channel]`` table (:meth:`Channel.from_scenario`)."""
        spec, slot, order = validated_tdma(options, context)
        if context.duration / slot > MAX_SLOTS:
            raise ScenarioError(
                "channel.slot",
                f"{context.duration / slot:.3g} slots in the run, more than {MAX_SLOTS} (each is a step)",
            )
        return cls(
            slot,
            order,
            Information(spec.information),
            Hold(spec.hold),
            loss_model(spec),
            quantizer(spec, context.dimension),
        )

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

    def fast_path(self) -> ChannelFastPath:
        """The compiled twin: blocks end at the slot starts, the packets are taken in numpy."""
        return ChannelFastPath(
            "tdma",
            tdma_heard,
            None,
            per_edge=True,
            bind=lambda history, steps, edges: history.compiled_state(steps, edges, self),
            stops=True,
        )

    def memoryless(self) -> bool:
        """Whether what is heard depends only on the present: never, packets are held."""
        return False

    def max_step(self) -> float | None:
        """Any step: the slot starts are knots of the step grid."""
        return None

    def knots(self, duration: float) -> np.ndarray:
        """Every slot start inside the run (s) (:meth:`Channel.knots`)."""
        count = int(np.floor(duration / self.slot + 1e-9))
        return np.arange(1, count + 1) * self.slot

    def links(self, topology: Topology) -> TdmaLinks:
        """The slots, order, information, hold, losses and quantisation (:meth:`Channel.links`)."""
        return TdmaLinks(
            self.kind,
            self.describe(),
            self.slot,
            tuple(self.order),
            self.information,
            self.hold,
            self.loss,
            self.quantizer,
        )

    def memory_parts(
        self, steps: int, duration: float, agents: int, axes: int, edges: int, outputs: int
    ) -> dict[str, int]:
        """Every packet of the run, and the per-edge outputs (:meth:`Channel.memory_parts`)."""
        packets = math.ceil(duration / self.slot) + 1
        return {
            "packet history": packets * (16 * axes + 1) * math.ceil(edges / max(agents, 1)),
            "per-edge outputs": 40 * outputs * edges * axes,
        }

    def outputs(
        self, history: TdmaHistory, times: np.ndarray, position: np.ndarray
    ) -> dict[str, Any]:
        """The information's age, packets lost and links in range (:meth:`Channel.outputs`)."""
        return history.outputs(times, position)

    def history(
        self,
        ex: np.ndarray,
        ev: np.ndarray,
        edges: Any,
        position: np.ndarray | None = None,
        velocity: np.ndarray | None = None,
    ) -> TdmaHistory:
        """The run's held packets, starting from the initial errors (:meth:`Channel.history`)."""
        return TdmaHistory(ex, ev, self, edges, position, velocity)

    def heard(
        self,
        ex: np.ndarray,
        ev: np.ndarray,
        edges: Any,
        t: float | np.ndarray = 0.0,
        history: TdmaHistory | None = None,
    ) -> tuple[np.ndarray | None, np.ndarray | None]:
        """The last packet each receiver got from its sender (:meth:`Channel.heard`)."""
        if history is None:
            return None, None
        if np.ndim(t) == 0:
            (hx, hv), measured = history.held, history.measured
        else:
            hx, hv, measured = history.held_at(np.asarray(t))
        if self.hold == Hold.FIRST_ORDER:  # extrapolate with the sent velocity errors
            age = np.asarray(t, dtype=float).reshape(
                np.shape(t) + (1,) * (measured.ndim - np.ndim(t))
            )
            hx = hx + (age - measured)[..., None] * hv
        if self.information == Information.MESSAGES:
            return hx, hv
        # the protocol forms held - e_i(t): add the receiver's current errors back
        return hx + ex[..., history.receivers, :], hv + ev[..., history.receivers, :]

    def describe(self) -> str:
        """One line for summaries."""
        text = f"tdma slot {self.slot:g} s, round {self.round:g} s ({self.information}"
        if self.hold != Hold.ZERO_ORDER:
            text += f", {self.hold} hold"
        text += ")"
        if self.loss.kind == LossKind.INDEPENDENT:
            text += f", {self.loss.probability:.3g} loss"
        elif self.loss.kind == LossKind.GILBERT_ELLIOTT:
            text += f", bursty loss (mean {self.loss.mean_loss:.3g})"
        if self.loss.range_model is not None:
            model = self.loss.range_model
            text += f", range {model.max_range:g} m ({model.model})"
        if self.quantizer is not None:
            text += f", {self.quantizer.bits}-bit fields"
        return text
