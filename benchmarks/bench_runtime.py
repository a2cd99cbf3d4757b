"""Benchmark: the per-vehicle runtime's tick, and a fleet of processes against the engine alone.

Agent.step: vehicle 1 of a fleet in which it hears 5 or 50 others (a static lattice 5 m
apart, the ideal channel), timed per call with its neighbours' frames taken first (the
bytes decoded and checked, as on a vehicle) and alone; the formation's evaluation, which
both include, is timed on its own. Then the same over TDMA with each vehicle's safety
filter (``sensing = "messages"``, distance 1 m: every other vehicle's row, the QP). The fleet: paper-sim1 over 30 s with [controller] period = 0.1 s,
through ``shoal simulate`` and ``shoal sitl`` (5 vehicle processes and the sea over UDP),
both as subprocesses from the same process, and the same fleet of agents in one process
(no UDP) to split the wall time between the agents' work and the processes' traffic.

Usage: python benchmarks/bench_runtime.py [--quick]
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

import numpy as np

from shoal.mission.simulation import simulate
from shoal.runtime import Agent
from shoal.runtime.sea import LocalTransport, SeaFleet
from shoal.scenario.load import packaged_text, parse_scenario

KEY = b"benchmark fleet key"


#: What the filtered variant adds: TDMA slots and each vehicle's filter from its frames.
SAFE = (
    '[channel]\nkind = "tdma"\nslot = 0.001\n[safety]\ndistance = 1.0\n'
    'acceleration_limit = 1.0\nlimit_command = true\nsensing = "messages"\n'
)


def hub_scenario(neighbours: int, safe: bool = False) -> str:
    """Vehicle 1 hears every other of ``neighbours`` + 1; the others form a path from it."""
    n = neighbours + 1
    w = np.zeros((n, n))
    w[0, 1:] = 1.0
    w[np.arange(1, n), np.arange(n - 1)] = 1.0
    rows = ",\n".join("[" + ", ".join(f"{x:g}" for x in row) + "]" for row in w)
    gx = [float(k % 8) * 5 for k in range(n)]
    gy = [float(k // 8) * 5 for k in range(n)]
    return (
        f'name = "hub-{neighbours}"\ndimension = 2\n[topology]\nkind = "adjacency"\n'
        f"adjacency = [\n{rows}\n]\n[formation]\nparameters = {{ gx = {gx}, gy = {gy} }}\n"
        'position = ["gx", "gy"]\nvelocity = ["0", "0"]\n[gains]\nK1 = [-2.0, -1.2]\n'
        "[simulation]\nduration = 60.0\ndt = 0.01\noutput_dt = 0.1\n[controller]\nperiod = 0.1\n"
        + (SAFE if safe else "")
    )


def time_step(neighbours: int, calls: int, safe: bool = False) -> dict[str, float]:
    """Microseconds per Agent.step, with its neighbours' frames taken and alone."""
    sc = parse_scenario(hub_scenario(neighbours, safe))
    agent = Agent(sc, 1, key=KEY)
    gains, safety = agent.gains, agent.safety
    senders = [Agent(sc, j + 1, KEY, gains, safety=safety) for j in range(1, sc.n_agents)]
    home = sc.formation.evaluate(0.0).position  # each at its place, moving a little
    states = [(home[j] + 0.1, np.array([0.1, -0.1])) for j in range(sc.n_agents)]
    state = states[0]
    frames = [
        [s.frame_bytes(0.1 * (k + 1), states[s.index]) for s in senders] for k in range(calls)
    ]
    start = time.perf_counter()
    for k in range(calls):
        t = 0.1 * (k + 1)
        for data in frames[k]:
            agent.receive(data, t)
        agent.step(t, state)
    with_frames = (time.perf_counter() - start) / calls * 1e6
    assert agent.guard.rejected == 0 and len(agent.heard(0.1 * calls)) == neighbours
    start = time.perf_counter()
    for _ in range(calls):
        agent.step(0.1 * calls, state)
    alone = (time.perf_counter() - start) / calls * 1e6
    start = time.perf_counter()
    for k in range(calls):
        sc.formation.evaluate(0.1 * k)
    evaluate = (time.perf_counter() - start) / calls * 1e6
    return {"with_frames_us": with_frames, "step_us": alone, "formation_us": evaluate}


def cli_wall(*args: str) -> float:
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "shoal.cli", *args, "-q"], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    return time.perf_counter() - start


def fleet_walls(duration: float) -> dict[str, float]:
    """Wall time of simulate and sitl (subprocesses), and of the fleet of agents in process."""
    text = packaged_text("paper-sim1").replace("duration = 60.0", f"duration = {duration}")
    text += "\n[controller]\nperiod = 0.1\n"
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "fleet.toml"
        path.write_text(text)
        out = {
            "simulate_s": cli_wall("simulate", str(path), "-o", f"{folder}/simulate"),
            "sitl_s": cli_wall("sitl", str(path), "-o", f"{folder}/sitl"),
        }
    sc = parse_scenario(text)
    start = time.perf_counter()
    simulate(sc)
    out["engine_in_process_s"] = time.perf_counter() - start
    agents = [Agent(sc, i + 1, key=KEY) for i in range(sc.n_agents)]
    start = time.perf_counter()
    simulate(sc, remote=SeaFleet(sc, LocalTransport(agents)))
    out["agents_in_process_s"] = time.perf_counter() - start
    return out


def main() -> None:
    quick = "--quick" in sys.argv
    calls = 200 if quick else 2000
    rows = {}
    for safe in (False, True):
        for neighbours in (5, 50):
            runs = [time_step(neighbours, calls, safe) for _ in range(1 if quick else 3)]
            name = f"{neighbours}{' filtered' if safe else ''}"
            rows[name] = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
    print(f"{'neighbours':>12} {'receive+step us':>16} {'step us':>9} {'formation us':>13}")
    for name, row in rows.items():
        print(
            f"{name:>12} {row['with_frames_us']:>16.1f} {row['step_us']:>9.1f} "
            f"{row['formation_us']:>13.1f}"
        )
    walls = fleet_walls(10.0 if quick else 30.0)
    ratio = walls["sitl_s"] / walls["simulate_s"]
    print(
        f"paper-sim1, period 0.1 s: simulate {walls['simulate_s']:.2f} s, sitl "
        f"{walls['sitl_s']:.2f} s ({ratio:.2f}x); in process: engine "
        f"{walls['engine_in_process_s']:.2f} s, fleet of agents {walls['agents_in_process_s']:.2f} s"
    )
    print(json.dumps({"agent_step": rows, "fleet": walls, "sitl_over_simulate": ratio}))


if __name__ == "__main__":
    main()
