"""Benchmark: spanning-tree test, Re(lambda_2) and u1~ on large graphs of every family.

Random digraphs (four seeds), then the families users build at the same size: a directed
ring, a path, a star, an undirected lattice, a directed torus, a small-world and a
scale-free graph (both undirected, from networkx), random digraphs at 10^5 and 2x10^4, and
the whole ``shoal design`` of random digraphs at 10^4 over five seeds
(on those only a certified lower bound on Re(lambda_2) is proven; ARPACK's estimate of
lambda_2 itself is timed too). Prints tables and JSON. The baselines,
measured in the same run, are the straightforward routes: a dense eigendecomposition of L
at the largest size it can afford (N = 3000), plain ARPACK on the deflated Laplacian
without the strongly-connected-block split, and plain ARPACK on the ring (given a 20 s
cap, which it used to run far past).
Usage: python benchmarks/bench_topology.py [N] [seeds]
"""

from __future__ import annotations

import json
import sys
import time

import networkx as nx
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from shoal import graph
from shoal.errors import ScenarioError
from shoal.graph import Topology


def timed(func):
    start = time.perf_counter()
    value = func()
    return value, time.perf_counter() - start


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 100_000
    seeds = int(sys.argv[2]) if len(sys.argv) > 2 else 4
    rows = []
    for seed in range(seeds):
        topo, t_build = timed(lambda s=seed: graph.random(n, 3.0, (1.0, 1.0), seed=s))
        tree, t_tree = timed(topo.spanning_tree)
        part, t_l2 = timed(topo.lambda2_real_part)
        u, t_u = timed(topo.left_null_vector)
        residual = float(np.abs(u @ topo.laplacian()).max())
        rows.append(
            {
                "N": n,
                "seed": seed,
                "root_component": len(tree.roots),
                "build_s": t_build,
                "spanning_tree_s": t_tree,
                "re_lambda2": part.lower_bound,
                "proven": "eigenvalue" if part.eigenvalue is not None else "lower bound",
                "re_lambda2_s": t_l2,
                "u1_s": t_u,
                "u1_residual": residual,
                "total_s": t_tree + t_l2 + t_u,
            }
        )
    # baselines in the same run
    small = graph.random(3000, 3.0, seed=0)
    _, t_dense = timed(lambda: np.linalg.eigvals(small.laplacian().toarray()))
    big = graph.random(n, 3.0, seed=0)
    lap = big.laplacian()
    shift = 2 * big.in_degree.max() + 1
    ones = np.ones(n)
    op = spla.LinearOperator(
        (n, n), matvec=lambda x: lap @ x.ravel() + shift / n * x.sum() * ones, dtype=float
    )
    _, t_plain = timed(lambda: spla.eigs(op, k=2, which="SR", return_eigenvectors=False, tol=1e-10))
    _, t_blocks = timed(lambda: Topology(big.weights).lambda2_real_part())
    estimate, t_estimate = timed(lambda: Topology(big.weights).lambda2())
    print(
        f"{'N':>7} {'seed':>4} {'root':>6} {'tree s':>7} {'lam2 s':>7} {'u1 s':>6} {'total s':>8}  Re(lambda_2)"
    )
    for r in rows:
        print(
            f"{r['N']:>7} {r['seed']:>4} {r['root_component']:>6} {r['spanning_tree_s']:7.3f} "
            f"{r['re_lambda2_s']:7.3f} {r['u1_s']:6.3f} {r['total_s']:8.3f}  {r['re_lambda2']:.6g} ({r['proven']})"
        )
    print(
        f"baseline dense eigvals N=3000: {t_dense:.2f} s (O(N^3): about {t_dense * (n / 3000) ** 3 / 3600:.0f} h at N={n})"
    )
    print(
        f"baseline plain ARPACK k=2, seed 0: {t_plain:.2f} s; block split: {t_blocks:.2f} s; ratio {t_plain / t_blocks:.1f}x"
    )
    print(
        f"ARPACK's uncertified estimate of lambda_2, seed 0: {estimate.real:.6g}{estimate.imag:+.3g}j "
        f"in {t_estimate:.2f} s (blocks and bound included)"
    )
    families, t_ring_plain = family_rows(n)
    print(f"{'family':>20} {'N':>7} {'lam2 s':>7} {'u1 s':>6}  lambda_2")
    for r in families:
        print(
            f"{r['family']:>20} {r['N']:>7} {r['re_lambda2_s']:7.3f} {r['u1_s']:6.3f}  {r['lambda2']}"
        )
    print(f"baseline plain ARPACK on the ring: {t_ring_plain}")
    designs = random_designs(10_000, range(1, 6))
    print(f"{'shoal design, random 10^4 (mean 3)':>36} {'s':>6}  verdict")
    for r in designs:
        print(f"{'seed ' + str(r['seed']):>36} {r['design_s']:6.2f}  {r['ok']}")
    print(
        json.dumps(
            {
                "random_designs": designs,
                "runs": rows,
                "families": families,
                "dense_3000_s": t_dense,
                "plain_arpack_s": t_plain,
                "blocks_s": t_blocks,
                "ring_plain_arpack": t_ring_plain,
            }
        )
    )


def torus(side: int) -> Topology:
    """Directed torus: agent (r, c) hears (r, c - 1) and (r - 1, c), wrapping around."""
    i = np.arange(side * side)
    r, c = i // side, i % side
    receivers = np.concatenate([i, i])
    senders = np.concatenate([r * side + (c - 1) % side, ((r - 1) % side) * side + c])
    m = side * side
    return Topology(sp.csr_array((np.ones(receivers.size), (receivers, senders)), shape=(m, m)))


def random_designs(n: int, seeds) -> list[dict]:
    """``shoal.design`` of a random digraph (mean in-degree 3) per seed: the whole design,
    as a user runs it (the issue's 10^4 case took 14 s quiet, 58 s on a busy machine,
    before the non-root blocks got their Krylov bracket; seeds 2-5, whose large block is
    the root's, took 13-18 s or were refused before expanders skipped the LU). Measured
    2026-12-19, seeds 1-5: 0.47, 0.35, 0.64, 0.45, 0.44 s."""
    import shoal
    from shoal.scenario.load import build_scenario

    out = []
    for seed in seeds:
        sc = build_scenario(
            {
                "name": "random",
                "topology": {"kind": "random", "agents": n, "mean_in_degree": 3.0, "seed": seed},
                "formation": {"position": ["0", "0"]},
            }
        )
        start = time.perf_counter()
        try:
            verdict = "achieved" if shoal.design(sc).ok else "not achieved"
        except ScenarioError as exc:  # a block no route answered in its budget
            verdict = f"refused: {str(exc)[:70]}..."
        out.append({"seed": seed, "design_s": time.perf_counter() - start, "ok": verdict})
    return out


def family_rows(n: int) -> tuple[list[dict], str]:
    side = round(float(np.sqrt(n)))
    builders = {
        "directed ring": lambda: graph.cycle(n),
        "path": lambda: graph.path(n),
        "star": lambda: graph.star(n),
        "lattice (undirected)": lambda: Topology.from_networkx(
            nx.convert_node_labels_to_integers(nx.grid_2d_graph(side, side))
        ),
        "torus (directed)": lambda: torus(side),
        "small-world (WS 4, 0.1)": lambda: Topology.from_networkx(
            nx.watts_strogatz_graph(n, 4, 0.1, seed=1)
        ),
        "scale-free (BA 2)": lambda: Topology.from_networkx(nx.barabasi_albert_graph(n, 2, seed=1)),
        "random (mean 3), seed 3": lambda: graph.random(n, 3.0, seed=3),
        "random (mean 3), 2e4": lambda: graph.random(20_000, 3.0, seed=1),
    }
    out = []
    for name, build in builders.items():
        topo = build()
        start = time.perf_counter()
        try:
            part = topo.lambda2_real_part()
            lam2 = part.eigenvalue
            shown = (
                f">= {part.lower_bound:.6g} (certified bound)"
                if lam2 is None
                else f"{lam2.real:.6g}{lam2.imag:+.3g}j"
            )
        except ScenarioError as exc:
            shown = f"refused: {str(exc)[:60]}..."
        t_l2 = time.perf_counter() - start
        _, t_u = timed(topo.left_null_vector)
        out.append(
            {
                "family": name,
                "N": topo.n_agents,
                "lambda2": shown,
                "re_lambda2_s": t_l2,
                "u1_s": t_u,
            }
        )
    # the plain route on the ring, capped: it is what used to hang
    ring = graph.cycle(n)
    lap = ring.laplacian()
    ones = np.ones(n)
    deadline = time.perf_counter() + 20.0

    def capped(x: np.ndarray) -> np.ndarray:
        if time.perf_counter() > deadline:
            raise TimeoutError
        return lap @ x.ravel() + 3.0 / n * x.sum() * ones

    op = spla.LinearOperator((n, n), matvec=capped, dtype=float)
    start = time.perf_counter()
    try:
        spla.eigs(op, k=1, ncv=40, which="SR", return_eigenvectors=False, tol=1e-8)
        plain = f"{time.perf_counter() - start:.2f} s"
    except (TimeoutError, spla.ArpackNoConvergence):
        plain = "no answer in 20 s"
    return out, plain


if __name__ == "__main__":
    main()
