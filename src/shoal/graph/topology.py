"""The communication topology: a weighted digraph in the receiver-row convention (paper §2.1).

Convention (docs/theory.md §1): ``W[i, j] = w_ij > 0`` means agent *i* RECEIVES information from
agent *j* (an information edge j -> i). The Laplacian is the in-degree Laplacian
``L = diag(W 1) - W``, whose rows sum to zero. networkx's and scipy's directed Laplacians use
out-degree: transposing silently breaks consensus code, so every conversion here says which
way it goes. Agents are 0-based in arrays and 1-based in files and on screen.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph

from shoal.errors import ScenarioError
from shoal.graph.spectrum import DENSE_SPECTRUM_LIMIT, LaplacianSpectrum
from shoal.limits import MAX_AGENTS, MAX_GAIN


@dataclass(frozen=True)
class SpanningTreeReport:
    """Whether the information graph has a spanning tree, with its diagnosis.

    Attributes
    ----------
    has_spanning_tree : bool
        True when one root component reaches every agent along information edges.
    root_components : tuple of tuple of int
        The source components of the condensation (0-based agents). Exactly one when a
        spanning tree exists; its agents are the possible roots.
    unreached : tuple of tuple of int
        For each root component, the agents it does not reach (empty with a spanning tree).
    """

    has_spanning_tree: bool
    root_components: tuple[tuple[int, ...], ...]
    unreached: tuple[tuple[int, ...], ...]

    @property
    def roots(self) -> tuple[int, ...]:
        """Agents of the root component (0-based), or () without a spanning tree."""
        return self.root_components[0] if self.has_spanning_tree else ()

    def describe(self) -> str:
        """One sentence for a user, agents 1-based."""
        if self.has_spanning_tree:
            return f"spanning tree rooted at agents {_ids(self.roots)}"
        parts = [f"{{{_ids(c)}}}" for c in self.root_components]
        return (
            f"no spanning tree: {len(self.root_components)} separate root components "
            + ", ".join(parts)
            + " (each must be reached from a single root)"
        )


#: Most agents a sentence lists before it abbreviates (a random graph's root has 10^4).
LISTED_AGENTS = 12


def _ids(agents: Sequence[int]) -> str:
    if len(agents) <= LISTED_AGENTS:
        return ", ".join(str(a + 1) for a in agents)
    head = ", ".join(str(a + 1) for a in agents[: LISTED_AGENTS - 2])
    return f"{head}, ..., {agents[-1] + 1} ({len(agents)} agents)"


@dataclass(frozen=True, eq=False)
class Topology(LaplacianSpectrum):
    """A weighted directed communication graph over N agents.

    Parameters
    ----------
    weights : scipy.sparse.csr_array
        N x N weight matrix in the receiver-row convention: ``weights[i, j] > 0`` means agent
        i hears agent j. Zero diagonal, non-negative, finite entries.

    Notes
    -----
    Build one with :meth:`from_adjacency`, :meth:`from_edges`, :meth:`from_networkx` or the
    builders :func:`cycle`, :func:`path`, :func:`star`, :func:`complete`, :func:`random`;
    they validate. The constructor itself trusts its argument.
    """

    weights: sp.csr_array
    _cache: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    # ------------------------------------------------------------------ construction
    def reversed(self) -> Topology:
        """The same graph with every edge turned round (W transposed: i hears j -> j hears i)."""
        return Topology(sp.csr_array(self.weights.T))

    @classmethod
    def from_adjacency(cls, adjacency: Any, where: str = "adjacency") -> Topology:
        """Build from a dense or sparse matrix whose row i lists whom agent i hears.

        Parameters
        ----------
        adjacency : array_like or scipy sparse matrix
            ``adjacency[i][j] = w_ij >= 0``: agent i (row, receiver) hears agent j (sender).
        where : str
            Key path used in error messages.

        Raises
        ------
        ScenarioError
            Not square, empty, negative or non-finite weights, or self-loops.
        """
        if sp.issparse(adjacency):
            matrix = sp.csr_array(adjacency, dtype=float)
        else:
            try:
                dense = np.asarray(adjacency, dtype=float)
            except (TypeError, ValueError) as exc:
                raise ScenarioError(where, f"expected a square matrix of numbers ({exc})") from None
            if dense.ndim != 2 or dense.shape[0] != dense.shape[1]:
                raise ScenarioError(
                    where,
                    f"expected a square N x N matrix (row = receiver), got shape {dense.shape}",
                )
            matrix = sp.csr_array(dense)
        n = matrix.shape[0]
        if matrix.shape[0] != matrix.shape[1]:
            raise ScenarioError(where, f"expected a square matrix, got shape {matrix.shape}")
        if n == 0:
            raise ScenarioError(where, "the graph has no agents")
        coo = matrix.tocoo()
        _check_weights(coo.data, coo.row, coo.col, where)
        matrix.eliminate_zeros()
        return cls(matrix)

    @classmethod
    def from_edges(
        cls, edges: Sequence[Sequence[float]], agents: int | None = None, where: str = "edges"
    ) -> Topology:
        """Build from an edge list ``[sender, receiver, weight]`` with 1-based agent ids.

        Parameters
        ----------
        edges : sequence of [sender, receiver, weight]
            Information flows from sender to receiver (the receiver hears the sender).
            The weight may be omitted (``[sender, receiver]``) and is then 1.
        agents : int, optional
            Number of agents; by default the largest id that appears.
        where : str
            Key path used in error messages.

        Raises
        ------
        ScenarioError
            Malformed rows, ids out of range, duplicates, self-loops, bad weights.
        """
        senders, receivers, weights = [], [], []
        for k, edge in enumerate(edges):
            loc = f"{where}[{k}]"
            if not isinstance(edge, Sequence) or isinstance(edge, str) or len(edge) not in (2, 3):
                raise ScenarioError(loc, "expected [sender, receiver, weight] with 1-based ids")
            s, r = edge[0], edge[1]
            if not _is_int(s) or not _is_int(r):
                raise ScenarioError(loc, f"agent ids must be integers, got {list(edge)!r}")
            w = edge[2] if len(edge) == 3 else 1.0
            if isinstance(w, bool) or not isinstance(w, int | float):
                raise ScenarioError(loc, f"weight must be a number, got {w!r}")
            senders.append(int(s))
            receivers.append(int(r))
            weights.append(float(w))
        if not senders and agents is None:
            raise ScenarioError(where, "empty edge list and no agent count")
        n = agents if agents is not None else max(max(senders), max(receivers))
        if n < 1:
            raise ScenarioError(where, f"need at least one agent, got {n}")
        if n > MAX_AGENTS:
            raise ScenarioError(where, f"at most {MAX_AGENTS} agents, got ids up to {n}")
        seen: dict[tuple[int, int], int] = {}
        for k, (s, r) in enumerate(zip(senders, receivers, strict=True)):
            loc = f"{where}[{k}]"
            for name, a in (("sender", s), ("receiver", r)):
                if not 1 <= a <= n:
                    raise ScenarioError(loc, f"{name} id {a} out of range 1..{n}")
            if (s, r) in seen:
                raise ScenarioError(
                    loc, f"duplicate edge {s} -> {r} (first at {where}[{seen[s, r]}])"
                )
            seen[s, r] = k
        rows = np.asarray(receivers, dtype=np.int64) - 1
        cols = np.asarray(senders, dtype=np.int64) - 1
        data = np.asarray(weights, dtype=float)
        _check_weights(data, rows, cols, where, edge_list=True)
        keep = data != 0.0
        matrix = sp.csr_array((data[keep], (rows[keep], cols[keep])), shape=(n, n))
        return cls(matrix)

    @classmethod
    def from_networkx(cls, graph: Any, weight: str = "weight") -> Topology:
        """Build from a networkx DiGraph whose edge u -> v means *v hears u*.

        networkx edges point the way information flows (sender -> receiver), so the weight
        matrix here is the transpose of ``networkx.to_scipy_sparse_array(graph)``. Nodes
        are taken in ``graph.nodes`` order. Undirected graphs give both directions.

        Parameters
        ----------
        graph : networkx.DiGraph or networkx.Graph
            Nodes are agents in iteration order; an undirected edge is heard both ways.
        weight : str
            The edge attribute holding the weight (1 where absent).
        """
        import networkx as nx

        nodes = list(graph.nodes)
        if not nodes:
            raise ScenarioError("graph", "the graph has no nodes")
        flow = nx.to_scipy_sparse_array(graph, nodelist=nodes, weight=weight, dtype=float)
        return cls.from_adjacency(sp.csr_array(flow.T), where="graph")

    def to_networkx(self) -> Any:
        """Return a networkx DiGraph with edge j -> i (information flow) for each w_ij > 0.

        Nodes are 1-based agent ids, edge attribute ``weight``.
        """
        import networkx as nx

        graph = nx.DiGraph()
        graph.add_nodes_from(range(1, self.n_agents + 1))
        receivers, senders, weights = self.edges
        graph.add_weighted_edges_from(
            zip((senders + 1).tolist(), (receivers + 1).tolist(), weights.tolist(), strict=True)
        )
        return graph

    # ------------------------------------------------------------------ basic properties
    @property
    def n_agents(self) -> int:
        """Number of agents N."""
        return int(self.weights.shape[0])

    @property
    def edges(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The edge list as arrays ``(receiver, sender, weight)``, 0-based, row-major."""
        if "edges" not in self._cache:
            coo = self.weights.tocoo()
            order = np.lexsort((coo.col, coo.row))
            self._cache["edges"] = (
                coo.row[order].astype(np.int64),
                coo.col[order].astype(np.int64),
                coo.data[order].astype(float),
            )
        return self._cache["edges"]

    @property
    def in_degree(self) -> np.ndarray:
        """Weighted in-degree ``d_i = sum_j w_ij`` of each agent (what it hears)."""
        return np.asarray(self.weights.sum(axis=1)).ravel()

    def laplacian(self) -> sp.csr_array:
        """In-degree Laplacian ``L = diag(W 1) - W`` (rows sum to zero), sparse.

        Receiver-row convention: row i involves agent i and the agents it hears.
        """
        if "laplacian" not in self._cache:
            lap = sp.diags_array(self.in_degree) - self.weights
            self._cache["laplacian"] = sp.csr_array(lap)
        return self._cache["laplacian"]

    # ------------------------------------------------------------------ spanning tree
    def _strong_components(self) -> tuple[int, np.ndarray]:
        """Number of strongly connected components and each agent's component label."""
        if "scc" not in self._cache:
            self._cache["scc"] = csgraph.connected_components(
                self.weights, directed=True, connection="strong"
            )
        return self._cache["scc"]

    def spanning_tree(self) -> SpanningTreeReport:
        """Test for a spanning tree of the information graph (paper Lemma 1).

        The graph has a spanning tree iff the condensation of its strongly connected
        components has exactly one source component; its agents are the possible roots.

        Returns
        -------
        SpanningTreeReport
        """
        if "tree" in self._cache:
            return self._cache["tree"]
        n_comp, labels = self._strong_components()
        receivers, senders, _ = self.edges
        cross = labels[receivers] != labels[senders]
        has_incoming = np.zeros(n_comp, dtype=bool)
        has_incoming[labels[receivers[cross]]] = True
        sources = np.flatnonzero(~has_incoming)
        components = []
        order = np.argsort(labels, kind="stable")
        bounds = np.searchsorted(labels[order], np.arange(n_comp + 1))
        for c in sources:
            components.append(tuple(int(a) for a in np.sort(order[bounds[c] : bounds[c + 1]])))
        components.sort()
        unreached: list[tuple[int, ...]] = []
        if len(components) > 1:
            # information flows sender -> receiver: traverse W^T from each root component
            flow = sp.csr_array(self.weights.T)
            for comp in components:
                reached = csgraph.breadth_first_order(
                    flow, comp[0], directed=True, return_predecessors=False
                )
                mask = np.ones(self.n_agents, dtype=bool)
                mask[reached] = False
                unreached.append(tuple(int(a) for a in np.flatnonzero(mask)))
        else:
            unreached.append(())
        report = SpanningTreeReport(len(components) == 1, tuple(components), tuple(unreached))
        self._cache["tree"] = report
        return report

    # ------------------------------------------------------------------ presentation
    def __repr__(self) -> str:
        return f"Topology(agents={self.n_agents}, edges={self.weights.nnz})"


def _is_int(value: Any) -> bool:
    return isinstance(value, int | np.integer) and not isinstance(value, bool)


def _check_weights(
    data: np.ndarray, rows: np.ndarray, cols: np.ndarray, where: str, edge_list: bool = False
) -> None:
    def at(k: int) -> str:
        if edge_list:
            return f"{where}[{k}]"
        return f"{where}[{rows[k]}][{cols[k]}]"

    bad = np.flatnonzero(~np.isfinite(data))
    if bad.size:
        raise ScenarioError(at(int(bad[0])), f"weight must be finite, got {data[bad[0]]}")
    bad = np.flatnonzero(data < 0)
    if bad.size:
        raise ScenarioError(at(int(bad[0])), f"weight must be >= 0, got {data[bad[0]]}")
    bad = np.flatnonzero(data > MAX_GAIN)
    if bad.size:
        raise ScenarioError(
            at(int(bad[0])), f"weight must be at most {MAX_GAIN:g}, got {data[bad[0]]}"
        )
    bad = np.flatnonzero((rows == cols) & (data != 0))
    if bad.size:
        raise ScenarioError(
            at(int(bad[0])), f"self-loop on agent {rows[bad[0]] + 1} (w_ii must be 0)"
        )


__all__ = [
    "DENSE_SPECTRUM_LIMIT",
    "LISTED_AGENTS",
    "SpanningTreeReport",
    "Topology",
]
