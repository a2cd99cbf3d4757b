"""Benchmark: spanning-tree test, Re(lambda_2) and u1~ on large random digraphs.

Prints a table and JSON. The baseline, measured in the same run, is the straightforward
route: a dense eigendecomposition of L at the largest size it can afford (N = 3000), and
plain ARPACK on the deflated Laplacian without the strongly-connected-block split.
Usage: python benchmarks/bench_topology.py [N] [seeds]
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np
import scipy.sparse.linalg as spla

from shoal import graph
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
        lam2, t_l2 = timed(topo.lambda2)
        u, t_u = timed(topo.left_null_vector)
        residual = float(np.abs(u @ topo.laplacian()).max())
        rows.append(
            {
                "N": n,
                "seed": seed,
                "root_component": len(tree.roots),
                "build_s": t_build,
                "spanning_tree_s": t_tree,
                "re_lambda2": lam2.real,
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
    _, t_blocks = timed(lambda: Topology(big.weights).lambda2())
    print(
        f"{'N':>7} {'seed':>4} {'root':>6} {'tree s':>7} {'lam2 s':>7} {'u1 s':>6} {'total s':>8}  Re(lambda_2)"
    )
    for r in rows:
        print(
            f"{r['N']:>7} {r['seed']:>4} {r['root_component']:>6} {r['spanning_tree_s']:7.3f} "
            f"{r['re_lambda2_s']:7.3f} {r['u1_s']:6.3f} {r['total_s']:8.3f}  {r['re_lambda2']:.6g}"
        )
    print(
        f"baseline dense eigvals N=3000: {t_dense:.2f} s (O(N^3): about {t_dense * (n / 3000) ** 3 / 3600:.0f} h at N={n})"
    )
    print(
        f"baseline plain ARPACK k=2, seed 0: {t_plain:.2f} s; block split: {t_blocks:.2f} s; ratio {t_plain / t_blocks:.1f}x"
    )
    print(
        json.dumps(
            {"runs": rows, "dense_3000_s": t_dense, "plain_arpack_s": t_plain, "blocks_s": t_blocks}
        )
    )


if __name__ == "__main__":
    main()
