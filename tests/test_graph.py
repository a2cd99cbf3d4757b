import networkx as nx
import numpy as np
import pytest
import scipy.sparse as sp

from shoal import graph
from shoal.errors import ScenarioError
from shoal.graph import Topology


def test_cycle_agent_i_hears_agent_i_minus_1():
    w = graph.cycle(5).weights.toarray()
    # receiver-row: W[i, j] > 0 means i hears j; 0-based agent 1 hears agent 0, 0 hears 4
    assert w[1, 0] == 1 and w[0, 4] == 1 and w[0, 1] == 0
    assert np.allclose(graph.cycle(5).laplacian().toarray().sum(axis=1), 0)


def test_cycle_spectrum_matches_closed_form():
    values = graph.cycle(5).eigenvalues()
    expected = 1 - np.exp(2j * np.pi * np.arange(5) / 5)
    assert np.allclose(np.sort_complex(values), np.sort_complex(expected), atol=1e-12)
    assert graph.cycle(5).re_lambda2() == pytest.approx(1 - np.cos(np.radians(72)), abs=1e-12)
    assert round(graph.cycle(5).re_lambda2(), 6) == 0.690983


def test_edge_list_is_sender_receiver_and_networkx_points_with_information_flow():
    topo = Topology.from_edges([[1, 2, 0.5], [2, 3, 2.0]], agents=3)
    w = topo.weights.toarray()
    assert w[1, 0] == 0.5 and w[2, 1] == 2.0 and w[0, 1] == 0
    g = topo.to_networkx()
    assert g.has_edge(1, 2) and not g.has_edge(2, 1) and g[2][3]["weight"] == 2.0
    back = Topology.from_networkx(nx.relabel_nodes(g, {k: k - 1 for k in g.nodes}))
    assert np.array_equal(back.weights.toarray(), w)


@pytest.mark.parametrize("n", [1, 2, 7])
def test_builders_in_degree(n):
    assert np.array_equal(graph.path(n).in_degree, np.r_[0.0, np.ones(n - 1)])
    assert np.array_equal(graph.star(n).in_degree, np.r_[0.0, np.ones(n - 1)])
    assert np.array_equal(graph.complete(n).in_degree, np.full(n, n - 1.0))
    assert graph.path(n).spanning_tree().roots == (0,)


@pytest.mark.parametrize("seed", range(10))
def test_random_graph_always_has_spanning_tree_and_its_mean_degree(seed):
    topo = graph.random(200, 3.0, (0.5, 1.5), seed=seed)
    assert topo.spanning_tree().has_spanning_tree
    assert topo.weights.nnz == 600
    assert topo.weights.data.min() >= 0.5 and topo.weights.data.max() <= 1.5
    assert topo.weights.diagonal().max() == 0


def test_two_root_components_are_named():
    # 1 -> 3, 2 -> 4, {5 <-> 6} -> 3: three source components {1}, {2}, {5, 6}
    topo = Topology.from_edges([[1, 3], [2, 4], [5, 6], [6, 5], [5, 3]], agents=6)
    rep = topo.spanning_tree()
    assert not rep.has_spanning_tree
    assert rep.root_components == ((0,), (1,), (4, 5))
    assert rep.unreached[0] == (1, 3, 4, 5)
    assert "3 separate root components {1}, {2}, {5, 6}" in rep.describe()
    with pytest.raises(ScenarioError, match="spanning tree"):
        topo.left_null_vector()


def test_left_null_vector_against_dense_eigenvector():
    topo = graph.random(60, 2.5, (0.2, 3.0), seed=3)
    u = topo.left_null_vector()
    lap = topo.laplacian().toarray()
    values, vectors = np.linalg.eig(lap.T)
    k = np.argmin(np.abs(values))
    ref = np.real(vectors[:, k] / vectors[:, k].sum())
    assert np.allclose(u, ref, atol=1e-10)
    assert np.abs(u @ lap).max() < 1e-12 and u.sum() == pytest.approx(1.0)
    roots = set(topo.spanning_tree().roots)
    assert all(u[a] == 0 for a in range(60) if a not in roots)


def test_left_null_vector_large_component_power_iteration_path():
    topo = graph.random(5000, 4.0, (0.5, 2.0), seed=11)
    u = topo.left_null_vector()
    assert len(topo.spanning_tree().roots) > 2000  # the iterative branch ran
    assert np.abs(u @ topo.laplacian()).max() < 1e-12 * topo.in_degree.max()
    assert u.sum() == pytest.approx(1.0) and u.min() >= 0


@pytest.mark.parametrize("seed", range(3))
def test_sparse_lambda2_matches_dense(seed):
    topo = graph.random(1200, 3.0, (1.0, 1.0), seed=seed)
    dense = topo.lambda2()
    sparse = Topology(topo.weights)._sparse_lambda2_part().eigenvalue
    assert sparse.real == pytest.approx(dense.real, rel=1e-7)
    assert abs(sparse.imag) == pytest.approx(abs(dense.imag), abs=1e-7)


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (lambda: Topology.from_adjacency([[0, 1, 0], [1, 0, 0]]), "square"),
        (lambda: Topology.from_adjacency([[0, -1], [1, 0]]), ">= 0"),
        (lambda: Topology.from_adjacency([[0, np.nan], [1, 0]]), "finite"),
        (lambda: Topology.from_adjacency([[1, 1], [1, 0]]), "self-loop"),
        (lambda: Topology.from_edges([[1, 4, 1.0]], agents=3), "out of range"),
        (lambda: Topology.from_edges([[1, 2], [1, 2]]), "duplicate edge"),
        (lambda: Topology.from_edges([[2, 2]]), "self-loop"),
        (lambda: Topology.from_edges([[1.5, 2]]), "integers"),
    ],
)
def test_bad_graph_input_names_what_and_where(build, message):
    with pytest.raises(ScenarioError, match=message) as info:
        build()
    assert info.value.where


def test_sparse_input_accepted():
    topo = Topology.from_adjacency(sp.csr_array(np.array([[0, 0], [2.0, 0]])))
    assert topo.spanning_tree().roots == (0,)
