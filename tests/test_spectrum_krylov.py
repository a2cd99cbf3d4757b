"""Large random digraphs without a sparse LU (issue 21): a 10^4-agent random digraph spent
17 s of its design in one LU of a non-root block (the Krylov Collatz-Wielandt bracket takes
0.1 s), and where the large block is the root's (seeds 2-5) 13-18 s refactorising it for a
disk certificate that never held (the bound alone takes 0.2-0.5 s)."""

import time

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse import csgraph

from shoal import graph
from shoal.graph import smallest_real_part as spectrum
from shoal.graph.smallest_real_part import estimated_smallest_real, smallest_real_part
from shoal.graph.spectral_bounds import BRACKET_TOLERANCE, krylov_m_matrix_bracket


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
    # the answer is the midpoint of a bracket at most BRACKET_TOLERANCE d_max wide (its
    # Krylov start vector is random: 1.3e-12 off was seen once), the reference good to 1e-12
    s = float(big.diagonal().max())
    assert abs(answer.eigenvalue - 0.00895131483255085) <= 0.5 * BRACKET_TOLERANCE * s + 1e-12


def _root_block(topology):
    L = sp.csr_array(topology.laplacian())
    _, label = csgraph.connected_components(L, directed=True, connection="strong")
    idx = np.flatnonzero(label == label[topology.spanning_tree().roots[0]])
    return sp.csr_array(L[idx][:, idx])


def _ring_with_shortcuts(n, share, seed):
    """A directed ring (weights 0.5-1.5) with ``share * n`` random one-way shortcuts."""
    rng = np.random.default_rng(seed)
    i, extra = np.arange(n), int(share * n)
    receivers = np.concatenate([i, rng.integers(0, n, extra)])
    senders = np.concatenate([(i - 1) % n, rng.integers(0, n, extra)])
    keep = receivers != senders
    weights = np.concatenate([rng.uniform(0.5, 1.5, n), np.ones(extra)])[keep]
    adjacency = sp.csr_array((weights, (receivers[keep], senders[keep])), shape=(n, n))
    adjacency.sum_duplicates()
    return sp.csr_array(sp.diags_array(np.asarray(adjacency.sum(axis=1)).ravel()) - adjacency)


def test_an_expander_root_block_gets_its_bound_without_an_lu(monkeypatch):
    # seed 2 at 10^4: the root block is the 9,184-agent one (RCM band 0.54 of it)
    block = _root_block(graph.random(10_000, 3.0, (1.0, 1.0), seed=2))
    assert block.shape[0] == 9184
    assert spectrum._rcm_bandwidth(block) > spectrum.EXPANDER_BAND * block.shape[0]

    def no_lu(_block):
        raise AssertionError("an expander's LU was attempted")

    monkeypatch.setattr(spectrum, "_shifted_inverse", no_lu)
    answer = smallest_real_part(block, deflate=True)
    assert answer.method == "Lyapunov bound" and answer.eigenvalue is None
    # below ARPACK's (uncertified) look at lambda_2 and within the 2-4x seen on random blocks
    look = estimated_smallest_real(block, deflate=True).real
    assert look / 5.0 < answer.lower_bound < look, (answer, look)


@pytest.mark.parametrize(("n", "share", "seed"), [(1000, 0.01, 1), (1500, 0.01, 2)])
def test_the_certified_shift_invert_factorises_once_and_matches_the_dense_spectrum(
    n, share, seed, monkeypatch
):
    monkeypatch.setattr(spectrum, "DENSE_BLOCK", 400)
    block = _ring_with_shortcuts(n, share, seed)
    assert spectrum._rcm_bandwidth(block) <= spectrum.EXPANDER_BAND * n  # not an expander
    factorised, asked = [], []
    inverse, nearest = spectrum._shifted_inverse, spectrum._nearest_zero
    monkeypatch.setattr(spectrum, "_shifted_inverse", lambda b: factorised.append(1) or inverse(b))
    monkeypatch.setattr(
        spectrum, "_nearest_zero", lambda b, k, i=None: asked.append(k) or nearest(b, k, i)
    )
    answer = smallest_real_part(block, deflate=True)
    assert answer.method == "certified shift-invert"
    assert len(factorised) == 1 and len(asked) >= 3  # k = 8, 16, 32, ... on one LU
    values = np.linalg.eigvals(block.toarray())
    values = np.delete(values, np.argmin(np.abs(values)))
    want = values[np.argmin(values.real)]
    # shift-invert Arnoldi at tol 1e-12 on an LU: agreement to 1e-9 of the value
    assert abs(answer.eigenvalue.real - want.real) <= 1e-9 * abs(want)
    assert abs(answer.eigenvalue.imag - abs(want.imag)) <= 1e-9 * abs(want)
