"""The graph families users build: cycles, paths, stars, complete and random digraphs.

Receiver rows throughout (``W[i, j] > 0``: agent i hears agent j), agents 1-based in the
sentences. Each is available as ``shoal.graph.NAME``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from shoal.errors import ScenarioError
from shoal.graph.topology import Topology, _is_int
from shoal.limits import MAX_AGENTS, MAX_EDGES, MAX_GAIN


def cycle(n: int, weight: float = 1.0) -> Topology:
    """Directed cycle 1 -> 2 -> ... -> N -> 1: agent i hears agent i-1 (agent 1 hears N).

    Parameters
    ----------
    n : int
        Number of agents.
    weight : float
        Weight of every edge (> 0).
    """
    _check_count(n, 2)
    i = np.arange(n)
    return _build(n, i, (i - 1) % n, weight)


def path(n: int, weight: float = 1.0) -> Topology:
    """Directed path 1 -> 2 -> ... -> N: agent i hears agent i-1; agent 1 is the root.

    Parameters
    ----------
    n : int
        Number of agents.
    weight : float
        Weight of every edge (> 0).
    """
    _check_count(n, 1)
    i = np.arange(1, n)
    return _build(n, i, i - 1, weight)


def star(n: int, weight: float = 1.0) -> Topology:
    """Directed star: every agent 2..N hears agent 1 (the root).

    Parameters
    ----------
    n : int
        Number of agents.
    weight : float
        Weight of every edge (> 0).
    """
    _check_count(n, 1)
    i = np.arange(1, n)
    return _build(n, i, np.zeros_like(i), weight)


def complete(n: int, weight: float = 1.0) -> Topology:
    """Complete digraph: every agent hears every other.

    Parameters
    ----------
    n : int
        Number of agents.
    weight : float
        Weight of every edge (> 0).
    """
    _check_count(n, 1)
    _check_edge_count(n * (n - 1), "topology.agents", f"a complete digraph of {n} agents")
    r, s = np.nonzero(~np.eye(n, dtype=bool))
    return _build(n, r, s, weight)


def random(
    n: int,
    mean_in_degree: float = 2.0,
    weights: tuple[float, float] = (1.0, 1.0),
    seed: int | None = None,
) -> Topology:
    """Random digraph that always has a spanning tree.

    A random spanning tree comes first (in a random order, each agent hears one agent
    placed before it), then extra edges drawn uniformly until the mean in-degree is met.

    Parameters
    ----------
    n : int
        Number of agents.
    mean_in_degree : float
        Target mean number of agents each agent hears, at least ``(n-1)/n`` (the tree) and
        at most ``n - 1``.
    weights : (low, high)
        Weights are uniform on [low, high], low > 0.
    seed : int, optional
        Seed of numpy's default generator.
    """
    _check_count(n, 1)
    low, high = float(weights[0]), float(weights[1])
    if not (np.isfinite(low) and np.isfinite(high) and 0 < low <= high):
        raise ScenarioError("topology.weights", f"expected 0 < low <= high, got [{low}, {high}]")
    if not (np.isfinite(mean_in_degree) and 0 <= mean_in_degree <= max(n - 1, 0)):
        raise ScenarioError("topology.mean_in_degree", f"expected 0..{n - 1}, got {mean_in_degree}")
    _check_edge_count(
        round(mean_in_degree * n), "topology.mean_in_degree", f"mean in-degree {mean_in_degree:g}"
    )
    rng = np.random.default_rng(seed)
    order = rng.permutation(n)
    rec = order[1:]
    snd = order[(rng.random(n - 1) * np.arange(1, n)).astype(np.int64)]
    target = max(round(mean_in_degree * n), n - 1)
    codes = set((rec * n + snd).tolist())
    while len(codes) < target:
        need = target - len(codes)
        r = rng.integers(0, n, size=2 * need + 16)
        s = rng.integers(0, n, size=2 * need + 16)
        ok = r != s
        for code in (r[ok] * n + s[ok]).tolist():
            codes.add(code)
            if len(codes) >= target:
                break
    code_arr = np.fromiter(codes, dtype=np.int64)
    code_arr.sort()
    w = rng.uniform(low, high, size=code_arr.size) if high > low else np.full(code_arr.size, low)
    return _build(n, code_arr // n, code_arr % n, w)


def _check_count(n: int, minimum: int) -> None:
    if not _is_int(n) or n < minimum:
        raise ScenarioError("topology.agents", f"expected an integer >= {minimum}, got {n!r}")
    if n > MAX_AGENTS:
        raise ScenarioError("topology.agents", f"at most {MAX_AGENTS} agents, got {n}")


def _check_edge_count(count: int, where: str, what: str) -> None:
    """Refuse, before allocating them, more edges than :data:`~shoal.limits.MAX_EDGES`."""
    if count > MAX_EDGES:
        raise ScenarioError(
            where, f"{what} has {count} edges, more than {MAX_EDGES} (memory); use a sparser graph"
        )


def _build(
    n: int, receivers: np.ndarray, senders: np.ndarray, weight: float | np.ndarray
) -> Topology:
    data = np.broadcast_to(np.asarray(weight, dtype=float), np.shape(receivers)).copy()
    if data.size and (not np.all(np.isfinite(data)) or np.any(data <= 0)):
        raise ScenarioError("topology.weight", "weights must be finite and > 0")
    if data.size and data.max() > MAX_GAIN:
        raise ScenarioError("topology.weight", f"weights must be at most {MAX_GAIN:g}")
    return Topology(sp.csr_array((data, (receivers, senders)), shape=(n, n)))
