"""Benchmark: sweep throughput at scale, and with 1 and 2 local workers.

**Scale** (the default). ``shoal sweep`` of paper-sim1 on the embedded cluster of two
workers, in a subprocess (imports, cluster start, files and figures included), over 64,
10^3, 10^4 and 10^5 runs of random initial states (superposed: the linear fleet's runs
from its basis) and over 64, 10^3 and 10^4 runs that also vary K2 over 100 values (the
engine: each run integrated), with in the same run the physical limit: two processes of
the bare batched engine (``shoal.sim.run`` on batches of 256 of the K2 runs, nothing
else), and sampled rows of each 10^4-run sweep against ``shoal simulate`` of the same run
(final_error, min_distance, relative). ``--full`` adds 10^5 K2 runs (about 4 minutes).

**Workers** (``--workers-table``). ``shoal sweep`` runs in a subprocess (the user's command, cluster start, imports, files and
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

Usage: python benchmarks/bench_sweep.py [--quick] [--full] [--workers-table]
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


#: 100 K2 values for the engine route (each stable with paper-sim1's K1; seeded).
K2_VALUES = [
    [round(0.4 + 1.1 * ((7 * k) % 100) / 100, 4), round(0.8 + 1.2 * ((13 * k) % 100) / 100, 4)]
    for k in range(100)
]


def scale_sweep(runs: int, vary_k2: bool) -> str:
    """A paper-sim1 sweep of ``runs`` runs: seeds only, or seeds times the 100 K2 values."""
    if not vary_k2:
        return SWEEP.format(base="paper-sim1").format(runs=runs)
    seeds = max(1, runs // len(K2_VALUES))
    values = K2_VALUES[: min(len(K2_VALUES), runs)]
    return (
        'base = "paper-sim1"\nmode = "grid"\n[vary]\n'
        f'"initial.random.seed" = {{ range = [0, {seeds}] }}\n"gains.K2" = {json.dumps(values)}\n'
    )


def scale_wall(text: str, runs: int, samples: int = 0) -> tuple[float, dict, dict]:
    """``shoal sweep`` of ``text`` on 2 workers: wall (s), sweep.json, sampled differences.

    The differences: per metric (final_error, min_distance), the largest relative and
    absolute difference between ``samples`` rows and ``shoal simulate`` of the same runs.
    """
    import csv

    from shoal.sweep.spec import parse_sweep
    from shoal.toml_text import dumps

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        spec = folder / "SWEEP.toml"
        spec.write_text(text, encoding="utf-8")
        shoal = Path(sys.executable).with_name("shoal")
        start = time.perf_counter()
        subprocess.run(
            [str(shoal), "sweep", str(spec), "-o", str(folder / "out"), "--workers", "2"],
            check=True,
            capture_output=True,
        )
        wall = time.perf_counter() - start
        info = json.loads((folder / "out" / "sweep.json").read_text(encoding="utf-8"))
        assert info["counts"] == {"ok": runs}, info["counts"]
        worst: dict[str, list[float]] = {}
        if samples:
            sweep = parse_sweep(text)
            rows = list(csv.DictReader((folder / "out" / "runs.csv").open(encoding="utf-8")))
            for k in range(0, runs, max(1, runs // samples))[:samples]:
                scenario = folder / f"run-{k}.toml"
                scenario.write_text(dumps(sweep.scenario_data(k)), encoding="utf-8")
                one = folder / f"run-{k}"
                subprocess.run(
                    [str(shoal), "simulate", str(scenario), "-o", str(one)], capture_output=True
                )
                want = json.loads((one / "summary.json").read_text(encoding="utf-8"))["metrics"]
                for name in ("final_error", "min_distance"):
                    gap = abs(float(rows[k][name]) - want[name])
                    rel, absolute = worst.get(name, [0.0, 0.0])
                    worst[name] = [max(rel, gap / abs(want[name])), max(absolute, gap)]
    return wall, info, worst


ENGINE_SHARE = """
import json, sys, time
import numpy as np
import shoal
from shoal.sim import Fleet, run
sc = shoal.load_scenario("paper-sim1")
cert = shoal.design(sc)
k2 = np.array({k2})
runs, seed = int(sys.argv[1]), int(sys.argv[2])
rng = np.random.default_rng(seed)
def batch(size):
    x0 = rng.random((size, 5, 2)) * 10
    K2 = k2[rng.integers(0, len(k2), size)]
    fleet = Fleet(sc.topology, np.tile(cert.K1, (size, 1)), K2, x0, np.zeros_like(x0))
    s = sc.simulation
    return run(fleet, sc.formation, duration=s.duration, dt=s.dt, output_dt=s.output_dt)
batch(8)  # the kernels loaded
start = time.perf_counter()
done = 0
while done < runs:
    size = min(256, runs - done)
    batch(size)
    done += size
print(json.dumps({{"seconds": time.perf_counter() - start, "runs": runs}}))
"""


def physical_limit(runs: int) -> float:
    """Runs per second of two processes of the bare batched engine, ``runs`` each."""
    code = ENGINE_SHARE.format(k2=json.dumps(K2_VALUES))
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", code, str(runs), str(seed)], stdout=subprocess.PIPE, text=True
        )
        for seed in (1, 2)
    ]
    seconds = [json.loads(p.communicate()[0])["seconds"] for p in procs]
    return 2 * runs / max(seconds)


def scale_main(quick: bool, full: bool) -> None:
    """The scale table: wall times at 64 ... 10^5 runs, both routes, and the limit."""
    sizes = [64, 1000] if quick else [64, 1000, 10_000, 100_000]
    scale_wall(scale_sweep(64, False), 64)  # warm: numba's on-disk caches, the file cache
    rows = []
    for route, vary_k2, counts in (
        ("initial states (superposed)", False, sizes),
        ("K2 and initial states (engine)", True, sizes if full else sizes[:3]),
    ):
        for runs in counts:
            samples = 3 if runs == (1000 if quick else 10_000) else 0
            wall, info, worst = scale_wall(scale_sweep(runs, vary_k2), runs, samples)
            rows.append(
                {
                    "route": route,
                    "runs": runs,
                    "wall": wall,
                    "in_sweep": info["wall_seconds"],
                    "routes": info.get("routes"),
                    "chunks": info["chunks"],
                    "sampled": worst or None,
                }
            )
    limit = physical_limit(1000 if quick else 5000)
    print(f"{'route':>31} {'runs':>7} {'wall':>8} {'x 64 runs':>10} {'runs/s':>8} {'chunks':>7}")
    for r in rows:
        first = next(x for x in rows if x["route"] == r["route"])
        r["ratio_to_64"] = r["wall"] / first["wall"]
        r["runs_per_second"] = r["runs"] / r["wall"]
        print(
            f"{r['route']:>31} {r['runs']:>7} {r['wall']:7.1f}s {r['ratio_to_64']:9.2f}x"
            f" {r['runs_per_second']:8.0f} {r['chunks']:>7}"
            + (
                "  sampled rows vs simulate: "
                + ", ".join(f"{m} {v[0]:.1e} rel ({v[1]:.1e} abs)" for m, v in r["sampled"].items())
                if r["sampled"]
                else ""
            )
        )
    print(f"physical limit, two processes of the bare batched engine (K2 runs): {limit:.0f} runs/s")
    print(json.dumps({"benchmark": "sweep-scale", "rows": rows, "engine_limit": limit}))


def main() -> None:
    quick = "--quick" in sys.argv
    if "--workers-table" not in sys.argv:
        scale_main(quick, "--full" in sys.argv)
        return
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
