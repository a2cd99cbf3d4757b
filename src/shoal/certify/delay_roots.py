"""The rightmost characteristic roots of one system with one constant delay.

For x' = M0 x + M1 x(t - tau): Chebyshev collocation of the solution operator gives the
candidates, and Newton's method on the exact characteristic equation
det(s I - M0 - M1 exp(-s tau)) = 0 makes them exact (:func:`rightmost_roots`).
"""

from __future__ import annotations

import numpy as np

#: Chebyshev intervals of the collocation (M): the rightmost roots to about 1e-10 for
#: |s tau| up to about 20; Newton's method then makes them exact.
COLLOCATION_POINTS = 24
#: Candidates refined per system (the rightmost ones of the collocation).
REFINED_ROOTS = 6


def chebyshev_matrix(m: int) -> tuple[np.ndarray, np.ndarray]:
    """The Chebyshev points x_k = cos(k pi / m) and their differentiation matrix.

    Trefethen's ``cheb`` (Spectral Methods in MATLAB, 2000), with the diagonal from the
    negative row sums.

    Parameters
    ----------
    m : int
        The intervals (m + 1 points).
    """
    x = np.cos(np.pi * np.arange(m + 1) / m)
    c = np.ones(m + 1)
    c[0] = c[-1] = 2.0
    c *= (-1.0) ** np.arange(m + 1)
    dx = x[:, None] - x[None, :]
    d = np.outer(c, 1.0 / c) / (dx + np.eye(m + 1))
    d -= np.diag(d.sum(axis=1))
    return x, d


def collocation_roots(M0: np.ndarray, M1: np.ndarray, tau: float, m: int) -> np.ndarray:
    """Eigenvalues of the delay equation's generator on m + 1 Chebyshev points.

    Parameters
    ----------
    M0, M1 : numpy.ndarray
        (n, n) each: e' = M0 e + M1 e(t - tau).
    tau : float
        The delay (s), > 0.
    m : int
        The Chebyshev intervals.
    """
    n = M0.shape[0]
    _, d = chebyshev_matrix(m)
    d = d * (2.0 / tau)  # theta = tau (x - 1) / 2 on [-tau, 0]
    size = n * (m + 1)
    generator = np.zeros((size, size), dtype=np.result_type(M0, M1, float))
    generator[:n, :n] = M0
    generator[:n, m * n :] = M1
    generator[n:, :] = np.kron(d[1:, :], np.eye(n))
    return np.linalg.eigvals(generator)


def refine_roots(M0: np.ndarray, M1: np.ndarray, tau: float, guesses: np.ndarray) -> np.ndarray:
    """Newton's method on det(s I - M0 - M1 e^{-s tau}) from each of ``guesses`` (NaN: failed).

    The step is -1 / tr(Delta(s)^-1 Delta'(s)) with Delta'(s) = I + tau M1 e^{-s tau}
    (Jacobi's formula), up to 40 steps, to a step below 1e-13 relative. The candidates'
    steps are taken together, one stacked solve per step, each candidate stopping at its own
    convergence. Should some Delta(s) be singular, the candidates still moving go on one by
    one from where they are, and the one whose Delta(s) is singular is a root to working
    precision.

    Parameters
    ----------
    M0, M1 : numpy.ndarray
        (n, n) each.
    tau : float
        The delay (s).
    guesses : numpy.ndarray
        (k,) complex starting guesses.
    """
    eye = np.eye(M0.shape[0])
    s = np.array(guesses, dtype=complex)
    roots = np.full(s.shape, np.nan, dtype=complex)
    active = np.arange(s.size)
    for _ in range(40):
        if active.size == 0:
            break
        with np.errstate(over="ignore", invalid="ignore"):  # a diverging candidate: failed
            e = np.exp(-s[active] * tau)[:, None, None]
            delta = s[active, None, None] * eye - M0 - M1 * e
            derivative = eye + tau * M1 * e
        try:
            trace = np.trace(np.linalg.solve(delta, derivative), axis1=1, axis2=2)
        except np.linalg.LinAlgError:  # a Delta(s) singular: s is a root to working precision
            if active.size == 1:
                roots[active] = s[active]
            else:
                for k in active:
                    roots[k] = refine_roots(M0, M1, tau, s[k : k + 1])[0]
            return roots
        with np.errstate(divide="ignore", invalid="ignore"):
            step = -1.0 / trace
        failed = (trace == 0) | ~np.isfinite(s[active] + step)
        s[active] = s[active] + step
        done = ~failed & (np.abs(step) <= 1e-13 * (1.0 + np.abs(s[active])))
        roots[active[done]] = s[active[done]]
        active = active[~failed & ~done]
    return roots


def rightmost_roots(M0: np.ndarray, M1: np.ndarray, tau: float) -> np.ndarray:
    """The rightmost characteristic roots, refined on the exact equation, rightmost first.

    Parameters
    ----------
    M0, M1 : numpy.ndarray
        (n, n) each: e' = M0 e + M1 e(t - tau).
    tau : float
        The delay (s); at 0 the eigenvalues of M0 + M1.
    """
    if tau <= 0.0:
        return _rightmost_first(np.linalg.eigvals(M0 + M1))
    m = max(COLLOCATION_POINTS, 2 * M0.shape[0])
    candidates = _rightmost_first(collocation_roots(M0, M1, tau, m))
    guesses = candidates[: REFINED_ROOTS * M0.shape[0]]
    roots = refine_roots(M0, M1, tau, guesses)
    kept = np.isfinite(roots) & (np.abs(roots - guesses) < 0.5 * (1.0 + np.abs(guesses)))
    refined = roots[kept]
    return _rightmost_first(refined if refined.size else candidates[:1])


def continued_roots(M0: np.ndarray, M1: np.ndarray, tau: float, previous: np.ndarray) -> np.ndarray:
    """Roots at ``tau`` by Newton's method from ``previous``, roots at a nearby delay.

    Each is a root of the exact equation (Newton's step fell below 1e-13 relative); the
    set may miss roots that ``previous`` did not lead to. Rightmost first, possibly empty.

    Parameters
    ----------
    M0, M1 : numpy.ndarray
        (n, n) each, at ``tau``.
    tau : float
        The delay (s), > 0.
    previous : numpy.ndarray
        (k,) complex roots at a nearby delay.
    """
    roots = refine_roots(M0, M1, tau, previous)
    return _rightmost_first(roots[np.isfinite(roots)])


def _rightmost_first(values: np.ndarray) -> np.ndarray:
    return values[np.argsort(-values.real, kind="stable")]
