"""Benchmark: shoal's run time on a busy machine, beside two multi-threaded BLAS neighbours.

Each neighbour is a process multiplying 200 x 200 matrices in a loop with its BLAS's own
threads (one per core), the load that made small linear algebra fight for the cores. The
measured job, in a fresh process each time, designs and simulates paper-sim1 and a
6-vehicle ring for 120 s (the issue's two cases), three times, and reports its median
wall time. Four settings, in the same run:

- alone / loaded: without and with the two neighbours;
- shoal: as shipped (BLAS held to one thread around the design and the engine);
- unlimited: the same job with that limit switched off (the previous behaviour);
- one-thread: the job with OPENBLAS_NUM_THREADS=1 set for the whole process, the best a
  user could do by hand.

The target: loaded shoal within 1.5x of the one-thread time under the same load.

Then a large fleet, for the parallel compiled loop: a 10^4-agent ring (20,000 values, over
the parallel threshold of the double integrator in 2-D at its 4 floats per agent) for 10 s
beside two busy neighbours running plain Python loops (no BLAS), as shipped (the loop
chosen per block by its measured time, :mod:`shoal.sim.loop_choice`), with the parallel
loop forced (the previous behaviour) and with NUMBA_NUM_THREADS=1. The target: as shipped
within 1.5x of one thread under load. Measured 2026-12-19 (medians of 3): loaded, 1.58 s
against 1.54 s on one thread (1.03x), the parallel loop forced 1.89 s (single runs up to
10.7 s); alone, 0.91 s against 1.12 s on one thread.
Usage: python benchmarks/bench_load.py [repeats]
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import time

RING = """
name = "ring6"
[topology]
kind = "cycle"
agents = 6
[formation]
parameters = { r = 8.0, w = 0.1 }
position = ["r*cos(w*t + 2*pi*(i-1)/N)", "r*sin(w*t + 2*pi*(i-1)/N)"]
[gains]
K1 = [-2.0, -1.2]
[initial]
random = { seed = 3, scale = 10.0 }
[simulation]
duration = 120.0
dt = 0.01
output_dt = 0.1
"""

JOB = """
import sys, time, contextlib
import shoal, shoal.blas
if sys.argv[1] == "unlimited":
    shoal.blas.one_blas_thread = contextlib.nullcontext
    import shoal.design, shoal.mission.simulation, shoal.sim.engine
    for module in (shoal.design, shoal.mission.simulation, shoal.sim.engine):
        module.one_blas_thread = contextlib.nullcontext
start = time.perf_counter()
for scenario in (shoal.load_scenario("paper-sim1"), shoal.parse_scenario(sys.argv[2])):
    shoal.simulate(scenario)
print(time.perf_counter() - start)
"""

NEIGHBOUR = """
import time, numpy as np
a = np.random.default_rng(0).random((200, 200))
end = time.monotonic() + float(__import__("sys").argv[1])
while time.monotonic() < end:
    a = a @ a
    a /= np.abs(a).max()
"""


FLEET = """
import sys, time, shoal
from shoal.scenario.load import build_scenario
if sys.argv[1] == "forced":
    import shoal.sim.loop_choice as choice, shoal.sim.rk4 as rk4
    class Forced(choice.LoopChoice):
        def next_block(self):
            return self.parallel_allowed, None, False
        def finished(self, *args):
            pass
    rk4.LoopChoice = Forced
n = int(sys.argv[2])
sc = build_scenario({"name": "ring", "topology": {"kind": "cycle", "agents": n},
    "formation": {"parameters": {"r": 50.0},
                  "position": [f"r*cos(2*pi*i/{n})", f"r*sin(2*pi*i/{n})"]},
    "gains": {"K1": [-2.0, -1.2], "K2": [1.0, 1.5]},
    "initial": {"random": {"seed": 1, "scale": 10.0}},
    "simulation": {"duration": 10.0, "dt": 0.01, "output_dt": 0.5}})
shoal.simulate(sc)  # compiles or loads the loops
start = time.perf_counter()
shoal.simulate(sc)
print(time.perf_counter() - start)
"""

BUSY = "import time, sys\nend = time.monotonic() + float(sys.argv[1])\nwhile time.monotonic() < end: pass\n"


def timed_script(script: str, args: list[str], **env: str) -> float:
    """The seconds a fresh process running ``script`` prints last (``env`` added)."""
    proc = subprocess.run(
        [sys.executable, "-c", script, *args],
        capture_output=True,
        text=True,
        env={**os.environ, **env},
    )
    if proc.returncode != 0:
        raise RuntimeError(proc.stderr)
    return float(proc.stdout.split()[-1])


def fleet_job(setting: str, agents: int) -> float:
    env = {"NUMBA_NUM_THREADS": "1"} if setting == "one-thread" else {}
    return timed_script(FLEET, [setting, str(agents)], **env)


def large_fleet(repeats: int, agents: int = 10_000) -> dict[str, float]:
    """Medians of the large fleet's simulate time: shipped, forced parallel, one thread."""
    settings = ("shoal", "forced", "one-thread")
    times: dict[str, list[float]] = {f"{s}, {w}": [] for w in ("alone", "loaded") for s in settings}
    for _ in range(repeats):
        for s in settings:
            times[f"{s}, alone"].append(fleet_job(s, agents))
    busy = [subprocess.Popen([sys.executable, "-c", BUSY, "3600"]) for _ in range(2)]
    try:
        time.sleep(1.0)
        for _ in range(repeats):
            for s in settings:
                times[f"{s}, loaded"].append(fleet_job(s, agents))
    finally:
        for p in busy:
            p.kill()
            p.wait()
    medians = {k: statistics.median(v) for k, v in times.items()}
    print(f"\n{agents}-agent ring, 10 s, beside two busy Python loops")
    for k, v in times.items():
        print(f"{k:>22} {medians[k]:9.2f}  {', '.join(f'{x:.2f}' for x in v)}")
    ratio = medians["shoal, loaded"] / medians["one-thread, loaded"]
    print(f"loaded shoal / loaded one-thread: {ratio:.2f}x (target <= 1.5x)")
    return {**medians, "ratio": ratio}


def job(setting: str) -> float:
    one = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    mode = "unlimited" if setting == "unlimited" else "shoal"
    return timed_script(JOB, [mode, RING], **(one if setting == "one-thread" else {}))


def neighbours(seconds: float) -> list[subprocess.Popen]:
    env = {k: v for k, v in os.environ.items() if not k.endswith("_NUM_THREADS")}
    return [
        subprocess.Popen([sys.executable, "-c", NEIGHBOUR, str(seconds)], env=env) for _ in range(2)
    ]


def main() -> None:
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    settings = ("shoal", "unlimited", "one-thread")
    times: dict[str, list[float]] = {f"{s}, {w}": [] for w in ("alone", "loaded") for s in settings}
    for _ in range(repeats):  # alternate the settings so that drift hits all alike
        for s in settings:
            times[f"{s}, alone"].append(job(s))
    load = neighbours(3600)
    try:
        time.sleep(1.0)
        for _ in range(repeats):
            for s in settings:
                times[f"{s}, loaded"].append(job(s))
    finally:
        for p in load:
            p.kill()
            p.wait()
    medians = {k: statistics.median(v) for k, v in times.items()}
    print(f"{'setting':>22} {'median s':>9}  runs")
    for k, v in times.items():
        print(f"{k:>22} {medians[k]:9.2f}  {', '.join(f'{x:.2f}' for x in v)}")
    ratio = medians["shoal, loaded"] / medians["one-thread, loaded"]
    before = medians["unlimited, loaded"] / medians["one-thread, loaded"]
    print(f"loaded shoal / loaded one-thread: {ratio:.2f}x (target <= 1.5x)")
    print(f"loaded without the limit / loaded one-thread: {before:.2f}x")
    fleet = large_fleet(repeats)
    summary = {"times": times, "medians": medians, "ratio": ratio, "unlimited": before}
    print(json.dumps({**summary, "large_fleet": fleet}))


if __name__ == "__main__":
    main()
