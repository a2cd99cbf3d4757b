"""Benchmark: what fleet events cost the engine, and what the resilience block costs a design.

The engine: 10^3 vehicles over a random digraph (mean in-degree 3) flying a static lattice,
60 s at dt = 0.01, timed without events and with 20 events (10 links cut, 10 restored, at
times off the output grid): each event ends a compiled block and changes the weights in
place, so the ratio should stay near 1. The design: the resilience block of random digraphs
of 20, 50, 100 and 700 vehicles (single losses, critical links, the loss tolerance), timed
alone. Ratios and times are of the same process.

Usage: python benchmarks/bench_events.py [--quick]
Prints a table and a JSON line.
"""

from __future__ import annotations

import json
import statistics
import sys
import time

import numpy as np

from shoal import graph
from shoal.certify.resilience import (
    critical_links,
    critical_vehicles,
    loss_tolerance,
    vehicle_losses,
)
from shoal.formation import formation_from_expressions
from shoal.graph.events import FleetEvent, FleetEvents
from shoal.sim import Fleet, run

DT = 0.01
K1 = np.array([-2.0, -1.2])
K2 = np.array([0.5, 1.0])


def case(n: int, duration: float, seed: int = 0):
    """A random fleet of n vehicles on a static lattice, and 20 link events in the run."""
    rng = np.random.default_rng(seed)
    topology = graph.random(n, 3.0, (0.5, 1.5), seed=seed)
    side = int(np.ceil(np.sqrt(n)))
    index = np.arange(n)
    form = formation_from_expressions(
        n, ["gx", "gy"], parameters={"gx": (index % side).tolist(), "gy": (index // side).tolist()}
    )
    p = form.evaluate(np.array([0.0])).position[0] + rng.normal(0, 0.5, (n, 2))
    receivers, senders, _ = topology.edges
    picked = rng.choice(receivers.size, 10, replace=False)
    events = []
    gap = duration / 20.0  # off the step grid (dt = 0.01) by a few milliseconds
    for k, e in enumerate(picked):
        link = (int(senders[e]), int(receivers[e]))
        events.append(FleetEvent(gap * (2 * k + 1) + 0.003, "cut", link=link))
        events.append(FleetEvent(gap * (2 * k + 1.5) + 0.007, "restore", link=link))
    events.sort(key=lambda ev: ev.time)
    return Fleet(topology, K1, K2, p, np.zeros((n, 2))), form, FleetEvents(tuple(events))


def timed_run(n: int, duration: float, with_events: bool, repeats: int) -> float:
    fleet, form, events = case(n, duration)
    chosen = events if with_events else None
    run(fleet, form, duration=DT * 10, dt=DT, output_dt=DT * 10)  # compile
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run(fleet, form, duration=duration, dt=DT, output_dt=0.1, events=chosen)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def timed_resilience(n: int) -> float:
    topology = graph.random(n, 3.0, (0.5, 1.5), seed=1)
    start = time.perf_counter()
    critical_vehicles(vehicle_losses(topology, K1, K2))
    critical_links(topology)
    loss_tolerance(topology)
    return time.perf_counter() - start


def main() -> None:
    quick = "--quick" in sys.argv
    duration, repeats = (10.0, 1) if quick else (60.0, 3)
    plain = timed_run(1000, duration, False, repeats)
    changed = timed_run(1000, duration, True, repeats)
    print(f"{'engine, 1000 vehicles':<28} {'no events':>10} {'20 events':>10} {'ratio':>7}")
    print(f"{'':<28} {plain:>9.3f}s {changed:>9.3f}s {plain / changed:>7.2f}")
    sizes = (20, 50) if quick else (20, 50, 100, 700)
    design = {n: timed_resilience(n) for n in sizes}
    for n, seconds in design.items():
        print(f"resilience block, {n:>4} vehicles: {seconds:.3f} s")
    print(
        json.dumps(
            {
                "engine_seconds": plain,
                "engine_events_seconds": changed,
                "speed_ratio": plain / changed,
                "resilience_seconds": design,
            }
        )
    )


if __name__ == "__main__":
    main()
