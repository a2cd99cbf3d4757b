"""K1 from the centre's modes, Theorem 1's stability condition and Theorem 2's gain.

Theorem 1's feasibility condition is in :mod:`shoal.certify.feasibility` and the formation
centre of Lemma 5 in :mod:`shoal.certify.center`.

Notation: per axis each agent is a double integrator with theta_i = [x_i, v_i];
B1 = [1, 0]^T, B2 = [0, 1]^T; K1 = [k11, k12], K2 = [k21, k22] act identically on every
axis; A = B2 K1 + B1 B2^T = [[0, 1], [k11, k12]] is the dynamics of the formation centre.
Graphs are in the receiver-row convention (W[i, j] > 0: agent i hears agent j).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from shoal.errors import InternalConsistencyError, ScenarioError

B1 = np.array([[1.0], [0.0]])
B2 = np.array([[0.0], [1.0]])


class UnstableCenterWarning(UserWarning):
    """The chosen K1 puts a centre motion mode in the right half-plane: c(t) diverges."""


def _gain(K: Sequence[float], name: str) -> np.ndarray:
    k = np.asarray(K, dtype=float)
    if k.shape != (2,) or not np.all(np.isfinite(k)):
        raise ScenarioError(
            f"gains.{name}", f"expected two finite numbers [k_{name[1]}1, k_{name[1]}2], got {K!r}"
        )
    return k


def center_matrix(K1: Sequence[float]) -> np.ndarray:
    """A = B2 K1 + B1 B2^T = [[0, 1], [k11, k12]], the centre's dynamics (paper Eq. 17).

    Parameters
    ----------
    K1 : two numbers
        [k11, k12].
    """
    k11, k12 = _gain(K1, "K1")
    return np.array([[0.0, 1.0], [k11, k12]])


# ---------------------------------------------------------------------------- K1 and modes
def k1_from_modes(modes: Sequence[complex]) -> np.ndarray:
    """K1 that places the centre's motion modes (eigenvalues of A) at ``modes``.

    ``s^2 - k12 s - k11 = (s - p1)(s - p2)``, so ``k12 = p1 + p2`` and ``k11 = -p1 p2``.

    Parameters
    ----------
    modes : two complex numbers
        A conjugate pair or two real numbers.

    Raises
    ------
    ScenarioError
        Not two modes, or a complex pair that is not conjugate.

    Warns
    -----
    UnstableCenterWarning
        When a mode has a positive real part.

    Examples
    --------
    >>> k1_from_modes([-1.0, -2.0])
    array([-2., -3.])
    """
    p = np.asarray(modes, dtype=complex)
    if p.shape != (2,) or not np.all(np.isfinite(p)):
        raise ScenarioError("gains.center_modes", f"expected two finite modes, got {modes!r}")
    scale = 1.0 + np.abs(p).max()
    is_complex = abs(p[0].imag) > 1e-12 * scale or abs(p[1].imag) > 1e-12 * scale
    if is_complex and abs(p[0] - np.conj(p[1])) > 1e-9 * scale:
        raise ScenarioError(
            "gains.center_modes",
            f"complex modes must be a conjugate pair, got {p[0]} and {p[1]}",
        )
    k12 = float((p[0] + p[1]).real)
    k11 = float((-p[0] * p[1]).real)
    k1 = np.array([k11, k12])
    warn_if_unstable(k1)
    return k1


def center_modes(K1: Sequence[float]) -> np.ndarray:
    """The centre's motion modes: the eigenvalues of A, roots of s^2 - k12 s - k11.

    Parameters
    ----------
    K1 : two numbers
        [k11, k12].

    Returns
    -------
    numpy.ndarray
        Two complex modes.
    """
    k11, k12 = _gain(K1, "K1")
    disc = complex(k12 * k12 + 4.0 * k11)
    root = np.sqrt(disc)
    modes = np.array([(k12 + root) / 2.0, (k12 - root) / 2.0])
    return modes[np.lexsort((modes.imag, modes.real))][::-1] if disc.real >= 0 else modes


def warn_if_unstable(K1: Sequence[float]) -> bool:
    """Warn (and return True) when a centre mode of K1 has a positive real part.

    Parameters
    ----------
    K1 : two numbers
        [k11, k12].
    """
    modes = center_modes(K1)
    if np.max(modes.real) > 1e-12:
        warnings.warn(
            f"K1 = {np.asarray(K1, float).tolist()} puts a centre mode at "
            f"{complex(modes[np.argmax(modes.real)]):.4g}: the formation centre diverges",
            UnstableCenterWarning,
            stacklevel=2,
        )
        return True
    return False


# ---------------------------------------------------------------------------- Theorem 1 (2)
def hurwitz_conditions(
    K1: Sequence[float], K2: Sequence[float], eigenvalue: complex | np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """c1 and c2 of the complex Hurwitz test of A - lambda B2 K2 (docs/theory.md §3, Lemma 4).

    The characteristic polynomial is s^2 + a1 s + a2 with a1 = -k12 + lambda k22 and
    a2 = -k11 + lambda k21. It is Hurwitz iff

    - c1 = -k12 + Re(lambda) k22 > 0, and
    - c2 = c1 psi - Im(lambda)^2 k21^2 > 0, with
      psi = k12 k11 - Re(lambda)(k12 k21 + k11 k22) + |lambda|^2 k21 k22.

    Parameters
    ----------
    K1, K2 : two numbers each
        [k11, k12] and [k21, k22].
    eigenvalue : complex or array of complex
        Laplacian eigenvalue(s) lambda_i; the result is vectorised over them.

    Returns
    -------
    c1, c2 : numpy.ndarray
    """
    k11, k12 = _gain(K1, "K1")
    k21, k22 = _gain(K2, "K2")
    lam = np.asarray(eigenvalue, dtype=complex)
    re, im = lam.real, lam.imag
    c1 = -k12 + re * k22
    psi = k12 * k11 - re * (k12 * k21 + k11 * k22) + (re * re + im * im) * k21 * k22
    c2 = c1 * psi - im * im * k21 * k21
    return c1, c2


def subsystem_matrices(
    K1: Sequence[float], K2: Sequence[float], eigenvalue: np.ndarray
) -> np.ndarray:
    """A - lambda_i B2 K2 for each eigenvalue, shaped (..., 2, 2) complex.

    Parameters
    ----------
    K1, K2 : two numbers each
        The gains.
    eigenvalue : array of complex
        Laplacian eigenvalues lambda_i, any shape.
    """
    k21, k22 = _gain(K2, "K2")
    lam = np.asarray(eigenvalue, dtype=complex)[..., None, None]
    return center_matrix(K1) - lam * (B2 @ np.array([[k21, k22]]))


def fastest_mode(K1: Sequence[float], K2: Sequence[float], eigenvalues: np.ndarray) -> float:
    """Largest |s| over the eigenvalues s of A and of every A - lambda_i B2 K2 (1/s).

    An explicit fixed-step integrator needs dt * |s| inside its stability region for each
    of these modes (:meth:`shoal.sim.rk4.RK4.stability_warning`).

    Parameters
    ----------
    K1, K2 : two numbers each
        The gains.
    eigenvalues : array of complex
        The non-zero Laplacian eigenvalues considered.
    """
    lam = np.concatenate([[0.0], np.atleast_1d(np.asarray(eigenvalues, dtype=complex))])
    return float(np.abs(np.linalg.eigvals(subsystem_matrices(K1, K2, lam))).max())


def subsystem_max_real_part(
    K1: Sequence[float], K2: Sequence[float], eigenvalue: np.ndarray
) -> np.ndarray:
    """Largest real part of the eigenvalues of A - lambda B2 K2 (direct, by numpy.linalg).

    Parameters
    ----------
    K1, K2 : two numbers each
        The gains.
    eigenvalue : array of complex
        Laplacian eigenvalues lambda_i, any shape.
    """
    return np.linalg.eigvals(subsystem_matrices(K1, K2, eigenvalue)).real.max(axis=-1)


@dataclass(frozen=True)
class StabilityReport:
    """Theorem 1, condition 2, for every non-zero Laplacian eigenvalue.

    Attributes
    ----------
    stable : bool
        Every A - lambda_i B2 K2 (i = 2..N) is Hurwitz.
    eigenvalues, c1, c2, max_real_part : numpy.ndarray
        Per non-zero eigenvalue: lambda_i, the two Hurwitz-test numbers, and the largest
        real part of the eigenvalues of A - lambda_i B2 K2.
    complete : bool
        Whether every non-zero eigenvalue was checked (False for a sparse large graph,
        where only lambda_2 is known).
    """

    stable: bool
    eigenvalues: np.ndarray
    c1: np.ndarray
    c2: np.ndarray
    max_real_part: np.ndarray
    complete: bool = True

    @property
    def worst(self) -> int:
        """Index of the eigenvalue with the largest subsystem real part."""
        return int(np.argmax(self.max_real_part))


def stability(
    K1: Sequence[float], K2: Sequence[float], eigenvalues: np.ndarray, complete: bool = True
) -> StabilityReport:
    """Theorem 1, condition 2: A - lambda_i B2 K2 Hurwitz for every non-zero lambda_i.

    Two independent routes must agree: the complex Hurwitz test (c1 > 0, c2 > 0) and the
    direct eigenvalues. Where the largest real part is within 1e-9 (relative) of zero the
    subsystem is marginal and reported not stable whatever the rounding of c2.

    Parameters
    ----------
    K1, K2 : two numbers each
    eigenvalues : array of complex
        lambda_2..lambda_N (the zero eigenvalue excluded: docs/theory.md §3).
    complete : bool
        Whether ``eigenvalues`` is the whole non-zero spectrum.

    Raises
    ------
    InternalConsistencyError
        When the two routes disagree away from the margin (a bug, never user error).
    """
    lam = np.atleast_1d(np.asarray(eigenvalues, dtype=complex))
    c1, c2 = hurwitz_conditions(K1, K2, lam)
    max_re = subsystem_max_real_part(K1, K2, lam)
    scale = 1.0 + np.abs(subsystem_matrices(K1, K2, lam)).max(axis=(-2, -1))
    marginal = np.abs(max_re) <= 1e-9 * scale
    by_test = (c1 > 0) & (c2 > 0)
    by_eig = max_re < 0
    disagree = (by_test != by_eig) & ~marginal
    if np.any(disagree):
        k = int(np.flatnonzero(disagree)[0])
        raise InternalConsistencyError(
            f"Hurwitz test and eigenvalues disagree at lambda = {lam[k]}: c1 = {c1[k]}, "
            f"c2 = {c2[k]}, max Re = {max_re[k]}"
        )
    ok = by_eig & ~marginal
    return StabilityReport(bool(np.all(ok)), lam, c1, c2, max_re, complete)


# ---------------------------------------------------------------------------- Theorem 2
@dataclass(frozen=True)
class Theorem2Gain:
    """K2 = Re(lambda_2)^-1 B2^T P with P the stabilising solution of the ARE.

    Attributes
    ----------
    K2 : numpy.ndarray
        [k21, k22].
    P : numpy.ndarray
        2x2 symmetric positive definite, P A + A^T P - P B2 B2^T P + I = 0.
    re_lambda2 : float
        The Re(lambda_2) used.
    riccati_residual : float
        Largest entry of |P A + A^T P - P B2 B2^T P + I|.
    """

    K2: np.ndarray
    P: np.ndarray
    re_lambda2: float
    riccati_residual: float


def theorem2_gain(K1: Sequence[float], re_lambda2: float) -> Theorem2Gain:
    """K2 by Theorem 2: K2 = Re(lambda_2)^-1 B2^T P, P A + A^T P - P B2 B2^T P + I = 0.

    Parameters
    ----------
    K1 : two numbers
        Fixes A = [[0, 1], [k11, k12]].
    re_lambda2 : float
        Smallest real part of a non-zero Laplacian eigenvalue (> 0 with a spanning tree).

    Raises
    ------
    ScenarioError
        If re_lambda2 <= 0 (no spanning tree).

    Examples
    --------
    >>> theorem2_gain([-2.0, -1.2], 1 - np.cos(2 * np.pi / 5)).K2.round(4)
    array([0.3416, 0.733 ])
    """
    if not np.isfinite(re_lambda2) or re_lambda2 <= 0:
        raise ScenarioError("topology", f"Theorem 2 needs Re(lambda_2) > 0, got {re_lambda2}")
    A = center_matrix(K1)
    P = sla.solve_continuous_are(A, B2, np.eye(2), np.eye(1))
    P = 0.5 * (P + P.T)
    residual = P @ A + A.T @ P - P @ B2 @ B2.T @ P + np.eye(2)
    K2 = (B2.T @ P).ravel() / re_lambda2
    return Theorem2Gain(K2, P, float(re_lambda2), float(np.abs(residual).max()))


def lyapunov_margins(
    K1: Sequence[float], K2: Sequence[float], P: np.ndarray, eigenvalues: np.ndarray
) -> np.ndarray:
    """Largest eigenvalue of (A_i^H P + P A_i), A_i = A - lambda_i B2 K2, per eigenvalue.

    Negative for every i means P is a common Lyapunov matrix: every subsystem is stable
    (the proof of Theorem 2).

    Parameters
    ----------
    K1, K2 : two numbers each
        The gains.
    P : numpy.ndarray
        The Riccati solution of Theorem 2, (2, 2).
    eigenvalues : array of complex
        The non-zero Laplacian eigenvalues.
    """
    Ai = subsystem_matrices(K1, K2, np.atleast_1d(eigenvalues))
    sym = np.conj(np.swapaxes(Ai, -1, -2)) @ P + P @ Ai
    return np.linalg.eigvalsh(sym).max(axis=-1)
