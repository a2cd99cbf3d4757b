"""What each TDMA receiver holds: the last packet from each sender, and every packet of the run.

At each slot start the sender's packet goes out on its edges, through the loss model, the
range limit and the quantiser; between slots the held values are what
:func:`shoal.channels.tdma.tdma_heard` reads in the compiled loop. The history reads
of its channel only what :class:`PacketLinks` declares.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from shoal.certify.links import Hold, Information
from shoal.channels.packet_loss import LossKind, LossModel, Quantizer


class PacketLinks(Protocol):
    """What the history reads of its channel (:class:`shoal.channels.tdma.Tdma` is one).

    Attributes
    ----------
    information : Information
        ``messages`` or ``relative``.
    hold : Hold
        ``zero-order`` or ``first-order``.
    loss : LossModel
        Which packets are lost (and the range limit).
    quantizer : Quantizer or None
        The packet's fixed-point fields (None: exact values).
    """

    information: Information
    hold: Hold
    loss: LossModel
    quantizer: Quantizer | None

    def sender_at(self, t: float) -> int | None:
        """The vehicle whose slot starts at ``t`` (None when no slot starts there).

        Parameters
        ----------
        t : float
            A time (s).
        """
        ...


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
    channel : PacketLinks
        The channel (its slot, order, information model, losses and quantiser).
    edges : EdgeList
        The graph's edges.
    position, velocity : numpy.ndarray, optional
        The vehicles' positions and velocities at t = 0 (needed for range limits and
        quantisation).
    """

    def __init__(
        self,
        ex: np.ndarray,
        ev: np.ndarray,
        channel: PacketLinks,
        edges: Any,
        position: np.ndarray | None = None,
        velocity: np.ndarray | None = None,
    ) -> None:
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
            if channel.loss.kind == LossKind.GILBERT_ELLIOTT
            else None
        )
        self.packets: list[tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []

    def _sensed(
        self,
        ex: np.ndarray,
        ev: np.ndarray,
        position: np.ndarray | None,
        velocity: np.ndarray | None,
        edges: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Per edge (all, or ``edges``): e_j, or e_j - e_i for relative information.

        With a quantiser the sensed navigation state (p_j, or p_j - p_i) is rounded to its
        fields and the errors shift by the rounding.
        """
        index = slice(None) if edges is None else edges
        senders, receivers = self.senders[index], self.receivers[index]
        relative = self.channel.information == Information.RELATIVE
        out = []
        for e, p, span in (
            (ex, position, "position_span"),
            (ev, velocity, "velocity_span"),
        ):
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
        self,
        t: float,
        ex: np.ndarray,
        ev: np.ndarray,
        position: np.ndarray | None = None,
        velocity: np.ndarray | None = None,
    ) -> None:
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

    def compiled_state(self, steps: int, edges: Any, channel: PacketLinks) -> tuple:
        """The arrays :func:`~shoal.channels.tdma.tdma_heard` reads: views of the held packets, and buffers.

        Parameters
        ----------
        steps : int
            The steps of the run (unused: a packet replaces what was held).
        edges : EdgeList
            The graph's edges.
        channel : PacketLinks
            The channel.
        """
        n_edges, n_axes = self.held[0].shape[-2:]
        flags = np.array(
            [
                int(channel.hold == Hold.FIRST_ORDER),
                int(channel.information == Information.RELATIVE),
            ]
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
                dims,
                t - measured,
                {"units": "s", "long_name": "age of the information held"},
            ),
            "packets_received": (
                dims,
                received,
                {"units": "1", "long_name": "packets received so far"},
            ),
            "packets_lost": (dims, lost, {"units": "1", "long_name": "packets lost so far"}),
        }
        model = self.channel.loss.range_model
        if model is not None:
            gap = position[..., self.senders, :] - position[..., self.receivers, :]
            in_range = np.sqrt((gap**2).sum(axis=-1)) <= model.max_range
            out["link_in_range"] = (
                dims,
                in_range.astype(np.int8),
                {"units": "1", "long_name": "link within the maximum range (1) or not (0)"},
            )
            n_agents = position.shape[-2]
            if n_agents <= LIVE_GRAPH_AGENTS:
                tree = _spanning_tree_over_time(in_range, self.senders, self.receivers, n_agents)
                out["live_spanning_tree"] = (
                    dims[:-1],
                    tree.astype(np.int8),
                    {"units": "1", "long_name": "the in-range graph has a spanning tree"},
                )
        return out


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
