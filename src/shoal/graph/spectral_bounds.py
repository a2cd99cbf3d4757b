"""Certified bounds on a Laplacian block's smallest real part, where no eigenvalue is proven.

On a large random digraph (an expander) the eigenvalue of smallest real part sits on the
edge of a crowded bulk: no sparse factorisation is cheap, the disk certificate of
:mod:`shoal.graph.smallest_real_part` holds the whole bulk, and ARPACK's answer moves with its Krylov
space (0.534 and 0.542 on one 91,540-agent block). What Theorem 2 needs is less than the
eigenvalue: its gain ``K2 = B2^T P / c`` stabilises every eigenvalue with ``Re(lambda) >= c``,
so any certified lower bound c serves, conservatively. This module gives two.

The root block (rows sum to zero; strongly connected). Let xi > 0 be its left null vector
and R = diag(sqrt(xi)). The similar matrix M = R L R^-1 has the same eigenvalues, and
sqrt(xi) is both its left and its right null vector, so the other eigenvectors of M lie in
the orthogonal complement of sqrt(xi), which M maps into itself. An eigenvalue lambda there
with unit eigenvector v satisfies Re(lambda) = v* S v with S = (M + M^T)/2, hence
``Re(lambda) >= min { x^T S x : |x| = 1, x orthogonal to sqrt(xi) }``: the lowest eigenvalue
of a symmetric matrix (S is R^-1 (XI L + L^T XI)/2 R^-1, a scaled undirected Laplacian, so
that eigenvalue is positive). Its value is the "generalised algebraic connectivity" of a
digraph. LOBPCG finds it; its Ritz value less the residual norm is the bound. On random
digraphs it is 2 to 4 times below Re(lambda_2) (1,369 agents: 0.237 against 0.598). Like
every iterative route here it holds to solver tolerance, assuming LOBPCG's lowest Ritz value
belongs to the lowest eigenvalue (a block of four from a seeded random start; were it a
higher one, the bound would be too high) and that xi is the null vector (its residual is
checked before any bound is given).

A non-root block is an irreducible nonsingular M-matrix A = s I - B with B >= 0. Its
eigenvalue of smallest real part is real, tau = s - rho(B), and for every positive x the
Collatz-Wielandt bounds ``min_i (Bx)_i / x_i <= rho(B) <= max_i (Bx)_i / x_i`` bracket it;
power iteration tightens the bracket until it is the eigenvalue to rounding.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

#: Most power iterations for the left null vector of a large component before a sparse
#: direct solve (each is one product with the Laplacian: about 1 ms at 10^5 agents).
POWER_ITERATIONS = 5000
#: LOBPCG block size for the root bound (2 vectors took 3.7 s and 4 took 5.1 s at 91,540
#: agents; the wider block is the safer against converging to a higher eigenvalue).
BOUND_BLOCK = 4
#: LOBPCG tolerance, relative to the largest in-degree (the residual is subtracted anyway).
BOUND_TOLERANCE = 1e-6
#: Largest |L^T xi| (relative to d_max max xi) for which xi is taken as the null vector.
LEFT_RESIDUAL = 1e-9
#: The Collatz-Wielandt bracket is the eigenvalue once it is this narrow (times d_max).
BRACKET_TOLERANCE = 1e-12


class OutOfTimeError(Exception):
    """Raised from inside an iteration when its deadline has passed."""


def stationary_left_vector(lap: sp.csr_array) -> np.ndarray:
    """The left null vector of a strongly connected block's Laplacian, summing to one.

    Parameters
    ----------
    lap : scipy.sparse.csr_array
        A Laplacian (rows sum to zero) of a strongly connected graph.

    Returns
    -------
    numpy.ndarray
        xi > 0 with ``xi^T L = 0`` and ``sum(xi) = 1`` (u1~ of Lemma 5 on that block).
    """
    m = lap.shape[0]
    degree = np.asarray(lap.diagonal(), dtype=float)
    column_sums = np.asarray(lap.sum(axis=0)).ravel()
    if np.abs(column_sums).max() <= 1e-12 * degree.max():
        # balanced (every agent is heard as much as it hears: undirected graphs, rings,
        # tori): 1^T L = 0, so u1~ is uniform, exactly
        return np.full(m, 1.0 / m)
    if m <= 2000:
        # Replacing one equation of L^T u = 0 by 1^T u = 1 gives a nonsingular system:
        # range(L^T) is orthogonal to 1, so the dropped equation follows from the others.
        system = lap.T.toarray()
        system[0, :] = 1.0
        rhs = np.zeros(m)
        rhs[0] = 1.0
        return _normalised(np.linalg.solve(system, rhs))
    # y = D u is the stationary law of the walk P = D^-1 W (lazy, so aperiodic):
    # u^T L = 0  <=>  y^T P = y^T.
    walk = sp.diags_array(1.0 / degree) @ (sp.diags_array(degree) - lap)
    walk_t = sp.csr_array(walk.T)
    y = np.full(m, 1.0 / m)
    for _ in range(POWER_ITERATIONS):
        y_next = 0.5 * (y + walk_t @ y)
        if np.abs(y_next - y).max() < 1e-15 * y.max():
            return _normalised(y_next / degree)
        y = y_next
    # a slowly mixing graph (a weighted ring, a lattice with one-way links): such graphs
    # are geometric, with a cheap sparse LU. Fixing u_0 = 1, the other equations of
    # L^T u = 0 are a principal block of an irreducible singular M-matrix, hence
    # nonsingular, and keep the graph's sparsity
    lap_t = sp.csc_array(lap.T)
    rest = spla.splu(sp.csc_array(lap_t[1:, 1:]), permc_spec="COLAMD")
    u = np.empty(m)
    u[0] = 1.0
    u[1:] = rest.solve(-lap_t[1:, [0]].toarray().ravel())
    return _normalised(u)


def _normalised(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, None)
    return u / u.sum()


def timed_operator(m: int, apply: Callable[[np.ndarray], np.ndarray], deadline: float):
    """A linear operator that raises :class:`OutOfTimeError` once ``deadline`` has passed.

    Parameters
    ----------
    m : int
        Its size.
    apply : callable
        The product with a vector or a block of vectors.
    deadline : float
        A :func:`time.perf_counter` value.

    Returns
    -------
    scipy.sparse.linalg.LinearOperator
    """

    def checked(x: np.ndarray) -> np.ndarray:
        if time.perf_counter() > deadline:
            raise OutOfTimeError
        return apply(x)

    return spla.LinearOperator((m, m), matvec=checked, matmat=checked, dtype=float)


def root_block_lower_bound(block: sp.csr_array, deadline: float) -> float:
    """A certified lower bound on Re(lambda) over the root block's non-zero eigenvalues.

    Parameters
    ----------
    block : scipy.sparse.csr_array
        The root block's Laplacian (rows sum to zero, strongly connected).
    deadline : float
        A :func:`time.perf_counter` value; past it :class:`OutOfTimeError` is raised.

    Returns
    -------
    float
        c > 0 with ``Re(lambda) >= c`` for every non-zero eigenvalue (module docstring).

    Raises
    ------
    OutOfTimeError
        Out of time, or when no positive bound was reached.
    """
    m = block.shape[0]
    d_max = float(block.diagonal().max())
    xi = stationary_left_vector(block)
    left_residual = float(np.abs(block.T @ xi).max())
    if not (xi.min() > 0 and left_residual <= LEFT_RESIDUAL * d_max * float(xi.max())):
        raise OutOfTimeError
    root = np.sqrt(xi)
    scaled = sp.csr_array(sp.diags_array(root) @ block @ sp.diags_array(1.0 / root))
    sym = sp.csr_array(0.5 * (scaled + scaled.T))
    diag = np.asarray(sym.diagonal(), dtype=float)  # the in-degrees
    start = np.random.default_rng(0).standard_normal((m, BOUND_BLOCK))
    jacobi = timed_operator(m, lambda x: x / diag[:, None] if x.ndim == 2 else x / diag, deadline)
    with warnings.catch_warnings():  # its own accuracy warning; the residual is used here
        warnings.simplefilter("ignore", UserWarning)
        values, vectors = spla.lobpcg(
            sym,
            start,
            M=jacobi,
            Y=(root / np.linalg.norm(root))[:, None],
            largest=False,
            tol=BOUND_TOLERANCE * d_max,
            maxiter=2000,
        )
    lowest = int(np.argmin(values))
    vector = vectors[:, lowest] / np.linalg.norm(vectors[:, lowest])
    ritz = float(vector @ (sym @ vector))
    residual = float(np.linalg.norm(sym @ vector - ritz * vector))
    bound = ritz - residual
    if not bound > 0:
        raise OutOfTimeError
    return bound


def m_matrix_bracket(block: sp.csr_array, deadline: float) -> tuple[float, float]:
    """Collatz-Wielandt bounds on the smallest eigenvalue of a non-root block.

    Parameters
    ----------
    block : scipy.sparse.csr_array
        An irreducible nonsingular M-matrix (a non-root strongly connected block).
    deadline : float
        A :func:`time.perf_counter` value: the bracket reached by then is returned.

    Returns
    -------
    lower, upper : float
        ``lower <= tau <= upper``, tau the (real) eigenvalue of smallest real part; they
        agree to :data:`BRACKET_TOLERANCE` times d_max when the iteration converged.
    """
    diag = np.asarray(block.diagonal(), dtype=float)
    s = float(diag.max())
    shifted = sp.csr_array(2.0 * s * sp.eye_array(block.shape[0]) - block)  # B + s I, primitive
    x = np.ones(block.shape[0])
    lower, upper = 0.0, s
    while True:
        y = shifted @ x
        ratio = y / x
        lower = max(lower, 2.0 * s - float(ratio.max()))
        upper = min(upper, 2.0 * s - float(ratio.min()))
        if upper - lower <= BRACKET_TOLERANCE * s or time.perf_counter() > deadline:
            return lower, upper
        x = y / float(y.max())


def krylov_m_matrix_bracket(block: sp.csr_array, deadline: float) -> tuple[float, float] | None:
    """Collatz-Wielandt bounds on a non-root block's smallest eigenvalue, from a Krylov vector.

    The bracket min_i (A x)_i / x_i <= tau <= max_i (A x)_i / x_i holds for every positive
    x (A an irreducible nonsingular M-matrix); it is tight at the Perron vector of
    2 s I - A, which ARPACK finds in a few dozen products (0.09 s for the 9,175-agent
    block of a 10^4-agent random digraph, where a sparse LU took 15.5 s: an expander's
    factors fill in). None when ARPACK does not converge in time or its vector is not
    positive; the caller then takes the slower routes.

    Parameters
    ----------
    block : scipy.sparse.csr_array
        An irreducible nonsingular M-matrix (a non-root strongly connected block).
    deadline : float
        A :func:`time.perf_counter` value.
    """
    m = block.shape[0]
    s = float(block.diagonal().max())
    shifted = sp.csr_array(2.0 * s * sp.eye_array(m) - block)  # nonnegative, primitive
    try:
        _, vectors = spla.eigs(
            timed_operator(m, lambda x: shifted @ x, deadline),
            k=1,
            which="LR",
            ncv=min(40, m - 1),
            tol=1e-14,
            maxiter=100 * m,
            # a fixed start (the Perron vector is positive): ARPACK's own random start
            # depends on the calls made before in the process, and so did the bracket
            v0=np.full(m, 1.0 / np.sqrt(m)),
        )
    except (spla.ArpackNoConvergence, spla.ArpackError, OutOfTimeError):
        return None
    x = vectors[:, 0].real
    x = x * np.sign(x.sum())
    if not np.all(x > 0.0):
        return None
    ratio = (block @ x) / x
    return float(ratio.min()), float(ratio.max())
