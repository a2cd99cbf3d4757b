"""The Krylov Collatz-Wielandt route of a non-root block (issue 21: a 10^4-agent random
digraph spent 17 s of its design in one sparse LU; the bracket takes 0.1 s)."""

import time

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph

from shoal import graph
from shoal.spectral_bounds import BRACKET_TOLERANCE, krylov_m_matrix_bracket
from shoal.spectrum import smallest_real_part


def _non_root_blocks(topology):
    L = sp.csr_array(topology.laplacian())
    count, label = csgraph.connected_components(L, directed=True, connection="strong")
    # a component that hears from outside it is a non-root block: a nonsingular M-matrix
    for c in range(count):
        idx = np.flatnonzero(label == c)
        hears_outside = L[idx][:, np.flatnonzero(label != c)].nnz > 0
        if idx.size >= 50 and hears_outside:
            yield sp.csr_array(L[idx][:, idx])


def test_the_bracket_holds_the_dense_smallest_eigenvalue_and_is_narrow():
    checked = 0
    for seed in range(6):
        for block in _non_root_blocks(graph.random(1500, 2.0, (0.5, 1.5), seed=seed)):
            exact = np.linalg.eigvals(block.toarray())
            tau = exact[np.argmin(exact.real)]
            assert abs(tau.imag) < 1e-12  # Perron: real
            lower, upper = krylov_m_matrix_bracket(block, time.perf_counter() + 30)
            s = float(block.diagonal().max())
            # rigorous: the bracket holds the eigenvalue up to rounding of (A x)_i / x_i
            assert lower - 1e-13 * s <= tau.real <= upper + 1e-13 * s
            assert upper - lower <= BRACKET_TOLERANCE * s
            checked += 1
    assert checked >= 3


def test_the_design_route_agrees_with_the_lu_route_on_a_large_block():
    # the 9,175-agent block of the 10^4-agent random digraph: the LU route gave
    # 0.00895131483255085 (shift-invert Arnoldi, tol 1e-12)
    blocks = list(_non_root_blocks(graph.random(10_000, 3.0, (0.5, 1.5), seed=1)))
    big = max(blocks, key=lambda b: b.shape[0])
    assert big.shape[0] == 9175
    answer = smallest_real_part(big, deflate=False, budget=60.0)
    assert answer.method == "Collatz-Wielandt"
    assert abs(answer.eigenvalue - 0.00895131483255085) < 1e-12
