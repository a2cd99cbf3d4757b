"""The eigenvalue of smallest real part of a Laplacian block, with an answer that ends.

:meth:`shoal.graph.Topology.lambda2` splits a large Laplacian into the diagonal blocks of
its strongly connected components; this module answers for one block. Plain ARPACK
("smallest real part") crawls when eigenvalues crowd near zero, as on the rings, lattices
and chains users build (a directed 5000-ring ran for minutes), and on random digraphs its
answer is not proven the smallest. So, in order:

1. a uniform directed cycle has a closed form, lambda_k = d - w exp(2 pi i k / m);
2. a symmetric block (an undirected graph: lattices, small-world, scale-free) has real
   eigenvalues: shift-invert Lanczos around zero finds the smallest ones directly where
   an LU is cheap, preconditioned LOBPCG where it is not (hubs);
3. a normal block (L L^T = L^T L: directed rings with unequal-but-circulant weights,
   directed tori, Cayley graphs of abelian groups) has Re(lambda) equal to the eigenvalues
   of its symmetric part (L + L^T)/2 on the same eigenvectors, so route 2 answers it, and
   L restricted to the lowest eigenspace gives the imaginary part;
4. a non-root block is a nonsingular M-matrix, whose eigenvalue of smallest real part is
   real and also the one of smallest modulus: shift-invert answers it where an LU is
   cheap, a Collatz-Wielandt bracket where it is not;
5. any other root block whose LU is cheap (rings, chains, lattices: a small bandwidth)
   gets shift-invert Arnoldi around zero, its answer certified by a disk bound (below);
6. then, or at once for an expander (a random digraph: its RCM band a large share of its
   size, see :data:`EXPANDER_BAND`), only a certified lower bound is
   given (:mod:`shoal.graph.spectral_bounds`), which is what Theorem 2's gain needs; past the
   time budget, a clear error.

The disk bound: every eigenvalue z of a Laplacian block lies in a Gershgorin disk
|z - d_i| <= d_i (d_i the weighted in-degree), so |z|^2 <= 2 d_max Re z. An eigenvalue with
real part at most x is therefore within sqrt(2 d_max x) of zero, and once the eigenvalues
found nearest to zero reach past that radius, none with a smaller real part was missed.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.sparse import csgraph

from shoal.errors import ScenarioError
from shoal.graph.normal_blocks import (
    is_normal,
    normal_smallest,
    shift_delta,
    smallest_real,
    symmetric_smallest,
)
from shoal.graph.spectral_bounds import (
    BRACKET_TOLERANCE,
    OutOfTimeError,
    krylov_m_matrix_bracket,
    m_matrix_bracket,
    root_block_lower_bound,
)

#: Blocks up to this size are solved densely: numpy's eigvals takes 0.9 s at 1200 agents
#: and 3.5 s at 2000 (one thread), where the sparse routes took 8.9 s and 18 s on random
#: digraphs (their spectrum crowds the certificate's disk).
DENSE_BLOCK = 2000
#: Most eigenvalues the certified shift-invert asks for before it gives way to ARPACK (a
#: ring or chain certifies with a few dozen; an expander's disk holds its whole bulk).
CERTIFY_MAX_K = 128
#: Seconds one block's iterative solvers may take before the answer is given up.
TIME_BUDGET = 20.0
#: Share of the budget the certified shift-invert may take before the bound is given.
FIRST_SHARE = 0.6
#: Most LU entries (an RCM-bandwidth estimate) for which shift-invert is tried.
MAX_FILL = 100_000_000
#: A root block whose RCM bandwidth exceeds this share of its size has no small separator
#: (an expander): its LU fills in and the disk certificate would need its whole bulk. At
#: 10^4 and 10^5 agents, random digraphs (mean in-degree 3) measured 0.54, scale-free
#: graphs 0.52, small-world (4, 0.1) 0.21; lattices 0.01 and 0.003, directed tori 0.02
#: and 0.006, small-world (4, 0.01) 0.035. The 9,184-agent root block of a random digraph
#: took 9.0 s per LU (11.5 million entries) and never certified; smaller ones (2,283 and
#: 3,201 agents) took 2.5 s and 4.8 s to fail. A directed ring with 20 % random shortcuts
#: (0.15) did not certify either (3,000 and 10^4 agents).
EXPANDER_BAND = 0.1


@dataclass(frozen=True)
class SmallestRealPart:
    """What is proven about the smallest real part of a block's (non-zero) eigenvalues.

    Attributes
    ----------
    lower_bound : float
        ``Re(lambda) >= lower_bound`` for every eigenvalue (the zero of a root block left
        out); equal to ``eigenvalue.real`` when the eigenvalue is known.
    eigenvalue : complex or None
        The eigenvalue of smallest real part (non-negative imaginary part), when a route
        proved it; None when only the bound is certified.
    method : str
        The route that answered, as shown by ``shoal design``.
    """

    lower_bound: float
    eigenvalue: complex | None
    method: str

    @classmethod
    def exact(cls, value: complex, method: str) -> SmallestRealPart:
        """The answer of a route that found the eigenvalue itself.

        Parameters
        ----------
        value : complex
            The eigenvalue found.
        method : str
            The route's name.
        """
        return cls(float(value.real), complex(value), method)


def smallest_real_part(
    block: sp.csr_array, deflate: bool, budget: float | None = None
) -> SmallestRealPart:
    """The eigenvalue of smallest real part of a Laplacian block, or a certified bound.

    Parameters
    ----------
    block : scipy.sparse.csr_array
        The block L_CC of one strongly connected component (receiver rows).
    deflate : bool
        Whether it is the root block, whose rows sum to zero: its zero eigenvalue (simple)
        is left out, and lambda_2 of the whole graph may be its next one.
    budget : float, optional
        Seconds the iterative solvers may take (:data:`TIME_BUDGET` by default).

    Returns
    -------
    SmallestRealPart
        The eigenvalue (non-negative imaginary part: they come in conjugate pairs) where a
        route proves it, else a certified lower bound (:mod:`shoal.graph.spectral_bounds`).

    Raises
    ------
    ScenarioError
        When no route answers within the budget, with the reason.
    """
    budget = TIME_BUDGET if budget is None else budget
    m = block.shape[0]
    diag = np.asarray(block.diagonal(), dtype=float)
    if m <= DENSE_BLOCK:
        return SmallestRealPart.exact(_dense(block, deflate), "dense")
    cycle = _uniform_cycle(block, diag, deflate)
    if cycle is not None:
        return SmallestRealPart.exact(cycle, "closed form (uniform cycle)")
    deadline = time.perf_counter() + budget
    bandwidth = _rcm_bandwidth(block)
    fill = m * bandwidth
    symmetric = abs(block - block.T).max() == 0
    try:
        if symmetric:
            return SmallestRealPart.exact(
                symmetric_smallest(block, deflate, fill <= MAX_FILL), "symmetric"
            )
        if is_normal(block):
            return SmallestRealPart.exact(
                normal_smallest(block, deflate, fill <= MAX_FILL), "normal"
            )
        if not deflate:
            bracket = krylov_m_matrix_bracket(block, deadline)
            if bracket is not None and bracket[1] - bracket[0] <= BRACKET_TOLERANCE * float(
                diag.max()
            ):  # a certified bracket as narrow as an exact answer, without an LU
                return SmallestRealPart.exact(complex(0.5 * sum(bracket)), "Collatz-Wielandt")
            if fill <= MAX_FILL:  # an M-matrix: the smallest modulus is it
                return SmallestRealPart.exact(_nearest_zero(block, k=1)[0], "shift-invert")
            lower, upper = m_matrix_bracket(block, deadline)
            if upper - lower <= BRACKET_TOLERANCE * float(diag.max()):
                return SmallestRealPart.exact(complex(0.5 * (lower + upper)), "Collatz-Wielandt")
            if lower <= 0.0:  # out of time before the bracket says anything
                raise OutOfTimeError
            return SmallestRealPart(lower, None, "Collatz-Wielandt bound")
        if (
            fill <= MAX_FILL and bandwidth <= EXPANDER_BAND * m
        ):  # a ring, chain or lattice: a cheap LU
            share = time.perf_counter() + FIRST_SHARE * budget
            answer = _certified_shift_invert(block, diag, share)
            if answer is not None:
                return SmallestRealPart.exact(answer, "certified shift-invert")
        # an expander: no cheap LU, and lambda_2 on the edge of a crowded bulk
        return SmallestRealPart(root_block_lower_bound(block, deadline), None, "Lyapunov bound")
    except OutOfTimeError:
        raise _no_answer(m, budget) from None


def estimated_smallest_real(
    block: sp.csr_array, deflate: bool, budget: float | None = None
) -> complex:
    """ARPACK's estimate of the eigenvalue of smallest real part (not certified).

    For the blocks where :func:`smallest_real_part` proves only a bound. "Smallest real
    part" Arnoldi converges on a gapped spectrum, but on the edge of a crowded bulk its
    answer depends on the Krylov space (0.534 and 0.542 with 80 and 40 vectors on one
    91,540-agent random block): use it to look, not to certify.

    Parameters
    ----------
    block : scipy.sparse.csr_array
        The block L_CC of one strongly connected component (receiver rows).
    deflate : bool
        Whether it is the root block (its zero eigenvalue is left out).
    budget : float, optional
        Seconds ARPACK may take (:data:`TIME_BUDGET` by default).

    Returns
    -------
    complex
        With a non-negative imaginary part.

    Raises
    ------
    ScenarioError
        When ARPACK does not converge within the budget.
    """
    budget = TIME_BUDGET if budget is None else budget
    diag = np.asarray(block.diagonal(), dtype=float)
    try:
        return _arpack(block, diag, deflate, time.perf_counter() + budget)
    except OutOfTimeError:
        raise _no_answer(block.shape[0], budget) from None


def _no_answer(m: int, budget: float) -> ScenarioError:
    return ScenarioError(
        "topology",
        f"Re(lambda_2) of a strongly connected group of {m} agents did not converge in "
        f"{budget:g} s (its eigenvalues crowd near zero and its structure is too irregular "
        "for a direct solve); give K2 in the scenario to skip the Theorem 2 design",
    )


def _dense(block: sp.csr_array, deflate: bool) -> complex:
    """Brauer's shift moves the root block's zero past the Gershgorin bound 2 d_max."""
    m = block.shape[0]
    shift = 2.0 * float(block.diagonal().max()) + 1.0 if deflate else 0.0
    return smallest_real(np.linalg.eigvals(block.toarray() + (shift / m) * np.ones((m, m))))


def _uniform_cycle(block: sp.csr_array, diag: np.ndarray, deflate: bool) -> complex | None:
    """D - w exp(2 pi i k / m) when every agent hears exactly one other, all alike."""
    off = sp.csr_array(block - sp.diags_array(diag))
    off.eliminate_zeros()
    if off.nnz != block.shape[0] or np.any(np.diff(off.indptr) != 1):
        return None
    w = -off.data
    if np.ptp(w) != 0 or np.ptp(diag) != 0 or w[0] <= 0:
        return None
    m, d, w0 = block.shape[0], float(diag[0]), float(w[0])
    angle = 2.0 * math.pi / m if deflate else 0.0  # the root block's k = 0 is the zero
    return complex(d - w0 * math.cos(angle), w0 * math.sin(angle))


def _rcm_bandwidth(block: sp.csr_array) -> int:
    """The bandwidth after an RCM ordering: times the size, an upper estimate of the LU's entries."""
    pattern = sp.csr_array(abs(block) + abs(block.T))
    order = csgraph.reverse_cuthill_mckee(pattern, symmetric_mode=True)
    rows, cols = pattern[order][:, order].nonzero()
    return int(np.abs(rows - cols).max() + 1)


def _shifted_inverse(block: sp.csr_array) -> spla.LinearOperator:
    """(L + delta I)^-1 by one sparse LU (the slow step: factor once, apply many times)."""
    m = block.shape[0]
    lu = spla.splu(sp.csc_array(block + shift_delta(block) * sp.eye_array(m)), permc_spec="COLAMD")
    return spla.LinearOperator((m, m), matvec=lu.solve, dtype=float)


def _nearest_zero(
    block: sp.csr_array, k: int, inverse: spla.LinearOperator | None = None
) -> np.ndarray:
    """The k eigenvalues nearest zero (nearest -delta), by shift-invert Arnoldi on an LU.

    ``inverse`` is :func:`_shifted_inverse` of the block, when the caller has it already.
    """
    op = _shifted_inverse(block) if inverse is None else inverse
    mu = spla.eigs(op, k=k, which="LM", return_eigenvectors=False, tol=1e-12, maxiter=5000)
    values = 1.0 / mu - shift_delta(block)
    return values[np.argsort(np.abs(values))]


def _arpack(block: sp.csr_array, diag: np.ndarray, deflate: bool, until: float) -> complex:
    """ARPACK on the (deflated) block, stopped when ``until`` passes."""
    m = block.shape[0]
    shift = 2.0 * float(diag.max()) + 1.0 if deflate else 0.0
    ones = np.ones(m)

    def matvec(x: np.ndarray) -> np.ndarray:
        if time.perf_counter() > until:
            raise OutOfTimeError
        x = np.asarray(x).ravel()
        return block @ x + (shift / m) * x.sum() * ones

    op = spla.LinearOperator((m, m), matvec=matvec, dtype=float)
    # k = 1 with a 40-vector Krylov space and relative tolerance 1e-8: measured fastest on
    # 10^5-agent random digraphs (larger k or ncv gave the same value, slower). A 20-vector
    # space converged to a non-extreme eigenvalue there: do not shrink it.
    try:
        values = spla.eigs(
            op,
            k=1,
            ncv=min(40, m - 1),
            which="SR",
            return_eigenvectors=False,
            tol=1e-8,
            maxiter=50 * m,
        )
    except spla.ArpackNoConvergence:
        raise OutOfTimeError from None
    return smallest_real(values)


def _certified_shift_invert(
    block: sp.csr_array, diag: np.ndarray, deadline: float
) -> complex | None:
    """The root block's lambda_2 from the eigenvalues nearest zero, or None out of time.

    The answer stands once the disk bound shows that no eigenvalue of smaller real part
    lies beyond the ones found.
    """
    d_max = float(diag.max())
    inverse = _shifted_inverse(block)
    k = 8
    while time.perf_counter() < deadline and k < min(block.shape[0] - 2, CERTIFY_MAX_K + 1):
        values = _nearest_zero(block, k, inverse)
        rest = values[1:]  # the first is the zero eigenvalue
        best = smallest_real(rest)
        reach = float(np.abs(values).max())
        if math.sqrt(2.0 * d_max * max(best.real, 0.0)) < reach:
            return best
        k *= 2
    return None
