"""Symmetric and normal Laplacian blocks: real parts from a symmetric eigenproblem.

A symmetric block (an undirected graph) has real eigenvalues; a normal one (L L^T = L^T L:
directed rings and tori, circulants) has Re(lambda) equal to the eigenvalues of its
symmetric part on the same eigenvectors. Both are answered by the lowest eigenpairs of a
symmetric matrix: shift-invert Lanczos where an LU is cheap, Jacobi-preconditioned LOBPCG
where it is not (:mod:`shoal.graph.smallest_real_part` decides which and calls these).
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from shoal.errors import InternalConsistencyError
from shoal.graph.spectral_bounds import OutOfTimeError

#: Most LOBPCG iterations (each a few products with the block; 10^5 agents: about 5 ms).
LOBPCG_ITERATIONS = 2000
#: A block is normal when ||L L^T - L^T L||_max <= this times ||L||_max^2 (exact
#: arithmetic gives 0 on rings and tori with equal weights; rounding gives about 1e-16).
NORMAL_TOLERANCE = 1e-13
#: Eigenvalues of the symmetric part within this (times d_max) of the lowest are one cluster.
CLUSTER_TOLERANCE = 1e-9
#: Rounds of completing that eigenspace by L's image (each adds the missing directions).
CLOSURE_ROUNDS = 8


def smallest_real(values: np.ndarray) -> complex:
    """The value of smallest real part (then smallest |imaginary part|), imaginary part >= 0.

    Parameters
    ----------
    values : numpy.ndarray
        Eigenvalues (complex), non-empty.
    """
    best = values[np.lexsort((np.abs(values.imag), values.real))][0]
    return complex(best.real, abs(best.imag))


def shift_delta(block: sp.csr_array) -> float:
    """The shift off zero of the shift-inverts (1e-6 of the largest in-degree).

    Parameters
    ----------
    block : scipy.sparse.csr_array
        A Laplacian block.
    """
    return 1e-6 * float(block.diagonal().max())


def symmetric_smallest(block: sp.csr_array, deflate: bool, cheap_lu: bool) -> complex:
    """Real spectrum: the smallest eigenvalue, the root block's zero left out.

    Parameters
    ----------
    block : scipy.sparse.csr_array
        A Laplacian block (receiver rows).
    deflate : bool
        Whether it is the root block (its zero eigenvalue left out).
    cheap_lu : bool
        Whether a sparse LU is affordable (shift-invert Lanczos; else LOBPCG).
    """
    values, _ = lowest_symmetric(block, 1, deflate, cheap_lu)
    return complex(values[0])


def lowest_symmetric(
    sym: sp.csr_array, k: int, deflate: bool, cheap_lu: bool
) -> tuple[np.ndarray, np.ndarray]:
    """The k lowest eigenpairs of a symmetric block: shift-invert Lanczos or LOBPCG.

    The root block's zero eigenvector is the vector of ones and is left out: Lanczos
    finds it and drops it, LOBPCG searches orthogonally to it.

    Parameters
    ----------
    sym : scipy.sparse.csr_array
        A symmetric block.
    k : int
        How many eigenpairs.
    deflate : bool
        Whether it is the root block (its zero eigenvalue left out).
    cheap_lu : bool
        Whether a sparse LU is affordable (shift-invert Lanczos; else LOBPCG).

    Returns
    -------
    values : numpy.ndarray
        Ascending, shape (k,).
    vectors : numpy.ndarray
        Orthonormal columns, shape (m, k).
    """
    m = sym.shape[0]
    diag = np.asarray(sym.diagonal(), dtype=float)
    if cheap_lu:
        values, vectors = spla.eigsh(
            sp.csc_array(sym), k=k + deflate, sigma=-shift_delta(sym), which="LM"
        )
        order = np.argsort(values)[int(deflate) :]
        return values[order], vectors[:, order]
    # hubs (scale-free graphs) make the LU fill in; Jacobi-preconditioned LOBPCG took 1 s
    # on a 10^5-agent Barabasi-Albert graph where Lanczos took 27 s
    start = np.random.default_rng(0).standard_normal((m, k))
    constraint = np.ones((m, 1)) if deflate else None
    with warnings.catch_warnings():  # its own accuracy warning; the residual is checked here
        warnings.simplefilter("ignore", UserWarning)
        values, vectors = spla.lobpcg(
            sym,
            start,
            M=sp.diags_array(1.0 / diag),
            Y=constraint,
            largest=False,
            tol=1e-9 * float(diag.max()),
            maxiter=LOBPCG_ITERATIONS,
        )
    residual = np.linalg.norm(sym @ vectors - vectors * values, axis=0)
    if residual.max() > 1e-6 * float(diag.max()):
        raise OutOfTimeError
    order = np.argsort(values)
    return values[order], vectors[:, order]


def is_normal(block: sp.csr_array) -> bool:
    """Whether L commutes with its transpose (to rounding): rings, tori, circulants.

    Parameters
    ----------
    block : scipy.sparse.csr_array
        A Laplacian block.
    """
    commutator = sp.csr_array(block @ block.T - block.T @ block)
    scale = float(abs(block).max()) ** 2
    return commutator.nnz == 0 or float(abs(commutator).max()) <= NORMAL_TOLERANCE * scale


def normal_smallest(block: sp.csr_array, deflate: bool, cheap_lu: bool) -> complex:
    """A normal block: Re(lambda) are the eigenvalues of its symmetric part.

    A normal L = U diag(lambda) U* has the symmetric part (L + L^T)/2 = U diag(Re lambda) U*
    on the same eigenvectors, so the lowest eigenvalue mu of that symmetric part is the
    smallest real part, and its eigenspace is invariant under L. The eigenvalues of L's
    restriction to it (a small matrix V^T L V) give the imaginary parts. The search widens
    until one eigenvalue above the cluster at mu is seen, and the eigenspace found is
    completed by L's image until it is invariant (Lanczos may miss copies of a repeated
    eigenvalue).

    Parameters
    ----------
    block : scipy.sparse.csr_array
        A Laplacian block (receiver rows).
    deflate : bool
        Whether it is the root block (its zero eigenvalue left out).
    cheap_lu : bool
        Whether a sparse LU is affordable (shift-invert Lanczos; else LOBPCG).
    """
    sym = sp.csr_array(0.5 * (block + block.T))
    scale = float(block.diagonal().max())
    k = 8
    while True:
        values, vectors = lowest_symmetric(sym, k, deflate, cheap_lu)
        cluster = values <= values[0] + CLUSTER_TOLERANCE * scale
        if not cluster.all() or k >= block.shape[0] - 2:
            break
        k *= 2
    mu = float(values[0])
    basis = vectors[:, cluster]
    # a single-vector Lanczos may return only some copies of a repeated eigenvalue: the
    # part of L V outside span V still lies in the eigenspace (it is L-invariant), so it
    # is added until span V is invariant (at most the multiplicity's worth of vectors)
    for _ in range(CLOSURE_ROUNDS):
        image = block @ basis
        restricted = basis.T @ image
        outside = image - basis @ restricted
        outside -= basis @ (basis.T @ outside)
        if np.linalg.norm(outside, axis=0).max() <= 1e-8 * scale:
            return smallest_real(np.linalg.eigvals(restricted))
        q, r = np.linalg.qr(outside)
        fresh = q[:, np.abs(np.diag(r)) > 1e-6 * scale]
        drift = np.linalg.norm(sym @ fresh - mu * fresh, axis=0)
        if fresh.shape[1] == 0 or drift.max() > 1e-7 * scale:
            break
        basis = np.hstack([basis, fresh])
    raise InternalConsistencyError(
        "the lowest eigenspace of a normal block's symmetric part is not invariant under L"
    )
