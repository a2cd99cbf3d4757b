"""Benchmark: this tree's engine against an earlier commit's, alternating in one run.

A change to the engine must not slow it down. This script checks out ``REV`` into a
temporary git worktree and times the same workloads in fresh processes, alternating the two
trees round by round (old, new, old, new, ...), so that a busy machine slows both alike:

- the double-integrator engine: ``shoal.sim.run`` end to end on a random digraph of 10^4
  agents (mean in-degree 3, K2 = [0.5, 1.0]), rotating-ring formation, 400 RK4 steps of
  0.01 s (the one-core path), and on 10^5 agents, 40 steps (the multi-core path);
- an AUV fleet: 500 REMUS 100 vehicles on a directed ring, 300 steps (multi-core).

Each process runs its workload once untimed (numba compiles or loads its cache; each tree
has its own), then times it three times and reports the best. Prints the medians over the
rounds of each tree, their ratio (this tree / REV: above 1 is faster) and a JSON line.

Usage: python benchmarks/bench_trees.py REV [rounds] [NEW_REV]
(NEW_REV, a commit in a second worktree, instead of this working tree: so that editing the
tree during the run does not change what is measured.)
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent

WORKLOAD = r"""
import json, sys, time
import numpy as np
from shoal import graph
from shoal.formation import formation_from_expressions
from shoal.sim import run

try:  # the values-in engine (a Fleet, keyword-only options)
    from shoal.sim import Fleet

    def call(args, duration, dt, output_dt, vehicle):
        topo, form, k1, k2, x0, v0 = args
        fleet = Fleet(topo, k1, k2, x0, v0, vehicle=vehicle)
        return run(fleet, form, duration=duration, dt=dt, output_dt=output_dt)
except ImportError:  # a tree before it: positional arguments
    def call(args, duration, dt, output_dt, vehicle):
        return run(*args, duration, dt, output_dt, vehicle=vehicle)

def fleet(n, seed=0):
    topo = graph.random(n, 3.0, (0.5, 1.5), seed=seed)
    form = formation_from_expressions(
        n, ["5*cos(0.1*t + 2*pi*(i-1)/N)", "5*sin(0.1*t + 2*pi*(i-1)/N)"])
    rng = np.random.default_rng(seed)
    return topo, form, rng.normal(size=(n, 2)), rng.normal(size=(n, 2))

def rate(n, steps, vehicle=None, topo_form=None):
    topo, form, x0, v0 = topo_form or fleet(n)
    k1, k2 = np.array([-2.0, -1.2]), np.array([0.5, 1.0])
    args = (topo, form, k1, k2, x0, v0)
    call(args, 0.02, 0.01, 0.02, vehicle)  # warm
    best = 0.0
    for _ in range(3):
        start = time.perf_counter()
        call(args, steps * 0.01, 0.01, steps * 0.01, vehicle)
        best = max(best, n * steps / (time.perf_counter() - start))
    return best

which = sys.argv[1]
if which == "di_1e4":
    print(json.dumps(rate(10_000, 400)))
elif which == "di_1e5":
    print(json.dumps(rate(100_000, 40)))
else:
    from shoal.vehicles.auv3dof import AUV3DOF
    from shoal.vehicles.hulls import hull
    n = 500
    h = hull("remus100")
    topo = graph.cycle(n)
    form = formation_from_expressions(
        n, ["20*cos(0.05*t + 2*pi*(i-1)/N)", "20*sin(0.05*t + 2*pi*(i-1)/N)"])
    rng = np.random.default_rng(1)
    tf = (topo, form, 20 * rng.normal(size=(n, 2)), np.zeros((n, 2)))
    print(json.dumps(rate(n, 300, AUV3DOF(h, h), tf)))
"""

WORKLOADS = ("di_1e4", "di_1e5", "auv_500")


def measure(tree: Path, workload: str) -> float:
    env = {**os.environ, "PYTHONPATH": str(tree / "src")}
    out = subprocess.run(
        [sys.executable, "-c", WORKLOAD, workload],
        capture_output=True,
        text=True,
        env=env,
        cwd=tree,
        check=True,
    )
    return float(out.stdout.strip().splitlines()[-1])


def main() -> None:
    rev = sys.argv[1]
    rounds = int(sys.argv[2]) if len(sys.argv) > 2 else 5
    new_rev = sys.argv[3] if len(sys.argv) > 3 else None
    with tempfile.TemporaryDirectory() as tmp:
        old = Path(tmp) / "old"
        trees = [(old, rev)]
        new = HERE
        if new_rev is not None:
            new = Path(tmp) / "new"
            trees.append((new, new_rev))
        for path, commit in trees:
            subprocess.run(
                ["git", "-C", str(HERE), "worktree", "add", "--detach", str(path), commit],
                check=True,
                capture_output=True,
            )
        try:
            rates: dict[str, dict[str, list[float]]] = {
                w: {"old": [], "new": []} for w in WORKLOADS
            }
            for _ in range(rounds):
                for workload in WORKLOADS:
                    rates[workload]["old"].append(measure(old, workload))
                    rates[workload]["new"].append(measure(new, workload))
        finally:
            for path, _ in trees:
                subprocess.run(
                    ["git", "-C", str(HERE), "worktree", "remove", "--force", str(path)],
                    check=False,
                    capture_output=True,
                )
    summary = {}
    print(f"{'workload':>10} {'REV':>12} {'new':>12} {'ratio':>7}   (steps/s, medians)")
    for workload, r in rates.items():
        a, b = statistics.median(r["old"]), statistics.median(r["new"])
        summary[workload] = {"rev": a, "this": b, "ratio": b / a, "rounds": r}
        print(f"{workload:>10} {a:12.4g} {b:12.4g} {b / a:7.3f}")
    print(json.dumps({"benchmark": "trees", "rev": rev, "new": new_rev, "workloads": summary}))


if __name__ == "__main__":
    main()
