"""What a lost vehicle or a cut link does to the certificate (docs/resilience.md).

The graph after a loss is the graph over the vehicles still in the fleet, with the links
left: a lost vehicle takes every link it sent or received with it, and the receivers of its
links hear less (their in-degree drops). For each single loss the fleet is judged again by
Lemma 1 (a spanning tree) and Theorem 1 (stability with the same gains), and the centre's new
weights are u1~ of the reduced graph (Lemma 5): zero for the lost vehicle and for every
vehicle outside the new root component.

The work is counted before it is done: one strong-components pass per vehicle and per link
(:data:`GRAPH_PASS_BUDGET` edge visits in all), and, up to :data:`SPECTRUM_AGENTS` agents, one
dense spectrum and one u1~ per vehicle (O(N^3) each: 30 ms at 200 agents on this machine,
so N^4 in all; past it the spanning tree alone is judged and the result says so), and the
loss tolerance's search by subsets up to :data:`SUBSET_BUDGET` graph passes.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from math import comb

import numpy as np
import scipy.sparse as sp

from shoal.certify.theory import stability
from shoal.graph.topology import Topology

#: Edge visits of all the single-loss strong-components passes together (about a second).
GRAPH_PASS_BUDGET = 10_000_000
#: Agents up to which every single vehicle loss is judged for stability and its centre's
#: weights (a dense spectrum and a u1~ each: about 0.5 s in all at 100 agents).
SPECTRUM_AGENTS = 100
#: Graph visits (passes times the graph's size) the loss tolerance's subset search may take
#: (about a second).
SUBSET_BUDGET = 5_000_000


@dataclass(frozen=True)
class ReducedGraph:
    """The fleet after some vehicles and links are lost.

    Attributes
    ----------
    topology : Topology
        Over the remaining vehicles only, renumbered 0..M-1 in their original order.
    remaining : numpy.ndarray
        (M,) the original 0-based index of each remaining vehicle.
    n_agents : int
        N, the fleet's size before the losses.
    """

    topology: Topology
    remaining: np.ndarray
    n_agents: int

    def centre_weights(self) -> np.ndarray | None:
        """u1~ of the reduced graph, embedded in the N vehicles (zero for a lost one).

        None without a spanning tree (the centre is then not defined: Lemma 5).
        """
        if not self.topology.spanning_tree().has_spanning_tree:
            return None
        weights = np.zeros(self.n_agents)
        weights[self.remaining] = self.topology.left_null_vector()
        return weights

    def roots(self) -> tuple[int, ...]:
        """The root component's vehicles, original 0-based indices (() without a tree)."""
        return tuple(int(self.remaining[r]) for r in self.topology.spanning_tree().roots)


def reduced_graph(
    topology: Topology, lost: Iterable[int] = (), cut: Iterable[tuple[int, int]] = ()
) -> ReducedGraph:
    """The graph after ``lost`` vehicles and ``cut`` links (sender, receiver), 0-based.

    Parameters
    ----------
    topology : Topology
        Receiver-row weights: ``W[i, j] > 0`` means i hears j.
    lost : iterable of int
        Vehicles that leave the fleet (with every link to and from them).
    cut : iterable of (int, int)
        Links lost, each as (sender, receiver).
    """
    n = topology.n_agents
    weights = sp.lil_array(topology.weights)
    for sender, receiver in cut:
        weights[receiver, sender] = 0.0
    keep = np.setdiff1d(np.arange(n), np.fromiter(lost, dtype=np.int64))
    sub = sp.csr_array(weights.tocsr()[keep][:, keep])
    sub.eliminate_zeros()
    return ReducedGraph(Topology(sub), keep, n)


@dataclass(frozen=True)
class VehicleLoss:
    """One vehicle lost: the fleet that is left, judged again.

    Attributes
    ----------
    vehicle : int
        The lost vehicle, 0-based.
    spanning_tree : bool
        Whether the remaining fleet keeps a spanning tree (Lemma 1).
    stable : bool or None
        Theorem 1's stability of the remaining fleet with the same gains; None when not
        checked (no spanning tree, no K2, or past :data:`SPECTRUM_AGENTS`).
    roots : tuple of int
        The new root component (0-based; () without a tree, or past
        :data:`SPECTRUM_AGENTS`).
    centre_weights : numpy.ndarray or None
        (N,) u1~ of the remaining fleet, zero for the lost vehicle (None without a tree, or
        past :data:`SPECTRUM_AGENTS`).
    """

    vehicle: int
    spanning_tree: bool
    stable: bool | None
    roots: tuple[int, ...]
    centre_weights: np.ndarray | None


def judge(reduced: ReducedGraph, K1: np.ndarray, K2: np.ndarray | None) -> bool | None:
    """Theorem 1's stability of a reduced fleet with the same gains (None: not checked).

    Parameters
    ----------
    reduced : ReducedGraph
    K1, K2 : numpy.ndarray
        The design's gains (K2 None when none was designed).
    """
    topology = reduced.topology
    if K2 is None or topology.n_agents > SPECTRUM_AGENTS:
        return None
    if not topology.spanning_tree().has_spanning_tree:
        return None
    if topology.n_agents < 2:
        return True  # a single vehicle: no disagreement left to converge
    return stability(K1, K2, topology.nonzero_eigenvalues()).stable


def vehicle_losses(topology: Topology, K1: np.ndarray, K2: np.ndarray | None) -> list[VehicleLoss]:
    """Every single vehicle loss, judged by Lemma 1, Theorem 1 and Lemma 5.

    Parameters
    ----------
    topology : Topology
        Receiver-row weights.
    K1, K2 : numpy.ndarray
        The design's gains.
    """
    losses = []
    detailed = topology.n_agents <= SPECTRUM_AGENTS
    for k in range(topology.n_agents):
        if not detailed:  # the spanning tree only: one strong-components pass
            tree = _has_tree(_without(topology.weights, (k,), ()))
            losses.append(VehicleLoss(k, tree, None, (), None))
            continue
        reduced = reduced_graph(topology, lost=(k,))
        tree = reduced.topology.spanning_tree().has_spanning_tree
        losses.append(
            VehicleLoss(k, tree, judge(reduced, K1, K2), reduced.roots(), reduced.centre_weights())
        )
    return losses


def critical_links(topology: Topology) -> list[tuple[int, int]]:
    """The links (sender, receiver), 0-based, whose single loss breaks the spanning tree.

    Empty when the graph has no spanning tree to break.

    Parameters
    ----------
    topology : Topology
        Receiver-row weights.
    """
    if not topology.spanning_tree().has_spanning_tree:
        return []
    receivers, senders, _ = topology.edges
    return [
        (int(s), int(r))
        for r, s in zip(receivers, senders, strict=True)
        if not _has_tree(_without(topology.weights, (), ((s, r),)))
    ]


#: Not computed yet (the in-neighbourhood bound of :func:`loss_tolerance`).
UNKNOWN = -1


def loss_tolerance(topology: Topology, bound: int | None = UNKNOWN) -> int | None:
    """The fewest vehicles whose loss leaves the rest without a spanning tree.

    0 when the graph has none; None when no set of losses breaks it (every set of
    remaining vehicles keeps a spanning tree, as in a complete graph). Exact: sets are tried
    in increasing size, stopping at the first that breaks the tree, and never past the size
    of the best set found by the in-neighbourhood bound (losing every vehicle that vehicle
    v hears isolates v).

    Parameters
    ----------
    topology : Topology
        Receiver-row weights.
    bound : int or None, optional
        The in-neighbourhood bound when already known (:func:`tolerance_cost`).
    """
    n = topology.n_agents
    if not topology.spanning_tree().has_spanning_tree:
        return 0
    if bound == UNKNOWN:
        bound = _neighbourhood_bound(topology)
    limit = n - 2 if bound is None else bound - 1  # sizes still to be searched
    for size in range(1, limit + 1):
        for lost in itertools.combinations(range(n), size):
            if not _has_tree(_without(topology.weights, lost, ())):
                return size
    return bound


def tolerance_cost(topology: Topology) -> tuple[int, int | None]:
    """Graph visits the exact loss tolerance may need, and its in-neighbourhood bound.

    One visit per vehicle and edge for each in-neighbourhood tried for the bound, then for
    each subset searched below it; the count stops as soon as it passes
    :data:`SUBSET_BUDGET` (the search is then refused), and the bound is not looked for
    (:data:`UNKNOWN`) on a graph whose single losses alone pass :data:`GRAPH_PASS_BUDGET`.

    Parameters
    ----------
    topology : Topology
    """
    n = topology.n_agents
    size = n + topology.weights.nnz
    if single_loss_visits(topology) > GRAPH_PASS_BUDGET:
        return SUBSET_BUDGET + 1, UNKNOWN
    bound = _neighbourhood_bound(topology)
    limit = n - 2 if bound is None else bound - 1
    passes = n * size
    for k in range(1, max(limit, 0) + 1):
        passes += comb(n, k) * size
        if passes > SUBSET_BUDGET:
            return SUBSET_BUDGET + 1, bound
    return passes, bound


def single_loss_visits(topology: Topology) -> int:
    """Edge visits of one strong-components pass per vehicle and per link.

    Parameters
    ----------
    topology : Topology
    """
    n, e = topology.n_agents, topology.weights.nnz
    return (n + e) * (n + e)


def _neighbourhood_bound(topology: Topology) -> int | None:
    """The smallest in-neighbourhood whose loss breaks the tree, or None (none does)."""
    weights = topology.weights
    best = None
    for v in np.argsort(np.diff(weights.indptr), kind="stable"):
        heard = weights.indices[weights.indptr[v] : weights.indptr[v + 1]]
        if heard.size == 0 or (best is not None and heard.size >= best):
            continue
        if topology.n_agents - heard.size >= 2 and not _has_tree(_without(weights, heard, ())):
            best = int(heard.size)
    return best


def _without(
    weights: sp.csr_array, lost: Sequence[int] | np.ndarray, cut: Sequence[tuple[int, int]]
) -> sp.csr_array:
    """The receiver-row weights with ``lost`` vehicles removed and ``cut`` links zeroed."""
    work = weights.tocoo()
    keep = np.ones(work.nnz, dtype=bool)
    for s, r in cut:
        keep &= ~((work.row == r) & (work.col == s))
    gone = np.zeros(weights.shape[0], dtype=bool)
    gone[np.asarray(lost, dtype=np.int64)] = True
    keep &= ~gone[work.row] & ~gone[work.col]
    index = np.cumsum(~gone) - 1
    m = int((~gone).sum())
    return sp.csr_array(
        (work.data[keep], (index[work.row[keep]], index[work.col[keep]])), shape=(m, m)
    )


def _has_tree(weights: sp.csr_array) -> bool:
    """Lemma 1 on receiver-row weights (:meth:`Topology.spanning_tree`, the one test)."""
    return Topology(weights).spanning_tree().has_spanning_tree


def critical_vehicles(losses: Sequence[VehicleLoss]) -> list[int]:
    """The vehicles (0-based) whose single loss breaks the spanning tree.

    Parameters
    ----------
    losses : sequence of VehicleLoss
        :func:`vehicle_losses`' answer.
    """
    return [loss.vehicle for loss in losses if not loss.spanning_tree]
