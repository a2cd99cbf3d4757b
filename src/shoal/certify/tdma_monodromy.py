"""The map of the TDMA closed loop over one round: the exact monodromy, and its flow per edge.

Between slot starts the errors flow by a matrix exponential; at each slot its sender's
broadcast is a jump. :func:`round_monodromy` composes them over a round (messages: the
errors and what each sender last sent, 4N states; relative information: one held value per
edge, 2N + 2E); :func:`edge_flow` is the per-edge flow the loss estimate steps. The verdict
read from the monodromy's spectrum is :mod:`shoal.certify.tdma`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.linalg

from shoal.certify.delay_margin import dense_edges, message_matrices
from shoal.certify.links import Hold, Information
from shoal.certify.theory import center_matrix


def edge_flow(
    K1: Sequence[float],
    K2: Sequence[float],
    laplacian: np.ndarray,
    information: Information,
    hold: Hold = Hold.ZERO_ORDER,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """F of [e; h] with one held value per edge, and the edges (receivers, senders).

    Parameters
    ----------
    K1, K2 : two numbers each
        The gains.
    laplacian : numpy.ndarray
        L, dense (N, N).
    information : Information
        ``messages`` (the receiver's own state is current) or ``relative``.
    hold : Hold
        ``zero-order`` or ``first-order``.
    """
    n_agents = laplacian.shape[0]
    receivers, senders, weights = dense_edges(laplacian)
    n, m = 2 * n_agents, 2 * receivers.size
    flow = np.zeros((n + m, n + m))
    if information == Information.MESSAGES:
        flow[:n, :n] = message_matrices(K1, K2, laplacian)[0]
    else:
        flow[:n, :n] = np.kron(np.eye(n_agents), center_matrix(K1))
    for e, (i, w) in enumerate(zip(receivers, weights, strict=True)):
        flow[2 * i + 1, n + 2 * e] += w * float(K2[0])
        flow[2 * i + 1, n + 2 * e + 1] += w * float(K2[1])
        if hold == Hold.FIRST_ORDER:
            flow[n + 2 * e, n + 2 * e + 1] = 1.0
    return flow, receivers, senders


def round_monodromy(
    K1: Sequence[float],
    K2: Sequence[float],
    laplacian: np.ndarray,
    slot: float,
    order: Sequence[int],
    information: Information = Information.MESSAGES,
    hold: Hold = Hold.ZERO_ORDER,
) -> np.ndarray:
    """The map of [e; h] over one round (module docstring), per axis.

    Parameters
    ----------
    K1, K2 : two numbers each
        The gains.
    laplacian : numpy.ndarray
        L (receiver rows), dense (N, N).
    slot : float
        The slot length T_s (s).
    order : sequence of int
        0-based senders of the slots of a round.
    information : Information
        ``messages`` (h: each sender's errors, 2N) or ``relative`` (h: each edge's sensed
        relative errors e_j - e_i, 2E; the protocol's term is then K2 sum_j w_ij h_ij).
    hold : Hold
        ``zero-order`` (h' = 0 between packets) or ``first-order`` (each held position
        error moves with its held velocity error: h_x' = h_v).

    Returns
    -------
    numpy.ndarray
        (4N, 4N) for messages, (2N + 2E, 2N + 2E) for relative.
    """
    if information == Information.MESSAGES:
        M0, M1 = message_matrices(K1, K2, laplacian)
        n = M0.shape[0]
        flow = np.zeros((2 * n, 2 * n))
        flow[:n, :n], flow[:n, n:] = M0, M1
        jumps = {j: ([n + 2 * j, n + 2 * j + 1], [(2 * j, 1.0)], [(2 * j + 1, 1.0)]) for j in order}
    else:
        flow, receivers, senders = edge_flow(K1, K2, laplacian, Information.RELATIVE, hold)
        n = 2 * laplacian.shape[0]
        jumps = {}
        for j in order:
            edges = np.flatnonzero(senders == j)
            rows = [n + 2 * e + c for e in edges for c in (0, 1)]
            jumps[j] = (rows, edges, receivers[edges])
    if hold == Hold.FIRST_ORDER and information == Information.MESSAGES:
        for row in range(n, flow.shape[0], 2):
            flow[row, row + 1] = 1.0  # h_x' = h_v (edge_flow sets it for relative)
    phi = scipy.linalg.expm(flow * slot)
    monodromy = np.eye(flow.shape[0])
    for sender in order:
        jumped = monodromy.copy()
        if information == Information.MESSAGES:
            rows = jumps[sender][0]
            jumped[rows] = monodromy[[2 * sender, 2 * sender + 1]]  # h_j <- e_j
        else:
            _, edges, recv = jumps[sender]
            for e, i in zip(edges, recv, strict=True):  # h_e <- e_j - e_i
                for c in (0, 1):
                    jumped[n + 2 * e + c] = monodromy[2 * sender + c] - monodromy[2 * i + c]
        monodromy = phi @ jumped
    return monodromy


def spectral_radius(
    K1: Sequence[float],
    K2: Sequence[float],
    laplacian: np.ndarray,
    slot: float,
    order: Sequence[int],
    information: Information = Information.MESSAGES,
    hold: Hold = Hold.ZERO_ORDER,
) -> float:
    """Rho of the round's monodromy (see :func:`round_monodromy` for the parameters).

    Parameters
    ----------
    K1, K2 : two numbers each
        The gains.
    laplacian : numpy.ndarray
        L, dense (N, N).
    slot : float
        T_s (s).
    order : sequence of int
        The slots' senders.
    information : Information
        ``messages`` or ``relative``.
    hold : Hold
        ``zero-order`` or ``first-order``.
    """
    monodromy = round_monodromy(K1, K2, laplacian, slot, order, information, hold)
    return float(np.abs(np.linalg.eigvals(monodromy)).max())
