"""Resilience: which losses break the fleet, against brute force by networkx."""

from __future__ import annotations

import itertools

import networkx as nx
import numpy as np
import pytest

from shoal.certify.resilience import (
    critical_links,
    critical_vehicles,
    loss_tolerance,
    reduced_graph,
    vehicle_losses,
)
from shoal.certify.theory import stability
from shoal.graph import families
from shoal.graph.topology import Topology


def _nx_has_tree(graph: nx.DiGraph) -> bool:
    """Exactly one source in the condensation (information-flow edges), by networkx."""
    if graph.number_of_nodes() <= 1:
        return True
    condensed = nx.condensation(graph)
    return sum(1 for _, d in condensed.in_degree() if d == 0) == 1


def _random_topology(rng: np.random.Generator, n: int, extra_per_vehicle: int = 2) -> Topology:
    """A digraph, most often with a spanning tree, and up to ``extra_per_vehicle`` n more edges."""
    order = rng.permutation(n)
    receivers, senders = [], []
    for k in range(1, n):
        if rng.random() < 0.9:  # now and then a vehicle hears nobody before it
            receivers.append(order[k])
            senders.append(order[rng.integers(k)])
    extra = rng.integers(0, extra_per_vehicle * n + 1)
    for _ in range(extra):
        r, s = rng.integers(n, size=2)
        if r != s:
            receivers.append(r)
            senders.append(s)
    pairs = sorted(set(zip(receivers, senders, strict=True)))
    w = np.zeros((n, n))
    for r, s in pairs:
        w[r, s] = rng.uniform(0.5, 2.0)
    return Topology.from_adjacency(w)


@pytest.mark.parametrize("seed", range(40))
def test_critical_vehicles_and_links_equal_brute_force(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 51))
    topology = _random_topology(rng, n)
    graph = nx.relabel_nodes(topology.to_networkx(), lambda v: v - 1)  # 0-based
    has_tree = _nx_has_tree(graph)
    assert topology.spanning_tree().has_spanning_tree == has_tree
    losses = vehicle_losses(topology, np.array([0.0, 0.0]), None)
    expected_vehicles = [v for v in range(n) if not _nx_has_tree(graph.subgraph(set(graph) - {v}))]
    assert critical_vehicles(losses) == expected_vehicles
    expected_links = []
    if has_tree:
        for s, r in sorted(graph.edges(), key=lambda e: (e[1], e[0])):
            cut = graph.copy()
            cut.remove_edge(s, r)
            if not _nx_has_tree(cut):
                expected_links.append((s, r))
    assert critical_links(topology) == expected_links


def _exhaustive_tolerance(graph: nx.DiGraph) -> int | None:
    nodes = list(graph)
    if not _nx_has_tree(graph):
        return 0
    for size in range(1, len(nodes) - 1):
        for lost in itertools.combinations(nodes, size):
            if not _nx_has_tree(graph.subgraph(set(nodes) - set(lost))):
                return size
    return None


@pytest.mark.parametrize("seed", range(30))
def test_loss_tolerance_equals_exhaustive_search(seed: int) -> None:
    rng = np.random.default_rng(1000 + seed)
    n = int(rng.integers(3, 13))
    topology = _random_topology(rng, n, extra_per_vehicle=1 + seed % 5)  # up to 5n edges more
    assert loss_tolerance(topology) == _exhaustive_tolerance(
        topology.to_networkx()
    )  # labels unused


def test_loss_tolerance_of_known_graphs() -> None:
    assert loss_tolerance(families.star(5)) == 1  # the leader
    assert loss_tolerance(families.cycle(5)) == 2  # one loss opens the ring into a path
    assert loss_tolerance(families.complete(6)) is None  # every subset stays complete


def test_cycle_loss_leaves_a_path_rooted_after_the_gap() -> None:
    # the paper's 5-cycle: i hears i-1; losing vehicle 3 (index 2) leaves 4 <- ... a path
    # rooted at vehicle 4 (index 3): 4 -> 5 -> 1 -> 2
    losses = vehicle_losses(families.cycle(5), np.array([-1.0, -1.0]), np.array([1.0, 2.0]))
    loss = losses[2]
    assert loss.spanning_tree and loss.roots == (3,)
    assert loss.centre_weights is not None
    np.testing.assert_array_equal(loss.centre_weights, [0, 0, 0, 1, 0])


def test_reduced_stability_equals_whole_system_roots() -> None:
    # Theorem 1 on the reduced Laplacian against the eigenvalues of the whole reduced
    # closed loop (double integrators, protocol Eq. 14), built from the matrix directly
    rng = np.random.default_rng(7)
    K1 = np.array([-0.5, -0.4])
    for _ in range(20):
        topology = _random_topology(rng, int(rng.integers(4, 9)))
        K2 = rng.uniform(0.05, 3.0, size=2)
        for k in range(topology.n_agents):
            reduced = reduced_graph(topology, lost=(k,))
            if not reduced.topology.spanning_tree().has_spanning_tree:
                continue
            lap = reduced.topology.laplacian().toarray()
            m = lap.shape[0]
            # disagreement dynamics: x'' = K1 (x, v) - K2 (L x, L v): the closed loop's
            # roots other than the centre's own (K1's) pair
            a = np.block(
                [
                    [np.zeros((m, m)), np.eye(m)],
                    [K1[0] * np.eye(m) - K2[0] * lap, K1[1] * np.eye(m) - K2[1] * lap],
                ]
            )
            roots = np.linalg.eigvals(a)
            centre = np.roots([1.0, -K1[1], -K1[0]])
            rest = list(roots)
            for c in centre:
                rest.pop(int(np.argmin(np.abs(np.array(rest) - c))))
            whole = max(np.real(rest)) < -1e-9
            if m >= 2:
                by_modes = stability(K1, K2, reduced.topology.nonzero_eigenvalues()).stable
                assert by_modes == whole
