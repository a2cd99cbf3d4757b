"""Re(lambda_2) on the graph families users build (issue 10): every sparse route against a
dense eigendecomposition, the certificate's need, and an answer that always ends."""

import dataclasses
import math
import time

import networkx as nx
import numpy as np
import pytest
import scipy.sparse as sp

from shoal import graph
from shoal.errors import ScenarioError
from shoal.graph import Topology, spectral_bounds
from shoal.graph import normal_blocks as spectrum_normal
from shoal.graph import smallest_real_part as spectrum
from shoal.graph import spectrum as graph_spectrum


@pytest.fixture(autouse=True)
def _sparse_routes_from_400_agents(monkeypatch):
    """These tests are about the sparse routes: blocks above 400 agents take them (shoal
    itself solves blocks up to 2000 agents densely, in at most 3.5 s)."""
    monkeypatch.setattr(spectrum, "DENSE_BLOCK", 400)


def torus(side, weight=1.0):
    """Directed torus: agent (r, c) hears (r, c - 1) and (r - 1, c), wrapping around."""
    i = np.arange(side * side)
    r, c = i // side, i % side
    receivers = np.concatenate([i, i])
    senders = np.concatenate([r * side + (c - 1) % side, ((r - 1) % side) * side + c])
    n = side * side
    return Topology(sp.csr_array((np.full(receivers.size, weight), (receivers, senders)), (n, n)))


FAMILIES = {
    "cycle": lambda: graph.cycle(1000, 0.7),
    "weighted cycle": lambda: Topology.from_edges(
        [[k + 1, (k + 1) % 1000 + 1, 1.0 + (k % 3)] for k in range(1000)]
    ),
    "undirected lattice": lambda: Topology.from_networkx(
        nx.convert_node_labels_to_integers(nx.grid_2d_graph(30, 33))
    ),
    "directed torus": lambda: torus(31),
    "small-world": lambda: Topology.from_networkx(nx.watts_strogatz_graph(1000, 4, 0.1, seed=2)),
    "scale-free": lambda: Topology.from_networkx(nx.barabasi_albert_graph(1000, 2, seed=2)),
    "random": lambda: graph.random(1000, 3.0, (0.5, 1.5), seed=4),
}


def dense_lambda2(topology):
    """The non-zero eigenvalue of smallest real part, by numpy on the dense Laplacian."""
    values = np.linalg.eigvals(topology.laplacian().toarray())
    values = np.delete(values, np.argmin(np.abs(values)))
    best = values[np.lexsort((np.abs(values.imag), values.real))][0]
    return complex(best.real, abs(best.imag))


def sparse_lambda2(topology):
    """The sparse routes' eigenvalue (they must prove one: not None)."""
    value = topology._sparse_lambda2_part().eigenvalue
    assert value is not None
    return value


#: Families whose large members have LUs that fill in (hubs, random shortcuts): the
#: routes without one (LOBPCG, ARPACK) are theirs. Rings and tori always have a cheap LU.
WITHOUT_LU = ("undirected lattice", "small-world", "scale-free", "random")


@pytest.mark.parametrize(
    ("family", "lu"),
    [(f, True) for f in FAMILIES] + [(f, False) for f in WITHOUT_LU],
    ids=[f"{f}, LU" for f in FAMILIES] + [f"{f}, no LU" for f in WITHOUT_LU],
)
def test_every_family_matches_the_dense_spectrum(family, lu, monkeypatch):
    if not lu:
        monkeypatch.setattr(spectrum, "MAX_FILL", 0)
    topology = FAMILIES[family]()
    want = dense_lambda2(topology)
    part = topology._sparse_lambda2_part()
    if family == "random" and part.eigenvalue is None:  # an expander: the bound, below it
        assert 0.2 * want.real < part.lower_bound <= want.real, (part, want)
        return
    got = part.eigenvalue
    # ARPACK and LOBPCG stop at a relative residual near 1e-8; the LU routes agree to 1e-10
    assert abs(got.real - want.real) <= 1e-6 * max(want.real, 1e-3), (got, want)
    assert abs(got.imag - want.imag) <= 1e-6 * max(abs(want), 1e-3), (got, want)


def test_the_directed_torus_needs_the_certificate(monkeypatch):
    # its smallest real part is not its smallest modulus: the eigenvalue nearest zero is
    # 2 - 2 cos(2 pi / 31) (real), the one of smallest real part 1 - cos(2 pi / 31) + 0.2j;
    # the normal-block route answers tori first, so it is turned off to test this one
    monkeypatch.setattr(spectrum, "is_normal", lambda block: False)
    topology = torus(31)
    nearest = spectrum._nearest_zero(topology.laplacian(), 3)[1]
    assert nearest.real == pytest.approx(2 - 2 * math.cos(2 * math.pi / 31), rel=1e-9)
    got = sparse_lambda2(topology)
    assert got.real == pytest.approx(1 - math.cos(2 * math.pi / 31), rel=1e-9)
    assert got.imag == pytest.approx(math.sin(2 * math.pi / 31), rel=1e-9)


def circulant(n, offsets):
    """Agent i hears agent i - j with weight w for each (j, w) in ``offsets``."""
    i = np.arange(n)
    receivers = np.concatenate([i for _ in offsets])
    senders = np.concatenate([(i - j) % n for j, _ in offsets])
    weights = np.concatenate([np.full(n, w) for _, w in offsets])
    return Topology(sp.csr_array((weights, (receivers, senders)), (n, n)))


def circulant_lambda2(n, offsets):
    """Closed form: lambda_k = sum_j w_j (1 - exp(-2 pi i j k / n)), k = 1..n-1."""
    k = np.arange(1, n)[:, None]
    j = np.array([o for o, _ in offsets])[None, :]
    w = np.array([v for _, v in offsets])[None, :]
    values = (w * (1 - np.exp(-2j * np.pi * j * k / n))).sum(axis=1)
    best = values[np.lexsort((np.abs(values.imag), values.real))][0]
    return complex(best.real, abs(best.imag))


def torus_lambda2(side):
    """A directed torus of any dimension (one edge per dimension): 1 - exp(+-2 pi i / side)."""
    return complex(1 - math.cos(2 * math.pi / side), math.sin(2 * math.pi / side))


def torus_nd(side, dims):
    """Directed d-torus: every agent hears its predecessor along each dimension."""
    n = side**dims
    i = np.arange(n)
    coords = np.array(np.unravel_index(i, (side,) * dims))
    senders = []
    for d in range(dims):
        c = coords.copy()
        c[d] = (c[d] - 1) % side
        senders.append(np.ravel_multi_index(tuple(c), (side,) * dims))
    receivers = np.concatenate([i] * dims)
    return Topology(
        sp.csr_array((np.ones(receivers.size), (receivers, np.concatenate(senders))), (n, n))
    )


@pytest.mark.parametrize("lu", [True, False], ids=["LU", "no LU"])
@pytest.mark.parametrize(
    ("name", "build", "want"),
    [
        ("torus 31x31", lambda: torus(31), lambda: torus_lambda2(31)),
        ("4-torus 5^4", lambda: torus_nd(5, 4), lambda: torus_lambda2(5)),
        (
            "circulant",
            lambda: circulant(1000, [(1, 1.0), (5, 0.5), (17, 0.25)]),
            lambda: circulant_lambda2(1000, [(1, 1.0), (5, 0.5), (17, 0.25)]),
        ),
    ],
)
def test_a_normal_block_is_answered_from_its_symmetric_part(name, build, want, lu, monkeypatch):
    # L L^T = L^T L: Re(lambda) are the eigenvalues of (L + L^T)/2. The 4-torus has eight
    # eigenvalues at the lowest real part, so the first search (eight vectors) is all
    # cluster and must widen; a wrong cluster would give a wrong imaginary part.
    if not lu:
        monkeypatch.setattr(spectrum, "MAX_FILL", 0)
    calls = []
    normal = spectrum.normal_smallest
    monkeypatch.setattr(spectrum, "normal_smallest", lambda *a: calls.append(a) or normal(*a))
    got = sparse_lambda2(build())
    assert len(calls) == 1
    exact = want()
    # shift-invert Lanczos agrees to rounding; LOBPCG stops at a residual of 1e-9 d_max,
    # which moves an eigenvalue by its square over the gap: 1e-9 relative is loose for both
    assert abs(got - exact) <= 1e-9 * max(abs(exact), 1e-3), (got, exact)


def test_a_normal_block_whose_lanczos_missed_copies_of_its_eigenvalue_is_completed(monkeypatch):
    # single-vector Lanczos returns some copies of a repeated eigenvalue and not others,
    # depending on its random start (it failed so in one full-suite run): keep only two of
    # the 4-torus's eight lowest eigenvectors, and the answer must still be exact
    lowest = spectrum_normal.lowest_symmetric

    def partial(sym, k, deflate, cheap_lu):
        values, vectors = lowest(sym, k, deflate, cheap_lu)
        keep = np.r_[0, 1, np.flatnonzero(values > values[0] + 1e-6)]
        return values[keep], vectors[:, keep]

    monkeypatch.setattr(spectrum_normal, "lowest_symmetric", partial)
    got = sparse_lambda2(torus_nd(5, 4))
    assert abs(got - torus_lambda2(5)) <= 1e-12, got


def test_a_normal_non_root_block_and_a_non_normal_one_are_told_apart():
    # agent 0 feeds every agent of a 30x30 torus with weight 0.5: the torus is a non-root
    # block L_t + 0.5 I, still normal, whose smallest real part is 0.5 (the uniform mode)
    side = 30
    base = torus(side).laplacian()
    n = side * side + 1
    rows, cols = base.nonzero()
    receivers = np.concatenate([rows + 1, np.arange(1, n)])
    senders = np.concatenate([cols + 1, np.zeros(n - 1, dtype=int)])
    weights = np.concatenate([-base.data, np.full(n - 1, 0.5)])
    fed = Topology(sp.csr_array((weights, (receivers, senders)), (n, n)))
    block = sp.csr_array(fed.laplacian()[1:, 1:])
    assert spectrum.is_normal(block)
    assert spectrum.smallest_real_part(block, deflate=False).eigenvalue == pytest.approx(
        0.5, abs=1e-12
    )
    assert sparse_lambda2(fed) == pytest.approx(dense_lambda2(fed), abs=1e-10)
    # one different weight breaks normality, and the other routes answer
    adjacency = sp.csr_array(torus(side).weights, copy=True)
    adjacency.data[0] = 3.0
    skewed = Topology(adjacency)
    assert not spectrum.is_normal(skewed.laplacian())
    assert sparse_lambda2(skewed) == pytest.approx(dense_lambda2(skewed), rel=1e-8)


def test_non_root_blocks_are_answered_by_their_smallest_modulus():
    # a path feeding a ring: the ring (agents 2..N) is a non-root block whose rows carry
    # the in-degree from outside too; its eigenvalues are 2 - w exp(i theta) with one
    # agent at in-degree 2: compare with the dense spectrum
    n = 900
    edges = [[1, 2, 1.0]] + [[k, k % (n - 1) + 2, 1.0] for k in range(2, n + 1)]
    topology = Topology.from_edges(edges, n)
    assert topology.spanning_tree().roots == (0,)
    assert sparse_lambda2(topology) == pytest.approx(dense_lambda2(topology), rel=1e-9)


def test_a_crowded_spectrum_ends_in_a_clear_error_within_its_budget(monkeypatch):
    monkeypatch.setattr(spectrum, "MAX_FILL", 0)  # no LU: only the bounded ARPACK route
    monkeypatch.setattr(spectrum, "is_normal", lambda block: False)  # (tori are normal)
    monkeypatch.setattr(spectrum, "TIME_BUDGET", 0.5)
    start = time.perf_counter()
    with pytest.raises(ScenarioError, match=r"did not converge in 0.5 s.*give K2"):
        torus(71).lambda2()
    assert time.perf_counter() - start < 5.0  # the budget, not minutes


def test_a_5000_ring_is_answered_by_its_closed_form(monkeypatch):
    # it ran past 200 s inside ARPACK before; the closed form needs no iteration at all
    def no_iteration(*_args, **_kwargs):
        raise AssertionError("an iterative eigensolver ran on a uniform ring")

    monkeypatch.setattr(spectrum.spla, "eigs", no_iteration)
    monkeypatch.setattr(spectrum.spla, "splu", no_iteration)
    ring = graph.cycle(5000)
    assert ring.lambda2_real_part().method == "closed form (uniform cycle)"
    assert ring.re_lambda2() == pytest.approx(1 - math.cos(2 * math.pi / 5000), rel=1e-12)


def dense_left_vector(topology):
    values, vectors = np.linalg.eig(topology.laplacian().toarray().T)
    v = np.real(vectors[:, np.argmin(np.abs(values))])
    return v / v.sum()


def test_u1_of_a_balanced_graph_is_uniform_at_once(monkeypatch):
    # undirected lattices, rings and tori: 1^T L = 0; power iteration took 146 s here
    lattice = Topology.from_networkx(nx.convert_node_labels_to_integers(nx.grid_2d_graph(41, 50)))

    def no_solve(*_args, **_kwargs):
        raise AssertionError("a balanced graph's u1 was solved for")

    monkeypatch.setattr(spectral_bounds, "POWER_ITERATIONS", 0)  # no power iteration either
    monkeypatch.setattr(spectral_bounds.spla, "splu", no_solve)
    monkeypatch.setattr(spectral_bounds.np.linalg, "solve", no_solve)
    u = lattice.left_null_vector()
    assert np.abs(u - 1 / 2050).max() < 1e-18
    assert np.abs(u @ lattice.laplacian()).max() < 1e-15
    assert np.abs(u - dense_left_vector(lattice)).max() < 1e-12


def test_u1_of_a_slowly_mixing_graph_falls_back_to_a_sparse_solve(monkeypatch):
    monkeypatch.setattr(spectral_bounds, "POWER_ITERATIONS", 10)  # as if it mixed too slowly
    n = 2050  # above the dense solve's 2000
    edges = [[k + 1, (k + 1) % n + 1, 1.0 + (k % 3)] for k in range(n)] + [[1, 1025, 1.0]]
    topology = Topology.from_edges(edges)
    u = topology.left_null_vector()
    want = dense_left_vector(topology)
    assert np.abs(u - want).max() <= 1e-10 * want.max()
    assert u.sum() == pytest.approx(1.0, abs=1e-14)


# ------------------------------------------------------------ certified bounds (expanders)
def root_block(topology):
    """The Laplacian block of the root strongly connected component."""
    _, labels = topology._strong_components()
    members = np.flatnonzero(labels == labels[topology.spanning_tree().roots[0]])
    return sp.csr_array(topology.laplacian()[members][:, members])


def generalised_connectivity(block):
    """min x^T (XI L + L^T XI)/2 x / x^T XI x over xi^T x = 0, densely (scipy's eigh)."""
    import scipy.linalg

    lap = block.toarray()
    xi = scipy.linalg.null_space(lap.T)[:, 0]
    xi = np.abs(xi) / np.abs(xi).sum()
    basis = scipy.linalg.null_space(xi[None, :])
    weight = np.diag(xi)
    hermitian = 0.5 * (weight @ lap + lap.T @ weight)
    return scipy.linalg.eigh(
        basis.T @ hermitian @ basis, basis.T @ weight @ basis, eigvals_only=True
    )[0]


@pytest.mark.parametrize(("n", "degree", "seed"), [(900, 3.0, 3), (900, 2.0, 2), (700, 5.0, 4)])
def test_the_lyapunov_bound_is_the_generalised_connectivity_and_below_lambda_2(n, degree, seed):
    block = root_block(graph.random(n, degree, seed=seed))
    assert block.shape[0] > 400
    bound = spectral_bounds.root_block_lower_bound(block, time.perf_counter() + 30)
    want = generalised_connectivity(block)  # by a dense generalised eigenproblem
    # LOBPCG stops at 1e-6 d_max and the residual (about that) is subtracted
    assert want - 1e-4 * want < bound <= want, (bound, want)
    exact = np.linalg.eigvals(block.toarray())
    exact = exact[np.abs(exact) > 1e-9].real.min()
    assert bound < exact  # strictly below on these non-normal blocks (2-4x)


def test_an_expander_gets_the_bound_and_theorem_2_stabilises_every_eigenvalue(monkeypatch):
    import importlib

    from shoal.scenario.load import load_scenario

    design_module = importlib.import_module("shoal.mission.design")
    from shoal.certify.theory import stability

    monkeypatch.setattr(spectrum, "MAX_FILL", 0)  # as at 10^5 agents: no cheap LU
    monkeypatch.setattr(graph_spectrum, "DENSE_SPECTRUM_LIMIT", 500)
    monkeypatch.setattr(design_module, "DENSE_SPECTRUM_LIMIT", 500)
    scenario = load_scenario("paper-sim1")
    topology = graph.random(900, 3.0, (0.5, 1.5), seed=3)
    n = topology.n_agents
    cert = design_module.design(
        dataclasses.replace(
            scenario,
            topology=topology,
            initial_position=np.zeros((n, 2)),
            initial_velocity=np.zeros((n, 2)),
        )
    )
    assert cert.re_lambda2_is_bound and cert.K2_source == "theorem2"
    assert any("certified" in w for w in cert.warnings)
    every = np.linalg.eigvals(topology.laplacian().toarray())
    every = np.delete(every, np.argmin(np.abs(every)))
    assert cert.re_lambda2 < every.real.min()
    assert stability(cert.K1, cert.K2, every).stable  # all 899, not just the bound's


def test_a_non_root_m_matrix_block_is_bracketed_by_collatz_wielandt():
    # agent 1 feeds a random strongly connected group: that group is a non-root block
    inner = root_block(graph.random(600, 3.0, (0.5, 1.5), seed=3))
    block = sp.csr_array(inner + 0.3 * sp.diags_array((np.arange(inner.shape[0]) % 4 == 0) * 1.0))
    lower, upper = spectral_bounds.m_matrix_bracket(block, time.perf_counter() + 30)
    exact = np.linalg.eigvals(block.toarray()).real.min()
    assert lower <= exact + 1e-12 and exact <= upper + 1e-12
    assert upper - lower <= 1e-10  # converged: the route reports it as the eigenvalue
    crude = spectral_bounds.m_matrix_bracket(block, time.perf_counter() - 1.0)  # one step
    assert crude[0] <= exact <= crude[1] and crude[1] - crude[0] > 1e-3


def test_stability_over_the_bound_region_is_never_claimed_where_a_point_is_unstable():
    from shoal.certify.stability_region import stable_over_region
    from shoal.certify.theory import stability

    rng = np.random.default_rng(7)
    certified = 0
    for _ in range(400):
        K1 = [-rng.uniform(0.1, 3.0), rng.uniform(-3.0, 0.5)]
        K2 = [rng.uniform(-0.5, 3.0), rng.uniform(-0.5, 3.0)]
        c = rng.uniform(0.05, 1.0)
        d = rng.uniform(c, 5.0)
        claimed = stable_over_region(K1, K2, c, d)
        # the region sampled: its boundary arcs, its corners and 2000 inner points
        z = rng.uniform(c, 2 * d, 2000) + 1j * rng.uniform(-d, d, 2000)
        arc = d + d * np.exp(1j * np.linspace(-np.pi, np.pi, 400))
        edge = c + 1j * np.linspace(-1, 1, 200) * math.sqrt(max(2 * d * c - c * c, 0.0))
        z = np.concatenate([z, arc, edge])
        z = z[(np.abs(z - d) <= d) & (z.real >= c)]
        sampled = stability(K1, K2, z).stable
        assert not (claimed and not sampled), (K1, K2, c, d)
        certified += claimed
    assert 100 < certified < 390  # both verdicts occur: the test can fail either way
