"""A proven bound on the age of the information held: any delays, any losses, any schedule.

Over any channel, each receiver i holds of each sender j a value measured at some earlier
time t - tau_ij(t). Write the error of edge e = (i, j) as delta_e = z_e(t) - held_e, with
z_e = e_j (``messages``) or e_j - e_i (``relative``). Per axis the closed loop is then

    e' = M e - B delta,      M = I (x) A - L (x) G,   (B delta)_i = G sum_e w_e delta_e,

M the ideal closed loop (A = A_K1, G = B2 K2; Hurwitz when Theorem 1 holds with stable centre
modes). With a zero-order hold delta_e = integral of z_e' over [t - tau_e(t), t]; by
Cauchy-Schwarz this operator has L2 gain at most h for every tau_e(t) in [0, h], however it
varies (Kao and Lincoln, Automatica 40, 2004). The map from delta to z' is
T(s) = C s (sI - M)^-1 B (C picks z_e from e), with the realisation (M, B, C M, C B). By the
small-gain theorem the loop is stable whenever h ||T||_inf < 1: every age below

    h* = 1 / ||T||_inf

is tolerated, whatever makes it (a delay, a TDMA round, lost packets, a schedule that
changes). With a first-order hold (the position extrapolated with the sent velocity) the
position error is delta_x = integral over [t - tau, t] of (t - r) z_v'(r) dr, of gain at most
h^2 / sqrt(3), and delta_v has gain h; only z_v' drives them, so the condition reads
sqrt(h^4 / 3 + h^2) ||T_v||_inf < 1 with T_v the rows of z_v'.

On TDMA links an edge's information is at most (k + 1) rounds old when at most k packets in a
row are lost on it, so every k with (k + 1) N T_s <= h* is tolerated: the proven loss
tolerance. The bound is sufficient, not necessary: it is compared with the exact delay margin
(a constant delay is one admissible age) in the tests, and lies below it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from shoal.certify.cost import AGE_SECONDS, age_seconds
from shoal.certify.delay_margin import dense_edges, message_matrices
from shoal.certify.links import Hold, Information

#: Most agents for the bound (an H-infinity norm of a 2N-state, 2E-input system).
AGE_AGENTS = 60
#: Relative accuracy of the norm's bisection.
NORM_TOLERANCE = 1e-6


def age_loop(
    K1: Sequence[float], K2: Sequence[float], laplacian: np.ndarray, information: Information
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """M, B and C of the module docstring (per axis, agent-major, edges as in ``laplacian``).

    Parameters
    ----------
    K1, K2 : two numbers each
        The gains.
    laplacian : numpy.ndarray
        L (receiver rows), dense (N, N).
    information : Information
        ``messages`` (z_e = e_j) or ``relative`` (z_e = e_j - e_i).

    Returns
    -------
    M : numpy.ndarray
        (2N, 2N), the ideal closed loop.
    B : numpy.ndarray
        (2N, 2E): edge e's error enters its receiver's velocity through w_e G.
    C : numpy.ndarray
        (2E, 2N): z_e from e.
    """
    M0, M1 = message_matrices(K1, K2, laplacian)
    n = laplacian.shape[0]
    receivers, senders, weights = dense_edges(laplacian)
    G = np.array([[0.0, 0.0], [float(K2[0]), float(K2[1])]])
    B = np.zeros((2 * n, 2 * receivers.size))
    C = np.zeros((2 * receivers.size, 2 * n))
    for e, (i, j, w) in enumerate(zip(receivers, senders, weights, strict=True)):
        B[2 * i : 2 * i + 2, 2 * e : 2 * e + 2] = w * G
        C[2 * e : 2 * e + 2, 2 * j : 2 * j + 2] = np.eye(2)
        if information == Information.RELATIVE:
            C[2 * e : 2 * e + 2, 2 * i : 2 * i + 2] -= np.eye(2)
    return M0 + M1, B, C


def hinf_norm(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, tolerance: float = NORM_TOLERANCE
) -> float:
    """||C (sI - A)^-1 B + D||_inf of a stable system, from above.

    Bisection on gamma with the Hamiltonian test (Boyd, Balakrishnan and Kabamba 1989): for
    gamma > sigma_max(D), gamma exceeds the norm exactly when the Hamiltonian has no
    eigenvalue on the imaginary axis. The returned value is the upper end of the final
    bracket (an eigenvalue within 1e-7 of the axis, relative, counts as on it), so it is at
    least the norm to that tolerance.

    Parameters
    ----------
    A, B, C, D : numpy.ndarray
        The realisation; A Hurwitz.
    tolerance : float
        Relative width of the final bracket.
    """
    n = A.shape[0]
    frequencies = np.concatenate([[0.0], np.abs(np.linalg.eigvals(A))])
    low = max(_gain_at(A, B, C, D, w) for w in frequencies)
    low = max(low, float(np.linalg.norm(D, 2)))
    high = 2.0 * low + 1e-12
    scale = max(1.0, float(np.abs(A).max()))

    def below(gamma: float) -> bool:
        """Whether the norm is below gamma: no Hamiltonian eigenvalue on the imaginary axis."""
        R = gamma**2 * np.eye(D.shape[1]) - D.T @ D
        Ri = np.linalg.inv(R)
        top = A + B @ Ri @ D.T @ C
        H = np.block(
            [
                [top, B @ Ri @ B.T],
                [-C.T @ (np.eye(D.shape[0]) + D @ Ri @ D.T) @ C, -top.T],
            ]
        )
        eig = np.linalg.eigvals(H)
        return bool(np.all(np.abs(eig.real) > 1e-7 * scale * max(1.0, n / 10)))

    while not below(high):
        low, high = high, 2.0 * high
        if high > 1e150:  # A is (numerically) not Hurwitz: no finite norm
            return math.inf
    while high - low > tolerance * high:
        mid = 0.5 * (low + high)
        if below(mid):
            high = mid
        else:
            low = mid
    return high


def _gain_at(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, w: float) -> float:
    """sigma_max of the transfer at s = i w (a lower bound on the norm)."""
    G = C @ np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, B) + D
    return float(np.linalg.norm(G, 2))


def age_tolerance(
    K1: Sequence[float],
    K2: Sequence[float],
    laplacian: np.ndarray,
    information: Information = Information.MESSAGES,
    hold: Hold = Hold.ZERO_ORDER,
) -> float | None:
    """h*: every age of the held information below it keeps the fleet stable (proven).

    Parameters
    ----------
    K1, K2 : two numbers each
        The gains.
    laplacian : numpy.ndarray
        L, dense (N, N).
    information : Information
        ``messages`` or ``relative``.
    hold : Hold
        ``zero-order`` or ``first-order``.

    Returns
    -------
    float or None
        h* (s); None when the ideal closed loop M is not Hurwitz (no bound of this kind).
    """
    M, B, C = age_loop(K1, K2, laplacian, information)
    # a centre mode on the imaginary axis makes M marginal: rounding may put it either side
    if np.linalg.eigvals(M).real.max() >= -1e-9 * max(1.0, float(np.abs(M).max())):
        return None
    if not np.any(B):
        return math.inf
    out_C, out_D = C @ M, C @ B  # z' = C e' = C M e - C B delta
    if hold == Hold.ZERO_ORDER:
        return 1.0 / hinf_norm(M, B, out_C, out_D)
    rows = np.arange(1, C.shape[0], 2)  # the velocity parts z_v'
    gamma = hinf_norm(M, B, out_C[rows], out_D[rows])
    # sqrt(h^4 / 3 + h^2) gamma = 1  ->  h^2 = 1.5 (sqrt(1 + 4 / (3 gamma^2)) - 1)
    return math.sqrt(1.5 * (math.sqrt(1.0 + 4.0 / (3.0 * gamma**2)) - 1.0))


def bounded_age_tolerance(
    K1: Sequence[float],
    K2: Sequence[float],
    laplacian: np.ndarray,
    information: Information = Information.MESSAGES,
    hold: Hold = Hold.ZERO_ORDER,
) -> tuple[float | None, str]:
    """:func:`age_tolerance` within its bounds, or None and why it was not computed.

    The bounds: at most :data:`AGE_AGENTS` agents, and the norm's counted time
    (:func:`shoal.certify.cost.age_seconds`, edges included) within
    :data:`shoal.certify.cost.AGE_SECONDS`.

    Parameters
    ----------
    K1, K2 : two numbers each
        The gains.
    laplacian : numpy.ndarray
        L, dense (N, N).
    information, hold : Information, Hold
        As :func:`age_tolerance`.

    Returns
    -------
    (float or None, str)
        h* (None when it was not computed or does not exist) and, when not computed, the
        reason (else "").
    """
    n = laplacian.shape[0]
    if n > AGE_AGENTS:
        return None, f"the age bound takes at most {AGE_AGENTS} agents ({n} here)"
    edges = dense_edges(laplacian)[0].size
    needed = age_seconds(n, edges)
    if needed > AGE_SECONDS:
        return None, (
            f"the age bound is not computed: its norm over {edges} edges ({2 * edges} inputs) "
            f"needs about {needed:.3g} s, more than {AGE_SECONDS:g} s"
        )
    return age_tolerance(K1, K2, laplacian, information, hold), ""


def losses_tolerated(tolerance: float | None, round_length: float) -> int | None:
    """The longest run of lost packets per edge that the bound ``tolerance`` covers.

    Parameters
    ----------
    tolerance : float or None
        h* (s).
    round_length : float
        The TDMA round N T_s (s).

    Returns
    -------
    int or None
        k with (k + 1) round <= h*; None when even lossless rounds exceed it (or no bound).
    """
    if tolerance is None or tolerance < round_length or math.isinf(tolerance):
        return None  # nothing proven (or no edge at all: no information to age)
    return math.floor(tolerance / round_length) - 1
