"""The formation protocol (paper Eq. 14), written once over the edge list.

    u_i = K1 (theta_i - m_i) + K2 sum_j w_ij ((theta_j - m_j) - (theta_i - m_i)) + m_iv'

Each receiver i uses what it *holds* of each sender j: with an ideal channel that is the
sender's current state, and a channel model (later) changes only what is held, never this
code. The per-agent sum is compiled once (:func:`protocol_agent`, numba): the fleet kernel
:func:`protocol_kernel` behind :func:`formation_control`, and the engine's fused RK4 loops,
all call it. Edges are in the receiver-row convention (edge e: receiver i hears sender j
with weight w_ij). Arrays are shaped (..., agent, axis) or (..., edge, axis); any leading batch
axes pass through.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from shoal.errors import ArgumentError
from shoal.graph.topology import Topology


@dataclass(frozen=True, eq=False)
class EdgeList:
    """The information edges of a topology, sorted by receiver (CSR rows).

    Attributes
    ----------
    senders : numpy.ndarray
        0-based sender of each edge e; the receivers are the CSR rows of ``indptr``.
    weights : numpy.ndarray
        w_ij of each edge.
    n_agents : int
    indptr : numpy.ndarray
        Receiver i's edges are ``indptr[i]:indptr[i + 1]``.
    """

    senders: np.ndarray
    weights: np.ndarray
    n_agents: int
    indptr: np.ndarray

    @classmethod
    def from_topology(cls, topology: Topology) -> EdgeList:
        """Edges of ``topology`` (receiver-row: W[i, j] > 0 means i hears j).

        Parameters
        ----------
        topology : Topology
            The communication graph.
        """
        receivers, senders, weights = topology.edges  # sorted by receiver
        indptr = np.searchsorted(receivers, np.arange(topology.n_agents + 1)).astype(np.int64)
        return cls(
            np.ascontiguousarray(senders, dtype=np.int64),
            np.ascontiguousarray(weights, dtype=float),
            topology.n_agents,
            indptr,
        )

    @property
    def receivers(self) -> np.ndarray:
        """0-based receiver of each edge e (the CSR row it lies in)."""
        return np.repeat(np.arange(self.n_agents, dtype=np.int64), np.diff(self.indptr))

    def held(self, state: np.ndarray) -> np.ndarray:
        """What each receiver holds of its sender over an ideal channel: (..., edge, axis).

        Parameters
        ----------
        state : numpy.ndarray
            Errors shaped (..., agent, axis).
        """
        return state[..., self.senders, :]


@njit(cache=True, nogil=True, inline="always")
def protocol_agent(b, i, ex, ev, hx, hv, held_index, indptr, weights, k1, k2, ma, out):
    """u_i of paper Eq. 14 for agent i of run b (every axis), into ``out[b, i]``.

    u_i = K1 (theta_i - m_i) + K2 sum_j w_ij (held_ij - (theta_i - m_i)) + m_iv'

    This is the one implementation of the protocol; :func:`protocol_kernel` and the fused
    RK4 loop call it for every agent. See :func:`protocol_kernel` for the arguments.

    Parameters
    ----------
    b, i : int
        The run and the agent.
    ex, ev : (B, N, A)
        Each agent's own position and velocity errors x_i - m_ix, v_i - m_iv.
    hx, hv : (B, M, A)
        Held sources: edge e's held errors are ``hx[b, held_index[e]]``.
    held_index : (E,) int
        Into the held sources, per edge (edges sorted by receiver).
    indptr : (N + 1,) int
        Receiver i's edges are ``indptr[i]:indptr[i + 1]``.
    weights : (1 or B, E)
        w_ij per edge.
    k1, k2 : (1 or B, 2)
        [k11, k12] and [k21, k22].
    ma : (1 or B, N, A)
        m_iv'.
    out : (B, N, A)
        Receives u.
    """
    n_axes = ex.shape[2]
    bw = b if weights.shape[0] > 1 else 0
    bk = b if k1.shape[0] > 1 else 0
    bm = b if ma.shape[0] > 1 else 0
    k11, k12, k21, k22 = k1[bk, 0], k1[bk, 1], k2[bk, 0], k2[bk, 1]
    lo, hi = indptr[i], indptr[i + 1]
    if n_axes == 2:
        # the planar case, written out: one pass over the edges for both axes (2x faster)
        ex0, ev0, ex1, ev1 = ex[b, i, 0], ev[b, i, 0], ex[b, i, 1], ev[b, i, 1]
        cx0 = cv0 = cx1 = cv1 = 0.0
        for e in range(lo, hi):
            j = held_index[e]
            w = weights[bw, e]
            cx0 += w * (hx[b, j, 0] - ex0)
            cv0 += w * (hv[b, j, 0] - ev0)
            cx1 += w * (hx[b, j, 1] - ex1)
            cv1 += w * (hv[b, j, 1] - ev1)
        out[b, i, 0] = k11 * ex0 + k12 * ev0 + k21 * cx0 + k22 * cv0 + ma[bm, i, 0]
        out[b, i, 1] = k11 * ex1 + k12 * ev1 + k21 * cx1 + k22 * cv1 + ma[bm, i, 1]
        return
    for a in range(n_axes):
        exi = ex[b, i, a]
        evi = ev[b, i, a]
        cx = 0.0
        cv = 0.0
        for e in range(lo, hi):
            j = held_index[e]
            w = weights[bw, e]
            cx += w * (hx[b, j, a] - exi)
            cv += w * (hv[b, j, a] - evi)
        out[b, i, a] = k11 * exi + k12 * evi + k21 * cx + k22 * cv + ma[bm, i, a]


@njit(cache=True, nogil=True)
def protocol_kernel(ex, ev, hx, hv, held_index, indptr, weights, k1, k2, ma, out):
    """The commanded acceleration u_i of paper Eq. 14 for every run and agent, into ``out``.

    Parameters
    ----------
    ex, ev : (B, N, A)
        Each agent's own position and velocity errors x_i - m_ix, v_i - m_iv.
    hx, hv : (B, M, A)
        Held sources: edge e's held errors are ``hx[b, held_index[e]]``.
    held_index : (E,) int
        Into the held sources, per edge (edges sorted by receiver).
    indptr : (N + 1,) int
        Receiver i's edges are ``indptr[i]:indptr[i + 1]``.
    weights : (1 or B, E)
        w_ij per edge.
    k1, k2 : (1 or B, 2)
        [k11, k12] and [k21, k22].
    ma : (1 or B, N, A)
        m_iv'.
    out : (B, N, A)
        Receives u.
    """
    n_batch, n_agents = ex.shape[0], ex.shape[1]
    for b in range(n_batch):
        for i in range(n_agents):
            protocol_agent(b, i, ex, ev, hx, hv, held_index, indptr, weights, k1, k2, ma, out)


def formation_control(
    position_error: np.ndarray,
    velocity_error: np.ndarray,
    held_position_error: np.ndarray | None,
    held_velocity_error: np.ndarray | None,
    edges: EdgeList,
    K1: np.ndarray,
    K2: np.ndarray,
    formation_acceleration: np.ndarray,
    weights: np.ndarray | None = None,
) -> np.ndarray:
    """The protocol of paper Eq. 14 for every agent: the commanded acceleration u_i.

    Parameters
    ----------
    position_error, velocity_error : arrays (..., agent, axis)
        Each agent's own x_i - m_ix and v_i - m_iv.
    held_position_error, held_velocity_error : arrays (..., edge, axis) or None
        What receiver i holds of sender j's x_j - m_jx and v_j - m_jv, per edge; None for
        an ideal channel (the senders' current errors, read without a copy).
    edges : EdgeList
        Receiver-row edges.
    K1, K2 : arrays (2,) or (batch, 2)
        [k11, k12] and [k21, k22], the same on every axis.
    formation_acceleration : array (..., agent, axis)
        m_iv' (broadcast over the batch axes).
    weights : array (batch, edge), optional
        Per-run edge weights; the topology's own by default.

    Returns
    -------
    numpy.ndarray
        u, shaped (..., agent, axis).
    """
    shape = np.broadcast_shapes(position_error.shape, velocity_error.shape)
    n_agents, n_axes = shape[-2:]
    ex = _fleet(position_error, shape)
    ev = _fleet(velocity_error, shape)
    if held_position_error is None or held_velocity_error is None:
        hx, hv, index = ex, ev, edges.senders
    else:
        held_shape = (*shape[:-2], edges.senders.size, n_axes)
        hx, hv = _fleet(held_position_error, held_shape), _fleet(held_velocity_error, held_shape)
        index = np.arange(edges.senders.size, dtype=np.int64)
    w = edges.weights[None, :] if weights is None else np.asarray(weights, float)
    acc = np.asarray(formation_acceleration, dtype=float)
    # shared by every run, or broadcast to each run's own row
    acc = _fleet(acc, (1, n_agents, n_axes) if acc.ndim <= 2 else shape)
    # (runs, edges); a graph without edges (a single agent) has (1 or runs, 0) weights
    w = np.ascontiguousarray(w.reshape(w.shape[0] if w.ndim == 2 else 1, index.size))
    k1, k2 = _gain_rows(K1), _gain_rows(K2)
    runs = ex.shape[0]
    for name, rows in (("weights", w), ("K1", k1), ("K2", k2), ("formation_acceleration", acc)):
        if rows.shape[0] not in (1, runs):  # the compiled kernel does not check bounds
            raise ArgumentError(f"{name} has {rows.shape[0]} rows for {runs} runs")
    out = np.empty_like(ex)
    protocol_kernel(
        ex,
        ev,
        hx,
        hv,
        index,
        edges.indptr,
        w,
        k1,
        k2,
        acc,
        out,
    )
    return out.reshape(shape)


def _fleet(values: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """``values`` broadcast to ``shape`` and flattened to (batch, agent, axis), contiguous."""
    full = np.broadcast_to(np.asarray(values, dtype=float), shape)
    return np.ascontiguousarray(full.reshape((-1, *shape[-2:])))


def _gain_rows(gain: np.ndarray) -> np.ndarray:
    """A gain pair as (1 or batch, 2) rows."""
    return np.ascontiguousarray(np.asarray(gain, dtype=float).reshape(-1, 2))
