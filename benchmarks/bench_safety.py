"""Benchmark: the safety filter's cost, 10^3 and 10^4 vehicles packed in a moving formation.

Each fleet is a square lattice 1 m apart moving at 0.5 m/s (the formation), started off it
by 0.2 m (standard deviation) with random velocities (0.2 m/s), over a random digraph
(mean in-degree 3). The same run is timed without and with the filter (distance 0.5 m,
acceleration limit 1 m/s^2, sensing range 1.5 m: each vehicle senses its 8 lattice
neighbours), in one process, after an untimed run of each (compilation). The figure is the
filtered speed over the unfiltered one (issue 23's targets: at least 0.5 at 10^3, 0.3 at
10^4), with the filter's activity and the closest approach.

Usage: python benchmarks/bench_safety.py [--quick]
Prints a table and a JSON line.
"""

from __future__ import annotations

import json
import math
import statistics
import sys
import time

import numpy as np

from shoal import graph
from shoal.formation import formation_from_expressions
from shoal.output.safety_summary import closest_per_time
from shoal.sim import Fleet, run
from shoal.sim.safety import Safety

DT = 0.01
K1 = np.array([-2.0, -1.2])
K2 = np.array([0.5, 1.0])
SAFETY = Safety(distance=0.5, acceleration_limit=1.0, sensing_range=1.5)


def case(n: int, seed: int = 0):
    """The lattice fleet of n vehicles (n a square): fleet and formation."""
    side = math.isqrt(n)
    assert side * side == n
    rng = np.random.default_rng(seed)
    topology = graph.random(n, 3.0, (0.5, 1.5), seed=seed)
    index = np.arange(n)
    form = formation_from_expressions(
        n,
        ["gx + 0.5*t", "gy"],
        velocity=["0.5", "0"],
        parameters={"gx": (index % side).tolist(), "gy": (index // side).tolist()},
    )
    start = form.evaluate(np.array([0.0])).position[0]
    p = start + rng.normal(0, 0.2, start.shape)
    v = rng.normal(0, 0.2, start.shape) + np.array([0.5, 0.0])
    return Fleet(topology, K1, K2, p, v), form


def timed(n: int, duration: float, safety: Safety | None, repeats: int):
    fleet, form = case(n)
    run(fleet, form, duration=DT * 10, dt=DT, output_dt=DT * 10, safety=safety)  # compile
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        result = run(fleet, form, duration=duration, dt=DT, output_dt=duration / 10, safety=safety)
        times.append(time.perf_counter() - start)
    return statistics.median(times), result


def main() -> None:
    quick = "--quick" in sys.argv
    sizes = [(1024, 10.0), (10000, 2.0)] if not quick else [(1024, 2.0)]
    rows = []
    for n, duration in sizes:
        plain, _ = timed(n, duration, None, 3)
        filtered, result = timed(n, duration, SAFETY, 3)
        least, _ = closest_per_time(result.position)
        active = float(result.extra["safety_active"][1].mean())
        steps = duration / DT
        rows.append(
            {
                "agents": n,
                "steps": int(steps),
                "unfiltered_s": plain,
                "filtered_s": filtered,
                "speed_ratio": plain / filtered,
                "filtered_agent_steps_per_s": n * steps / filtered,
                "active_fraction_at_outputs": active,
                "min_distance_at_outputs": float(np.nanmin(least)),
                "infeasible_steps": int(result.safety_counts[0]),
            }
        )
    print(
        f"{'agents':>7} {'unfiltered s':>13} {'filtered s':>11} {'ratio':>6} {'active':>7} {'min d':>6}"
    )
    for r in rows:
        print(
            f"{r['agents']:>7} {r['unfiltered_s']:>13.3f} {r['filtered_s']:>11.3f} "
            f"{r['speed_ratio']:>6.2f} {r['active_fraction_at_outputs']:>7.3f} "
            f"{r['min_distance_at_outputs']:>6.3f}"
        )
    print(json.dumps({"bench_safety": rows}))


if __name__ == "__main__":
    main()
