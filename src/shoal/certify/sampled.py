"""Sampled-data control: the protocol evaluated every P seconds and held (zero-order hold).

An autopilot runs at 5-50 Hz and holds its command between ticks. With the command of
Eq. 14 computed at t_k = k P from the state then and held until t_{k+1}, each vehicle's
outer loop (a double integrator per axis) moves exactly as

    theta(t_{k+1}) = e^{A0 P} theta(t_k) + G(P) u_k,   A0 = [[0, 1], [0, 0]],
    G(P) = int_0^P e^{A0 s} ds B = [P^2 / 2, P]^T,

and per Laplacian mode lambda the disagreement maps by the 2 x 2 complex matrix

    Phi(lambda, P) = [[1, P], [0, 1]] + G(P) (K1 - lambda K2)

(K1, K2 as row vectors [k11, k12], [k21, k22]): the same reduction as Theorem 1's, with
the exact discretisation of the hold in place of the derivative (docs/runtime.md). The
sampled fleet reaches the formation iff every non-zero eigenvalue's Phi has spectral radius
below 1; as P -> 0, rho(Phi) = 1 + P max Re(eig(A - lambda B2 K2)) + O(P^2), so a design
that Theorem 1 certifies is stable for small enough P. The longest period is the first P at
which some mode's radius reaches 1: found on a geometric scan and refined by bisection.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: The scan for the longest period: from this (s), up by this factor, to at most this (s).
SCAN_START = 1e-4
SCAN_FACTOR = 1.05
SCAN_END = 1e4
#: Bisection steps refining the first crossing (relative width 1e-12 of the bracket).
REFINE_STEPS = 60


def mode_maps(K1: np.ndarray, K2: np.ndarray, eigenvalues: np.ndarray, period: float) -> np.ndarray:
    """Phi(lambda, P) for each eigenvalue: (..., 2, 2) complex.

    Parameters
    ----------
    K1, K2 : numpy.ndarray
        The gains, two numbers each.
    eigenvalues : numpy.ndarray
        Laplacian eigenvalues lambda (any shape).
    period : float
        P (s), > 0.
    """
    lam = np.asarray(eigenvalues, dtype=complex)[..., None]
    gain = np.asarray(K1, float)[None, :] - lam * np.asarray(K2, float)[None, :]  # (..., 2)
    hold = np.array([period**2 / 2.0, period])
    step = np.array([[1.0, period], [0.0, 1.0]], dtype=complex)
    return step + hold[:, None] * gain[..., None, :]


def largest_radius(K1: np.ndarray, K2: np.ndarray, eigenvalues: np.ndarray, period: float) -> float:
    """Max over the eigenvalues of the spectral radius of Phi(lambda, P).

    Parameters
    ----------
    K1, K2 : numpy.ndarray
    eigenvalues : numpy.ndarray
        The non-zero Laplacian eigenvalues.
    period : float
    """
    maps = mode_maps(K1, K2, eigenvalues, period)
    return float(np.abs(np.linalg.eigvals(maps)).max())


@dataclass(frozen=True)
class SampledCertificate:
    """``shoal design --json`` ``controller``.

    Attributes
    ----------
    period : float
        The controller's period P (s).
    radius : float
        The largest spectral radius of the modes' maps at P (< 1: stable).
    stable : bool
    longest_period : float or None
        The first period at which a mode's radius reaches 1 (s); None when none does up to
        SCAN_END (or the continuous-time design itself is not stable: then 0).
    """

    period: float
    radius: float
    stable: bool
    longest_period: float | None


def longest_period(K1: np.ndarray, K2: np.ndarray, eigenvalues: np.ndarray) -> float | None:
    """The first period P at which some mode's map reaches spectral radius 1 (s).

    0 when the design is unstable at the smallest period scanned; None when no crossing is
    found up to SCAN_END.

    Parameters
    ----------
    K1, K2 : numpy.ndarray
    eigenvalues : numpy.ndarray
        The non-zero Laplacian eigenvalues.
    """
    lo = SCAN_START
    if largest_radius(K1, K2, eigenvalues, lo) >= 1.0:
        return 0.0
    hi = lo * SCAN_FACTOR
    while largest_radius(K1, K2, eigenvalues, hi) < 1.0:
        lo, hi = hi, hi * SCAN_FACTOR
        if hi > SCAN_END:
            return None
    for _ in range(REFINE_STEPS):
        mid = 0.5 * (lo + hi)
        if largest_radius(K1, K2, eigenvalues, mid) < 1.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def certify_period(
    K1: np.ndarray, K2: np.ndarray, eigenvalues: np.ndarray, period: float
) -> SampledCertificate:
    """The sampled-data certificate at ``period``, with the longest period tolerated.

    Parameters
    ----------
    K1, K2 : numpy.ndarray
    eigenvalues : numpy.ndarray
        The non-zero Laplacian eigenvalues (an empty array for a single vehicle).
    period : float
        P (s), > 0.
    """
    lam = np.atleast_1d(np.asarray(eigenvalues, dtype=complex))
    if lam.size == 0:
        return SampledCertificate(period, 0.0, True, None)
    radius = largest_radius(K1, K2, lam, period)
    return SampledCertificate(period, radius, radius < 1.0, longest_period(K1, K2, lam))
