"""Benchmark: fleets over delayed and time-slotted links, and their certificates.

Agent-steps per second of a double-integrator fleet over ideal links (the compiled loop),
a 0.6 s delay and 0.5 s TDMA slots (both on the numpy RK4 path: they have no compiled twin
yet), at 10, 100 and 1000 agents on a directed ring; then the time of the certificates:
the delay margin (per mode, and the whole-system eigenproblem at 12 agents) and the TDMA
monodromy at 100 agents. Issue 12's target is at least half the ideal rate at 1000 agents;
the ratios say how far the numpy path is from it. Prints a table and a JSON line.
Usage: python benchmarks/bench_channels.py
"""

from __future__ import annotations

import json
import time

import numpy as np

from shoal import delay_margin, graph
from shoal.formation import formation_from_expressions
from shoal.sim import run
from shoal.sim.delay_channel import Delay
from shoal.sim.tdma_channel import Tdma
from shoal.tdma_certificate import tdma_verdict

K1 = np.array([-2.0, -1.2])
K2 = np.array([0.34164079, 0.73301102])


def rate(n: int, channel, duration: float) -> float:
    topology = graph.cycle(n)
    form = formation_from_expressions(n, ["10*cos(0.1*t + 2*pi*i/N)", "10*sin(0.1*t + 2*pi*i/N)"])
    x0 = np.random.default_rng(1).normal(size=(n, 2))
    kwargs = {} if channel is None else {"channel": channel}
    run(topology, form, K1, K2, x0, np.zeros((n, 2)), 0.2, 0.01, 0.1, **kwargs)  # warm up
    start = time.perf_counter()
    run(topology, form, K1, K2, x0, np.zeros((n, 2)), duration, 0.01, 0.1, **kwargs)
    return n * duration / 0.01 / (time.perf_counter() - start)


def timed(func):
    start = time.perf_counter()
    value = func()
    return value, time.perf_counter() - start


def main() -> None:
    rows = []
    for n, duration in ((10, 20.0), (100, 10.0), (1000, 2.0)):
        ideal = rate(n, None, duration)
        delayed = rate(n, Delay(0.6, "messages"), duration)
        slotted = rate(n, Tdma(0.5, tuple(range(n))), duration)
        rows.append({"N": n, "ideal": ideal, "delay": delayed, "tdma": slotted})
    print(
        f"{'N':>6} {'ideal':>10} {'delay':>10} {'tdma':>10}  delay/ideal tdma/ideal (agent-steps/s)"
    )
    for r in rows:
        print(
            f"{r['N']:>6} {r['ideal']:10.3g} {r['delay']:10.3g} {r['tdma']:10.3g}  "
            f"{r['delay'] / r['ideal']:10.3f} {r['tdma'] / r['ideal']:10.3f}"
        )
    certificates = {}
    ring = graph.cycle(1000)
    _, certificates["delay_per_mode_1000"] = timed(
        lambda: delay_margin.delay_margin(
            K1, K2, ring.laplacian().toarray(), ring.nonzero_eigenvalues(), "relative"
        )
    )
    small = graph.random(12, 2.0, (0.5, 1.5), seed=1)
    _, certificates["delay_whole_system_12"] = timed(
        lambda: delay_margin.delay_margin(
            K1, K2, small.laplacian().toarray(), small.nonzero_eigenvalues(), "messages"
        )
    )
    fleet = graph.random(100, 3.0, (0.5, 1.5), seed=1)
    for info in ("messages", "relative"):
        _, certificates[f"tdma_{info}_100"] = timed(
            lambda info=info: tdma_verdict(
                K1, K2, fleet.laplacian().toarray(), 2.0, list(range(100)), info
            )
        )
    for name, seconds in certificates.items():
        print(f"certificate {name}: {seconds:.2f} s")
    print(json.dumps({"rates": rows, "certificates": certificates}))


if __name__ == "__main__":
    main()
