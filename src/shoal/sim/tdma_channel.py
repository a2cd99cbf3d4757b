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
:mod:`shoal.tdma_certificate` (the monodromy over one round). In the compiled loop the
blocks of steps end at the slot starts, where :meth:`TdmaHistory.add` (losses, range,
quantisation) runs in numpy once per slot; between them :func:`tdma_heard` reads the held
packets.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numba import njit, prange

from shoal.errors import ScenarioError
from shoal.packet_loss import LossModel, Quantizer
from shoal.sim.channel import ChannelFastPath
from shoal.sim.tdma_options import loss_model, quantizer, validated_tdma

#: Most slot starts a run may have (each is a step-grid knot).
MAX_SLOTS = 2_000_000
#: Most agents for the live graph's spanning-tree status at every output time.
LIVE_GRAPH_AGENTS = 2_000


class TdmaHistory:
    """What each edge's receiver last got from its sender, and every packet of the run.

    Per edge e (receiver i, sender j) it holds e_j at j's last packet that arrived
    (``messages``) or the relative errors e_j - e_i sensed then (``relative``), the time
    that packet was measured, and the counts of packets received and lost.

    Parameters
    ----------
    ex, ev : numpy.ndarray
        The errors at t = 0, (..., agent, axis): what every receiver holds at first.
    channel : Tdma
        The channel (its slot, order, information model, losses and quantiser).
    edges : EdgeList
        The graph's edges.
    position, velocity : numpy.ndarray, optional
        The vehicles' positions and velocities at t = 0 (needed for range limits and
        quantisation).
    """

    def __init__(
        self, ex: np.ndarray, ev: np.ndarray, channel: Tdma, edges: Any,
        position: np.ndarray | None = None, velocity: np.ndarray | None = None,
    ) -> None:  # fmt: skip
        self.channel = channel
        self.senders = edges.senders
        self.receivers = edges.receivers
        leading = ex.shape[:-2]
        n_edges = self.senders.size
        self.runs = np.arange(int(np.prod(leading, dtype=np.int64))).reshape((*leading, 1))
        self.first = self._sensed(ex, ev, position, velocity)
        self.held = (self.first[0].copy(), self.first[1].copy())
        self.measured = np.zeros((*leading, n_edges))  # when each held packet was measured
        self.received = np.zeros((*leading, n_edges), dtype=np.int64)
        self.lost = np.zeros((*leading, n_edges), dtype=np.int64)
        self.sent = np.zeros(edges.n_agents, dtype=np.int64)
        self.burst = (
            np.zeros((*leading, n_edges), dtype=bool)
            if channel.loss.kind == "gilbert-elliott"
            else None
        )
        self.packets: list[tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []

    def _sensed(
        self, ex: np.ndarray, ev: np.ndarray, position: np.ndarray | None,
        velocity: np.ndarray | None, edges: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
        """Per edge (all, or ``edges``): e_j, or e_j - e_i for relative information.

        With a quantiser the sensed navigation state (p_j, or p_j - p_i) is rounded to its
        fields and the errors shift by the rounding.
        """
        index = slice(None) if edges is None else edges
        senders, receivers = self.senders[index], self.receivers[index]
        relative = self.channel.information == "relative"
        out = []
        for e, p, span in (
            (ex, position, "position_span"), (ev, velocity, "velocity_span"),
        ):  # fmt: skip
            value = e[..., senders, :]
            if relative:
                value = value - e[..., receivers, :]
            q = self.channel.quantizer
            if q is not None and p is not None:
                sensed = p[..., senders, :] - (p[..., receivers, :] if relative else 0.0)
                value = value + (q.apply(sensed, getattr(q, span)) - sensed)
            out.append(np.array(value, dtype=float))
        return out[0], out[1]

    def add(
        self, t: float, ex: np.ndarray, ev: np.ndarray, position: np.ndarray | None = None,
        velocity: np.ndarray | None = None,
    ) -> None:  # fmt: skip
        """At a step end that starts a slot, the slot's sender broadcasts to its receivers.

        Parameters
        ----------
        t : float
            The step end (s).
        ex, ev : numpy.ndarray
            Every agent's errors there, (..., agent, axis).
        position, velocity : numpy.ndarray, optional
            Every vehicle's position and velocity there (range limits, quantisation).
        """
        sender = self.channel.sender_at(t)
        if sender is None:
            return
        edges = np.flatnonzero(self.senders == sender)
        packet = int(self.sent[sender])
        self.sent[sender] += 1
        px, pv = self._sensed(ex, ev, position, velocity, edges)
        distance = None
        if self.channel.loss.range_model is not None and position is not None:
            gap = position[..., self.senders[edges], :] - position[..., self.receivers[edges], :]
            distance = np.sqrt((gap**2).sum(axis=-1))
        got = self.channel.loss.received(self.runs, edges, packet, self.burst, distance)
        got = np.broadcast_to(got, self.measured.shape[:-1] + edges.shape)
        take = got[..., None]
        self.held[0][..., edges, :] = np.where(take, px, self.held[0][..., edges, :])
        self.held[1][..., edges, :] = np.where(take, pv, self.held[1][..., edges, :])
        self.measured[..., edges] = np.where(got, t, self.measured[..., edges])
        self.received[..., edges] += got
        self.lost[..., edges] += ~got
        self.packets.append((t, edges, px, pv, got.copy()))

    def compiled_state(self, steps: int, edges: Any, channel: Tdma) -> tuple:
        """The arrays :func:`tdma_heard` reads: views of the held packets, and buffers.

        Parameters
        ----------
        steps : int
            The steps of the run (unused: a packet replaces what was held).
        edges : EdgeList
            The graph's edges.
        channel : Tdma
            The channel.
        """
        n_edges, n_axes = self.held[0].shape[-2:]
        flags = np.array(
            [int(channel.hold == "first-order"), int(channel.information == "relative")]
        )
        return (
            self.held[0].reshape(-1, n_edges, n_axes),  # views: add() writes in place
            self.held[1].reshape(-1, n_edges, n_axes),
            self.measured.reshape(-1, n_edges),
            edges.receivers,
            flags,
            np.empty((2, self.measured.size // max(n_edges, 1), n_edges, n_axes)),
        )

    def held_at(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What was held at each of ``times`` (the output times, after the run).

        Parameters
        ----------
        times : numpy.ndarray
            Non-decreasing times (s), (T,).

        Returns
        -------
        hx, hv : numpy.ndarray
            (T, ..., edge, axis) each.
        measured : numpy.ndarray
            (T, ..., edge): when each held packet was measured (s).
        """
        replay = self._replay(times, values=True)
        return replay["hx"], replay["hv"], replay["measured"]

    def _replay(self, times: np.ndarray, values: bool) -> dict[str, np.ndarray]:
        """Replay the run's packets up to each of ``times`` (non-decreasing, s).

        Always: when each held packet was measured, and the packets each edge received and
        lost so far, (T, ..., edge) each; with ``values`` also the held errors ``hx``, ``hv``
        (T, ..., edge, axis).
        """
        state = {
            "measured": np.zeros_like(self.measured),
            "received": np.zeros(self.measured.shape, dtype=np.int64),
            "lost": np.zeros(self.measured.shape, dtype=np.int64),
        }
        if values:
            state["hx"], state["hv"] = self.first[0].copy(), self.first[1].copy()
        out: dict[str, list[np.ndarray]] = {name: [] for name in state}
        k = 0
        for t in np.asarray(times, dtype=float):
            while k < len(self.packets) and self.packets[k][0] <= t + 1e-12:
                when, edges, px, pv, got = self.packets[k]
                if values:
                    take = got[..., None]
                    state["hx"][..., edges, :] = np.where(take, px, state["hx"][..., edges, :])
                    state["hv"][..., edges, :] = np.where(take, pv, state["hv"][..., edges, :])
                measured = state["measured"]
                measured[..., edges] = np.where(got, when, measured[..., edges])
                state["received"][..., edges] += got
                state["lost"][..., edges] += ~got
                k += 1
            for name, value in state.items():
                out[name].append(value.copy())
        return {name: np.stack(parts) for name, parts in out.items()}

    def outputs(self, times: np.ndarray, position: np.ndarray) -> dict[str, Any]:
        """Dataset variables of the channel: information age, packets, live links.

        Parameters
        ----------
        times : numpy.ndarray
            The output times (s), (T,).
        position : numpy.ndarray
            The vehicles' positions at those times, (T, ..., agent, axis).

        Returns
        -------
        dict
            name -> (dims, values, attributes), time first (the engine's ``extra``).
        """
        replay = self._replay(times, values=False)  # one pass: ages and counts
        measured, received, lost = replay["measured"], replay["received"], replay["lost"]
        t = np.asarray(times, dtype=float).reshape((-1,) + (1,) * (measured.ndim - 1))
        dims = ("time", "edge")  # one run's dimensions; a batch's run axes follow time
        out: dict[str, Any] = {
            "information_age": (
                dims, t - measured, {"units": "s", "long_name": "age of the information held"},
            ),
            "packets_received": (
                dims, received, {"units": "1", "long_name": "packets received so far"},
            ),
            "packets_lost": (dims, lost, {"units": "1", "long_name": "packets lost so far"}),
        }  # fmt: skip
        model = self.channel.loss.range_model
        if model is not None:
            gap = position[..., self.senders, :] - position[..., self.receivers, :]
            in_range = np.sqrt((gap**2).sum(axis=-1)) <= model.max_range
            out["link_in_range"] = (
                dims, in_range.astype(np.int8),
                {"units": "1", "long_name": "link within the maximum range (1) or not (0)"},
            )  # fmt: skip
            n_agents = position.shape[-2]
            if n_agents <= LIVE_GRAPH_AGENTS:
                tree = _spanning_tree_over_time(in_range, self.senders, self.receivers, n_agents)
                out["live_spanning_tree"] = (
                    dims[:-1], tree.astype(np.int8),
                    {"units": "1", "long_name": "the in-range graph has a spanning tree"},
                )  # fmt: skip
        return out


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


def _spanning_tree_over_time(
    in_range: np.ndarray, senders: np.ndarray, receivers: np.ndarray, n_agents: int
) -> np.ndarray:
    """Whether the graph of in-range edges has a spanning tree, per (time, run).

    A digraph has a spanning tree exactly when its condensation (the graph of its strongly
    connected components) has one source: in a finite DAG every node is reached from some
    source, so a single one reaches all.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    flat = in_range.reshape(-1, in_range.shape[-1])
    verdicts = np.zeros(flat.shape[0], dtype=bool)
    cache: dict[bytes, bool] = {}
    for k, row in enumerate(flat):
        key = np.packbits(row).tobytes()
        if key not in cache:
            up = np.flatnonzero(row)  # information flows sender -> receiver
            reach = coo_matrix(
                (np.ones(up.size), (senders[up], receivers[up])), shape=(n_agents, n_agents)
            ).tocsr()
            count, labels = connected_components(reach, directed=True, connection="strong")
            entered = np.zeros(count, dtype=bool)
            cross = labels[senders[up]] != labels[receivers[up]]
            entered[labels[receivers[up]][cross]] = True
            cache[key] = int((~entered).sum()) == 1
        verdicts[k] = cache[key]
    return verdicts.reshape(in_range.shape[:-1])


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
    hold : str
        ``zero-order`` (keep the packet's errors) or ``first-order`` (extrapolate the
        position errors with the sent velocity errors to now).
    loss : LossModel
        Which packets are lost (none by default).
    quantizer : Quantizer or None
        The packet's fixed-point fields (None: exact values).
    """

    slot: float
    order: tuple[int, ...]
    information: str = "messages"
    hold: str = "zero-order"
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
        """Build from a ``[channel]`` table (without its ``kind`` key).

        Parameters
        ----------
        options : dict
            The ``[channel]`` table without its ``kind`` key.
        context : BuildContext
            Fleet size, axes, duration and environment.
        """
        spec, slot, order = validated_tdma(options, context)
        if context.duration / slot > MAX_SLOTS:
            raise ScenarioError(
                "channel.slot",
                f"{context.duration / slot:.3g} slots in the run, more than {MAX_SLOTS} (each is a step)",
            )
        return cls(
            slot,
            order,
            spec.information,
            spec.hold,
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
        """Every slot start inside the run (s).

        Parameters
        ----------
        duration : float
            The run's duration (s).
        """
        count = int(np.floor(duration / self.slot + 1e-9))
        return np.arange(1, count + 1) * self.slot

    def certify(
        self, K1: np.ndarray, K2: np.ndarray, topology: Any, eigenvalues: Any, stable: Any,
        formation: Any = None,
    ) -> Any:  # fmt: skip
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
        formation : Formation, optional
            The scenario's formation (its nominal spacing sets the range losses of the
            Monte Carlo estimate).
        """
        from shoal.tdma_channel_certificate import tdma_certificate

        return tdma_certificate(self, K1, K2, topology, eigenvalues, stable, formation)

    def history(
        self, ex: np.ndarray, ev: np.ndarray, edges: Any, position: np.ndarray | None = None,
        velocity: np.ndarray | None = None,
    ) -> TdmaHistory:  # fmt: skip
        """The run's held packets, starting from the initial errors.

        Parameters
        ----------
        ex, ev : numpy.ndarray
            The errors at t = 0, (..., agent, axis).
        edges : EdgeList
            The graph's edges.
        position, velocity : numpy.ndarray, optional
            The vehicles' states at t = 0 (range limits, quantisation).
        """
        return TdmaHistory(ex, ev, self, edges, position, velocity)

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
        if np.ndim(t) == 0:
            (hx, hv), measured = history.held, history.measured
        else:
            hx, hv, measured = history.held_at(np.asarray(t))
        if self.hold == "first-order":  # extrapolate with the sent velocity errors
            age = np.asarray(t, dtype=float).reshape(
                np.shape(t) + (1,) * (measured.ndim - np.ndim(t))
            )
            hx = hx + (age - measured)[..., None] * hv
        if self.information == "messages":
            return hx, hv
        # the protocol forms held - e_i(t): add the receiver's current errors back
        return hx + ex[..., history.receivers, :], hv + ev[..., history.receivers, :]

    def describe(self) -> str:
        """One line for summaries."""
        text = f"tdma slot {self.slot:g} s, round {self.round:g} s ({self.information}"
        if self.hold != "zero-order":
            text += f", {self.hold} hold"
        text += ")"
        if self.loss.kind == "independent":
            text += f", {self.loss.probability:.3g} loss"
        elif self.loss.kind == "gilbert-elliott":
            text += f", bursty loss (mean {self.loss.mean_loss:.3g})"
        if self.loss.range_model is not None:
            model = self.loss.range_model
            text += f", range {model.max_range:g} m ({model.model})"
        if self.quantizer is not None:
            text += f", {self.quantizer.bits}-bit fields"
        return text
