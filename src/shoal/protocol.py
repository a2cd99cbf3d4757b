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
    in_degree : numpy.ndarray
        sum_j w_ij per receiver.
    segment_starts, segment_agents : numpy.ndarray
        Edges are sorted by receiver: where each receiver's run of edges starts, and whose
        it is (receivers that hear nobody have none).
    """

    receivers: np.ndarray
    senders: np.ndarray
    weights: np.ndarray
    n_agents: int
    in_degree: np.ndarray
    segment_starts: np.ndarray
    segment_agents: np.ndarray

    @classmethod
    def from_topology(cls, topology: Topology) -> EdgeList:
        """Edges of ``topology`` (receiver-row: W[i, j] > 0 means i hears j)."""
        receivers, senders, weights = topology.edges  # sorted by receiver
        starts = (
            np.flatnonzero(np.r_[True, receivers[1:] != receivers[:-1]])
            if receivers.size
            else np.empty(0, np.int64)
        )
        return cls(
            receivers,
            senders,
            weights,
            topology.n_agents,
            topology.in_degree,
            starts,
            receivers[starts],
        )

    def held(self, state: np.ndarray) -> np.ndarray:
        """What each receiver holds of its sender over an ideal channel: (..., edge, axis)."""
        return state[..., self.senders, :]

    def coupling(self, held: np.ndarray, own: np.ndarray) -> np.ndarray:
        """sum_j w_ij (held_ij - own_i) per receiver, shaped like ``own`` (..., agent, axis)."""
        out = -self.in_degree[:, None] * own
        if self.segment_starts.size:
            # a segment sum over each receiver's run of edges (one C loop, any batch axes)
            sums = np.add.reduceat(held * self.weights[:, None], self.segment_starts, axis=-2)
            out[..., self.segment_agents, :] += sums
        return out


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
    n = position_error.shape[-1]
    both = edges.coupling(
        np.concatenate([held_position_error, held_velocity_error], axis=-1),
        np.concatenate([position_error, velocity_error], axis=-1),
    )
    cx, cv = both[..., :n], both[..., n:]
    return (
        k11 * position_error + k12 * velocity_error + k21 * cx + k22 * cv + formation_acceleration
    )
