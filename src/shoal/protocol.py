"""The formation protocol (paper Eq. 14), written once over the edge list.

    u_i = K1 (theta_i - m_i) + K2 sum_j w_ij ((theta_j - m_j) - (theta_i - m_i)) + m_iv'

Each receiver i uses what it *holds* of each sender j: with an ideal channel that is the
sender's current state, and a channel model (later) changes only what is held, never this
code. Edges are in the receiver-row convention (edge e: receiver i hears sender j with
weight w_ij). Arrays are shaped (..., agent, axis) or (..., edge, axis); any leading batch
axes pass through.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from shoal.graph import Topology


@dataclass(frozen=True, eq=False)
class EdgeList:
    """The information edges of a topology, ready for vectorised sums over receivers.

    Attributes
    ----------
    receivers, senders : numpy.ndarray
        0-based agents of each edge e: ``receivers[e]`` hears ``senders[e]``.
    weights : numpy.ndarray
        w_ij of each edge.
    n_agents : int
    incidence : scipy.sparse.csr_array
        N x E, ``incidence[i, e] = w_e`` where edge e's receiver is i.
    in_degree : numpy.ndarray
        sum_j w_ij per receiver.
    """

    receivers: np.ndarray
    senders: np.ndarray
    weights: np.ndarray
    n_agents: int
    incidence: sp.csr_array
    in_degree: np.ndarray

    @classmethod
    def from_topology(cls, topology: Topology) -> EdgeList:
        """Edges of ``topology`` (receiver-row: W[i, j] > 0 means i hears j)."""
        receivers, senders, weights = topology.edges
        n = topology.n_agents
        incidence = sp.csr_array(
            (weights, (receivers, np.arange(receivers.size))), shape=(n, receivers.size)
        )
        return cls(receivers, senders, weights, n, incidence, topology.in_degree)

    def held(self, state: np.ndarray) -> np.ndarray:
        """What each receiver holds of its sender over an ideal channel: (..., edge, axis)."""
        return state[..., self.senders, :]

    def coupling(self, held: np.ndarray, own: np.ndarray) -> np.ndarray:
        """sum_j w_ij (held_ij - own_i) per receiver, shaped like ``own`` (..., agent, axis)."""
        summed = _sum_over_edges(self.incidence, held)
        return summed - self.in_degree[:, None] * own


def _sum_over_edges(incidence: sp.csr_array, held: np.ndarray) -> np.ndarray:
    """Incidence @ held along the edge axis (-2), any leading axes."""
    lead = held.shape[:-2]
    n_edges, n_axes = held.shape[-2:]
    flat = np.moveaxis(held, -2, 0).reshape(n_edges, -1)
    out = incidence @ flat
    return np.moveaxis(out.reshape(incidence.shape[0], *lead, n_axes), 0, -2)


def formation_control(
    position_error: np.ndarray,
    velocity_error: np.ndarray,
    held_position_error: np.ndarray,
    held_velocity_error: np.ndarray,
    edges: EdgeList,
    K1: np.ndarray,
    K2: np.ndarray,
    formation_acceleration: np.ndarray,
) -> np.ndarray:
    """The protocol of paper Eq. 14 for every agent: the commanded acceleration u_i.

    Parameters
    ----------
    position_error, velocity_error : arrays (..., agent, axis)
        Each agent's own x_i - m_ix and v_i - m_iv.
    held_position_error, held_velocity_error : arrays (..., edge, axis)
        What receiver i holds of sender j's x_j - m_jx and v_j - m_jv, per edge.
    edges : EdgeList
        Receiver-row edges.
    K1, K2 : arrays (2,) or (..., 2)
        [k11, k12] and [k21, k22], the same on every axis (a batch axis allowed).
    formation_acceleration : array (..., agent, axis)
        m_iv'.

    Returns
    -------
    numpy.ndarray
        u, shaped (..., agent, axis).
    """
    K1 = np.asarray(K1, dtype=float)
    K2 = np.asarray(K2, dtype=float)
    k11, k12 = K1[..., 0, None, None], K1[..., 1, None, None]
    k21, k22 = K2[..., 0, None, None], K2[..., 1, None, None]
    cx = edges.coupling(held_position_error, position_error)
    cv = edges.coupling(held_velocity_error, velocity_error)
    return (
        k11 * position_error + k12 * velocity_error + k21 * cx + k22 * cv + formation_acceleration
    )
