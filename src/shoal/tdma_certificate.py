"""The protocol over TDMA links: stability from the exact monodromy over one round.

Per axis, with e the formation errors (2N) and h the errors each sender last broadcast
(2N), the closed loop over broadcast slots is linear and periodic. Within a slot nothing is
received: e' = M0 e + M1 h, h' = 0, with M0 = I (x) A - D (x) G and M1 = W (x) G (the
receiver's own state is current; G = B2 K2). At the start of slot k its sender j = order[k]
broadcasts: h_j <- e_j, a jump J_j. With ``relative`` information h holds, per edge, the
relative errors e_j - e_i sensed in j's slot, e_i' = A e_i + G sum_j w_ij h_ij, and j's slot
sets h_ij <- e_j - e_i on each of its edges. Over one round the state maps by the monodromy

    M = Phi J_{order[N-1]} ... Phi J_{order[0]},   Phi = exp([[M0, M1], [0, 0]] T_s),

exactly (no discretisation: the flow between jumps is a matrix exponential). The fleet
converges when every eigenvalue of M is inside the unit circle; the spectral radius rho
gives the worst convergence rate -ln(rho) / (N T_s) and the time to divide the formation
error by 100. The verdict covers the whole fleet, centre included (as for message delays
on unequal in-degrees), so it is given for stable centre modes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from shoal.delay_margin import message_matrices
from shoal.theory import center_matrix

#: The slot scan for the first loss of stability grows the slot by this factor.
SCAN_FACTOR = 1.1
#: Shortest and longest slot (s) scanned.
SCAN_RANGE = (1e-3, 1e3)
#: Most agents for the scan (about 170 monodromies: 0.2 s at 12 agents, 15 s at 30).
SCAN_AGENTS = 12
#: Most agents for the verdict itself (one monodromy of 4N x 4N: about 3 s at 100).
MONODROMY_AGENTS = 150


@dataclass(frozen=True)
class TdmaVerdict:
    """Stability of the protocol over TDMA links, and how far the slot may grow.

    Attributes
    ----------
    spectral_radius : float
        rho of the round's monodromy at the channel's slot.
    convergence_rate : float
        -ln(rho) / round (1/s): negative when the fleet diverges.
    time_to_hundredth : float or None
        ln(100) / rate (s): how long dividing the formation error by 100 takes; None when
        it never does.
    longest_stable_slot : float or None
        The slot (s) at which stability is first lost as the slot grows (None: not lost up
        to the scan's end, or not scanned).
    scanned : bool
        Whether that scan ran (at most :data:`SCAN_AGENTS` agents).
    every_slot_stable : bool or None
        The scan found stability at every slot of :data:`SCAN_RANGE`; None when not scanned.
    """

    spectral_radius: float
    convergence_rate: float
    time_to_hundredth: float | None
    longest_stable_slot: float | None
    scanned: bool
    every_slot_stable: bool | None = None


def round_monodromy(
    K1: Sequence[float], K2: Sequence[float], laplacian: np.ndarray, slot: float,
    order: Sequence[int], information: str = "messages", hold: str = "zero-order",
) -> np.ndarray:  # fmt: skip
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
    information : str
        ``messages`` (h: each sender's errors, 2N) or ``relative`` (h: each edge's sensed
        relative errors e_j - e_i, 2E; the protocol's term is then K2 sum_j w_ij h_ij).
    hold : str
        ``zero-order`` (h' = 0 between packets) or ``first-order`` (each held position
        error moves with its held velocity error: h_x' = h_v).

    Returns
    -------
    numpy.ndarray
        (4N, 4N) for messages, (2N + 2E, 2N + 2E) for relative.
    """
    if information == "messages":
        M0, M1 = message_matrices(K1, K2, laplacian)
        n = M0.shape[0]
        flow = np.zeros((2 * n, 2 * n))
        flow[:n, :n], flow[:n, n:] = M0, M1
        jumps = {j: ([n + 2 * j, n + 2 * j + 1], [(2 * j, 1.0)], [(2 * j + 1, 1.0)]) for j in order}
    else:
        n_agents = laplacian.shape[0]
        receivers, senders = np.nonzero(np.diag(np.diag(laplacian)) - laplacian)
        weights = -laplacian[receivers, senders]
        n, m = 2 * n_agents, 2 * receivers.size
        flow = np.zeros((n + m, n + m))
        flow[:n, :n] = np.kron(np.eye(n_agents), center_matrix(K1))
        k21, k22 = float(K2[0]), float(K2[1])
        for e, (i, w) in enumerate(zip(receivers, weights, strict=True)):
            # v_i' += w (k21 h_e,x + k22 h_e,v)
            flow[2 * i + 1, n + 2 * e] += w * k21
            flow[2 * i + 1, n + 2 * e + 1] += w * k22
        jumps = {}
        for j in order:
            edges = np.flatnonzero(senders == j)
            rows = [n + 2 * e + c for e in edges for c in (0, 1)]
            jumps[j] = (rows, edges, receivers[edges])
    if hold == "first-order":
        for row in range(n, flow.shape[0], 2):
            flow[row, row + 1] = 1.0  # h_x' = h_v
    phi = scipy.linalg.expm(flow * slot)
    monodromy = np.eye(flow.shape[0])
    for sender in order:
        jumped = monodromy.copy()
        if information == "messages":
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
    K1: Sequence[float], K2: Sequence[float], laplacian: np.ndarray, slot: float,
    order: Sequence[int], information: str = "messages", hold: str = "zero-order",
) -> float:  # fmt: skip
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
    information : str
        ``messages`` or ``relative``.
    hold : str
        ``zero-order`` or ``first-order``.
    """
    monodromy = round_monodromy(K1, K2, laplacian, slot, order, information, hold)
    return float(np.abs(np.linalg.eigvals(monodromy)).max())


def tdma_verdict(
    K1: Sequence[float], K2: Sequence[float], laplacian: np.ndarray, slot: float,
    order: Sequence[int], information: str = "messages", hold: str = "zero-order",
) -> TdmaVerdict | None:  # fmt: skip
    """Stability at ``slot``, the convergence it implies, and the first unstable slot.

    Parameters
    ----------
    K1, K2 : two numbers each
        The gains.
    laplacian : numpy.ndarray
        L, dense (N, N).
    slot : float
        The channel's slot (s).
    order : sequence of int
        The slots' senders (0-based).
    information : str
        ``messages`` or ``relative``.
    hold : str
        ``zero-order`` or ``first-order``.

    Returns
    -------
    TdmaVerdict or None
        None when the centre modes are not stable (the whole-fleet verdict does not apply).
    """
    if not np.all(np.linalg.eigvals(center_matrix(K1)).real < 0):
        return None
    n = laplacian.shape[0]
    rho = spectral_radius(K1, K2, laplacian, slot, order, information, hold)
    rate = -math.log(rho) / (n * slot) if rho > 0 else math.inf
    hundredth = math.log(100.0) / rate if rate > 0 else None
    longest, every = None, None
    scanned = n <= SCAN_AGENTS
    if scanned:
        longest = _first_unstable_slot(K1, K2, laplacian, order, information, hold)
        every = longest is None and (
            spectral_radius(K1, K2, laplacian, SCAN_RANGE[0], order, information, hold) < 1.0
        )
    return TdmaVerdict(rho, rate, hundredth, longest, scanned, every)


def _first_unstable_slot(
    K1: Sequence[float], K2: Sequence[float], laplacian: np.ndarray, order: Sequence[int],
    information: str, hold: str,
) -> float | None:  # fmt: skip
    """Scan the slot upward by :data:`SCAN_FACTOR`, then bisect the first loss to 1e-9."""

    def radius(slot: float) -> float:
        return spectral_radius(K1, K2, laplacian, slot, order, information, hold)

    low = SCAN_RANGE[0]
    if radius(low) >= 1.0:
        return None  # unstable even at the shortest slot: no stable range to report
    high = low * SCAN_FACTOR
    while radius(high) < 1.0:
        low, high = high, high * SCAN_FACTOR
        if high > SCAN_RANGE[1]:
            return None
    while high - low > 1e-9 * high:
        mid = 0.5 * (low + high)
        if radius(mid) < 1.0:
            low = mid
        else:
            high = mid
    return 0.5 * (low + high)
