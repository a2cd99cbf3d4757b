"""Benchmark: sweep throughput with 1 and 2 local workers.

``shoal sweep`` runs in a subprocess (the user's command, cluster start, imports, files and
figures included) over 64 runs, once with ``--workers 1`` and once with ``--workers 2``, for
two bases:

- paper-sim1 (5 agents, 60 s): about 5 ms of integration per batched run, so the wall time
  is mostly the fixed cost of starting the cluster and importing shoal in each worker;
- a random digraph ring of 200 agents for 120 s (about 0.3 s per run) and of 1000 agents for
  60 s (about 0.7 s per run): the regime a sweep is worth distributing for.

Each base runs three turns of (1 worker, 2 workers), one after the other, so that the
machine's drifts in speed (10-25 % here from minute to minute) fall on both. The speed-up is
median wall(1 worker) / median wall(2 workers), with each turn's own ratio as its range. The
sweep's own in-process time (``wall_seconds`` in sweep.json, from cluster start to the last
chunk) is shown beside it.

Usage: python benchmarks/bench_sweep.py [--quick]
Prints a table and a JSON line.
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

RUNS = 64
#: Turns of (1 worker, 2 workers) per base; the table shows medians.
REPEATS = 3

#: The sweep file: ``{runs}`` seeds of random initial states on ``{base}``.
SWEEP = """\
base = "{base}"
mode = "grid"
[vary]
"initial.random.seed" = {{{{ range = [0, {{runs}}] }}}}
"""
SWEEP_LIGHT = SWEEP.format(base="paper-sim1")
SWEEP_HEAVY = SWEEP.format(base="base.toml")

HEAVY_BASE = """\
name = "bench-ring"
description = "a random digraph, rotating ring, for the sweep benchmark"
dimension = 2
[topology]
kind = "random"
agents = {agents}
mean_in_degree = 3.0
seed = 1
[formation]
position = ["20*cos(0.1*t + 2*pi*(i-1)/N)", "20*sin(0.1*t + 2*pi*(i-1)/N)"]
[gains]
K1 = [-2.0, -1.2]
K2 = [0.5, 1.0]
[initial.random]
seed = 0
scale = 10.0
[simulation]
duration = {duration}
dt = 0.01
output_dt = 0.5
"""


def sweep_wall(sweep: str, base: str | None, workers: int, runs: int) -> tuple[float, dict]:
    """Run ``shoal sweep`` on ``workers`` local workers: (wall seconds, its sweep.json).

    ``sweep`` is the SWEEP.toml text with ``{runs}`` to fill; ``base`` the text of a
    ``base.toml`` beside it, if the sweep names one. Every run must finish ok.
    """
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        if base is not None:
            (folder / "base.toml").write_text(base, encoding="utf-8")
        spec = folder / "SWEEP.toml"
        spec.write_text(sweep.format(runs=runs), encoding="utf-8")
        out = folder / "out"
        shoal = Path(sys.executable).with_name("shoal")
        start = time.perf_counter()
        subprocess.run(
            [str(shoal), "sweep", str(spec), "-o", str(out), "--workers", str(workers)],
            check=True,
            capture_output=True,
        )
        wall = time.perf_counter() - start
        info = json.loads((out / "sweep.json").read_text(encoding="utf-8"))
        assert info["counts"] == {"ok": runs}, info["counts"]
    return wall, info


def main() -> None:
    quick = "--quick" in sys.argv
    runs = 16 if quick else RUNS
    repeats = 1 if quick else REPEATS
    rows = []
    for name, sweep, base in (
        ("paper-sim1", SWEEP_LIGHT, None),
        ("ring-200", SWEEP_HEAVY, HEAVY_BASE.format(agents=200, duration=120.0)),
        ("ring-1000", SWEEP_HEAVY, HEAVY_BASE.format(agents=1000, duration=60.0)),
    ):
        sweep_wall(sweep, base, 2, 4)  # warm: numba's on-disk caches, the OS file cache
        pairs = []
        for _ in range(repeats):  # 1 and 2 workers in turn, so drifts in machine speed hit both
            one, one_info = sweep_wall(sweep, base, 1, runs)
            two, two_info = sweep_wall(sweep, base, 2, runs)
            pairs.append((one, two, one_info["wall_seconds"], two_info["wall_seconds"]))
        one, two, one_inner, two_inner = (statistics.median(p[j] for p in pairs) for j in range(4))
        ratios = [p[0] / p[1] for p in pairs]
        rows.append(
            {
                "base": name,
                "runs": runs,
                "repeats": repeats,
                "wall_1_worker": one,
                "wall_2_workers": two,
                "speedup": one / two,
                "speedup_min": min(ratios),
                "speedup_max": max(ratios),
                "in_sweep_1_worker": one_inner,
                "in_sweep_2_workers": two_inner,
                "in_sweep_speedup": one_inner / two_inner,
            }
        )
    print(
        f"{'base':>11} {'runs':>5} {'1 worker':>9} {'2 workers':>10} {'speed-up':>9}"
        f" {'(range)':>11} {'in-sweep':>9}"
    )
    for r in rows:
        print(
            f"{r['base']:>11} {r['runs']:>5} {r['wall_1_worker']:8.1f}s {r['wall_2_workers']:9.1f}s"
            f" {r['speedup']:8.2f}x {r['speedup_min']:5.2f}-{r['speedup_max']:.2f}x"
            f" {r['in_sweep_speedup']:8.2f}x"
        )
    print(
        f"median wall seconds of `shoal sweep` over {repeats} turns (cluster start included);"
        " range: each turn's speed-up; in-sweep: sweep.json"
    )
    print(json.dumps({"benchmark": "sweep", "rows": rows}))


if __name__ == "__main__":
    main()
