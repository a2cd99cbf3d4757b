"""Benchmark: fleets over delayed and time-slotted links, and their certificates.

Agent-steps per second of a double-integrator fleet over ideal links, a 0.6 s delay, 0.5 s
TDMA slots and 0.05 s slots (relative information, first-order hold, 20 % loss: five steps
between packets, the per-slot numpy packet update's cost), all on the compiled loop (the
channels' compiled twins), at 10, 100 and 1000 agents on a directed ring; then the time of
the certificates:
the delay margin (per mode, and the whole-system eigenproblem at 12 agents) and the TDMA
monodromy at 100 agents, the proven age bound at 60 and the Monte Carlo loss estimate at 40;
then the peak memory of 10^4 vehicles over lossy TDMA slots against the same run over ideal
links (each in a subprocess of its own). Issue 12's target is at least half the ideal rate at
1000 agents. Prints a table and a JSON line.
Usage: python benchmarks/bench_channels.py
"""

from __future__ import annotations

import json
import subprocess
import sys
import time

import numpy as np

from shoal import graph
from shoal.certify import delay_margin
from shoal.certify.age_tolerance import age_tolerance
from shoal.certify.loss_estimate import estimate_loss
from shoal.certify.tdma import tdma_verdict
from shoal.channels.delay import Delay
from shoal.channels.packet_loss import LossModel
from shoal.channels.tdma import Tdma
from shoal.formation import formation_from_expressions
from shoal.sim import Fleet, run

K1 = np.array([-2.0, -1.2])


def short_slots(n: int) -> Tdma:
    """0.05 s slots, relative information, first-order hold, 20 % independent loss."""
    return Tdma(0.05, tuple(range(n)), "relative", "first-order", LossModel("independent", 0.2))


K2 = np.array([0.34164079, 0.73301102])


def rate(n: int, channel, duration: float) -> float:
    topology = graph.cycle(n)
    form = formation_from_expressions(n, ["10*cos(0.1*t + 2*pi*i/N)", "10*sin(0.1*t + 2*pi*i/N)"])
    x0 = np.random.default_rng(1).normal(size=(n, 2))
    kwargs = {} if channel is None else {"channel": channel}
    fleet = Fleet(topology, K1, K2, x0, np.zeros((n, 2)))
    run(fleet, form, duration=0.2, dt=0.01, output_dt=0.1, **kwargs)  # warm up
    best = np.inf  # the best of three: a busy machine only ever slows a run down
    for _ in range(3):
        start = time.perf_counter()
        run(fleet, form, duration=duration, dt=0.01, output_dt=0.1, **kwargs)
        best = min(best, time.perf_counter() - start)
    return n * duration / 0.01 / best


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
        short = rate(n, short_slots(n), duration)
        rows.append({"N": n, "ideal": ideal, "delay": delayed, "tdma": slotted, "short": short})
    print(
        f"{'N':>6} {'ideal':>10} {'delay':>10} {'tdma':>10} {'short':>10}  "
        "delay/ideal tdma/ideal short/ideal (agent-steps/s)"
    )
    for r in rows:
        print(
            f"{r['N']:>6} {r['ideal']:10.3g} {r['delay']:10.3g} {r['tdma']:10.3g} "
            f"{r['short']:10.3g}  {r['delay'] / r['ideal']:10.3f} {r['tdma'] / r['ideal']:10.3f} "
            f"{r['short'] / r['ideal']:10.3f}"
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
    sixty = graph.random(60, 3.0, (0.5, 1.5), seed=1)
    _, certificates["age_tolerance_60"] = timed(
        lambda: age_tolerance(K1, K2, sixty.laplacian().toarray(), "relative")
    )
    forty = graph.random(40, 3.0, (0.5, 1.5), seed=1)
    _, certificates["loss_estimate_40"] = timed(
        lambda: estimate_loss(
            K1,
            K2,
            forty.laplacian().toarray(),
            1.0,
            list(range(40)),
            "messages",
            "zero-order",
            LossModel("independent", 0.2),
        )
    )
    for name, seconds in certificates.items():
        print(f"certificate {name}: {seconds:.2f} s")
    memory = {kind: peak_memory(kind) for kind in ("ideal", "tdma")}
    print(
        f"10^4 vehicles, 20 s at dt = 0.01, output every 0.1 s: peak memory {memory['ideal']:.0f} MB "
        f"(ideal), {memory['tdma']:.0f} MB (lossy TDMA)"
    )
    print(json.dumps({"rates": rows, "certificates": certificates, "peak_memory_mb": memory}))


MEMORY_RUN = """
import resource, sys
import numpy as np
from shoal import graph
from shoal.formation import formation_from_expressions
from shoal.channels.packet_loss import LossModel
from shoal.sim import run
from shoal.channels.tdma import Tdma
n = 10_000
topology = graph.random(n, 3.0, (0.5, 1.5), seed=1)
form = formation_from_expressions(n, ["10*cos(0.1*t + 2*pi*i/N)", "10*sin(0.1*t + 2*pi*i/N)"])
x0 = np.random.default_rng(1).normal(size=(n, 2))
kwargs = {}
if sys.argv[1] == "tdma":
    kwargs["channel"] = Tdma(0.01, tuple(range(n)), loss=LossModel("independent", 0.2))
run(topology, form, [-2.0, -1.2], [0.34, 0.73], x0, np.zeros((n, 2)), 20.0, 0.01, 0.1, **kwargs)
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
"""


def peak_memory(kind: str) -> float:
    """Peak resident memory (MB) of a 10^4-vehicle run in a fresh interpreter."""
    proc = subprocess.run(
        [sys.executable, "-c", MEMORY_RUN, kind], capture_output=True, text=True, check=True
    )
    return float(proc.stdout.strip().splitlines()[-1])


if __name__ == "__main__":
    main()
