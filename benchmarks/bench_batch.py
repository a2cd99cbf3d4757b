"""Benchmark: batched paper-sim1 runs per second, and 10^4 random-initial-state runs.

paper-sim1 (5 agents, 60 s, rk4 dt = 0.01, output every 0.05 s) with random initial states:

- engine: B runs in one :func:`shoal.sim.run` call along the batch axis, for several B,
  beside the baseline of the same runs one call each (B = 1) in the same process;
- chunk: the sweep's own task (:func:`shoal.sweep.runner.run_chunk`: scenario per run,
  design, batched integration, centre function, every metric of runs.csv), in this process;
- sweep: ``shoal sweep`` in a subprocess over 10^4 runs (``initial.random.seed`` 0..9999)
  on the embedded local cluster of 2 workers: the wall time a user sees, cluster start,
  imports and file writing included.

Usage: python benchmarks/bench_batch.py [--quick]
Prints a table and a JSON line.
"""

from __future__ import annotations

import json
import sys
import time
import tomllib
from dataclasses import replace

import numpy as np

from bench_sweep import sweep_wall
from shoal.mission.design import design
from shoal.scenario.load import load_scenario, packaged_text
from shoal.sim import Fleet, run
from shoal.sweep.runner import run_chunk


def engine_runs_per_second(batch: int, seed: int = 0) -> float:
    sc = load_scenario("paper-sim1")
    cert = design(sc)
    s = sc.simulation
    rng = np.random.default_rng(seed)
    x0 = rng.random((batch, sc.n_agents, 2)) * 10.0
    v0 = rng.random((batch, sc.n_agents, 2))
    fleet = Fleet(sc.topology, cert.K1, cert.K2, x0, v0)
    steps = {"dt": s.dt, "output_dt": s.output_dt}
    warm = replace(fleet, initial_position=x0[:1], initial_velocity=v0[:1])
    run(warm, sc.formation, duration=0.1, **steps)
    start = time.perf_counter()
    if batch == 1:
        one = replace(fleet, initial_position=x0[0], initial_velocity=v0[0])
        result = run(one, sc.formation, duration=s.duration, **steps)
    else:
        result = run(fleet, sc.formation, duration=s.duration, **steps)
    elapsed = time.perf_counter() - start
    assert not result.partial
    return batch / elapsed


def separate_runs_per_second(count: int) -> float:
    """The baseline: ``count`` runs, one engine call each."""
    return count / sum(1.0 / engine_runs_per_second(1, seed=k) for k in range(count))


def chunk_runs_per_second(count: int) -> float:
    base = tomllib.loads(packaged_text("paper-sim1"))
    del base["initial"]
    runs = [(k, {"initial.random.seed": k, "initial.random.scale": 10.0}) for k in range(count)]
    run_chunk(base, runs[:2])  # warm
    start = time.perf_counter()
    rows = run_chunk(base, runs)
    elapsed = time.perf_counter() - start
    assert all(row["status"] == "ok" for row in rows), {row["status"] for row in rows}
    return count / elapsed


SWEEP = """\
base = "paper-sim1"
mode = "grid"
[vary]
"initial.random.seed" = {{ range = [0, {runs}] }}
"initial.random.scale" = [10.0]
"""


def main() -> None:
    quick = "--quick" in sys.argv
    batches = [10, 100] if quick else [10, 100, 1000]
    separate = separate_runs_per_second(5 if quick else 20)
    rows = [{"batch": 1, "engine_runs_per_second": separate}]
    for b in batches:
        rows.append({"batch": b, "engine_runs_per_second": engine_runs_per_second(b)})
    chunk = chunk_runs_per_second(256)
    n_sweep = 1000 if quick else 10_000
    wall, info = sweep_wall(SWEEP, None, 2, n_sweep)
    print(f"{'batch':>6} {'runs/s':>10} {'vs separate':>12}")
    for r in rows:
        rate = r["engine_runs_per_second"]
        print(f"{r['batch']:>6} {rate:10.1f} {rate / separate:11.1f}x")
    print(f"run_chunk of 256 runs (build, design, batch, centre, metrics): {chunk:.1f} runs/s")
    print(
        f"shoal sweep, {n_sweep} runs, 2 workers: {wall:.1f} s wall "
        f"({n_sweep / wall:.0f} runs/s; chunk size {info['chunk_size']}, "
        f"in-sweep {info['wall_seconds']:.1f} s)"
    )
    print(
        json.dumps(
            {
                "benchmark": "batch",
                "scenario": "paper-sim1",
                "engine": rows,
                "run_chunk_runs_per_second": chunk,
                "sweep": {
                    "runs": n_sweep,
                    "workers": 2,
                    "wall_seconds": wall,
                    "chunk_size": info["chunk_size"],
                    "in_sweep_seconds": info["wall_seconds"],
                },
            }
        )
    )


if __name__ == "__main__":
    main()
