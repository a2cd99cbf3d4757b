"""Benchmark: vehicle-steps per second of the 3-DOF AUV fleet (REMUS 100), rk4, dt = 0.01.

One vehicle-step is one vehicle (outer-loop protocol, computed-torque inner loop, 3-DOF plant)
advanced by one RK4 step. N = 1000 on a random digraph (mean in-degree 3) with a rotating
ring, course-following heading, for three vehicle set-ups (nominal; a Gauss-Markov current
without feed-forward; actuator limits with an uncertain plant), and the REMUS 100 torpedo
(its reference tracker, thrust and rudder limits). Beside it, in the same
process: the generic RK4 path (numpy stepping with the same compiled vehicle rates, which is
what any subclass of AUV3DOF takes) and the double-integrator engine on the same fleet.

Usage: python benchmarks/bench_auv.py [--quick]
Prints a table and a JSON line.
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np

from shoal import graph
from shoal.formation import formation_from_expressions
from shoal.sim import Fleet, run
from shoal.vehicles.auv3dof import AUV3DOF, Current, GaussMarkov
from shoal.vehicles.hulls import hull
from shoal.vehicles.torpedo import Torpedo
from shoal.vehicles.torpedo_sets import TORPEDOES

DT = 0.01
K1 = np.array([-2.0, -1.2])
K2 = np.array([0.5, 1.0])


class GenericAUV(AUV3DOF):
    """The same vehicle, stepped by the generic (numpy) RK4 path."""


class GenericTorpedo(Torpedo):
    """The torpedo, stepped by the generic (numpy) RK4 path."""


def fleet(n: int):
    topo = graph.random(n, 3.0, (0.5, 1.5), seed=0)
    form = formation_from_expressions(
        n, ["5*cos(0.1*t + 2*pi*(i-1)/N)", "5*sin(0.1*t + 2*pi*(i-1)/N)"]
    )
    rng = np.random.default_rng(0)
    return topo, form, rng.normal(size=(n, 2)), rng.normal(size=(n, 2))


def setups(horizon: float) -> dict[str, dict]:
    remus = hull("remus100")
    current = Current(0.3, 0.8, GaussMarkov(0.05, 0.02, seed=1), horizon=horizon)
    return {
        "nominal": {"plant": remus, "controller": remus},
        "current": {"plant": remus, "controller": remus, "current": current},
        "limits+uncertain": {
            "plant": remus.scaled(mass=1.1, damping=0.8),
            "controller": remus,
            "limits": remus.limits,
        },
    }


def rate(vehicle, n: int, steps: int) -> float:
    topo, form, x0, v0 = fleet(n)
    run(
        Fleet(topo, K1, K2, x0, v0, vehicle=vehicle), form, duration=2 * DT, dt=DT, output_dt=2 * DT
    )  # warm
    t_end = steps * DT
    start = time.perf_counter()
    result = run(
        Fleet(topo, K1, K2, x0, v0, vehicle=vehicle), form, duration=t_end, dt=DT, output_dt=t_end
    )
    elapsed = time.perf_counter() - start
    assert not result.partial, result.reason
    return n * steps / elapsed


def main() -> None:
    quick = "--quick" in sys.argv
    n = 1000
    steps = 200 if quick else 1000
    repeats = 1 if quick else 3
    rows = []
    for name, kw in setups(steps * DT + 1.0).items():
        rows.append(
            {
                "setup": name,
                "N": n,
                "steps": steps,
                "engine": max(rate(AUV3DOF(**kw), n, steps) for _ in range(repeats)),
                "generic_path": rate(GenericAUV(**kw), n, max(20, steps // 10)),
            }
        )
    remus = hull("remus100")
    torpedo = {"plant": remus, "controller": remus, "actuators": TORPEDOES["remus100"]}
    rows.append(
        {
            "setup": "torpedo",
            "N": n,
            "steps": steps,
            "engine": max(rate(Torpedo(**torpedo), n, steps) for _ in range(repeats)),
            "generic_path": rate(GenericTorpedo(**torpedo), n, max(20, steps // 10)),
        }
    )
    double_integrator = max(rate(None, n, steps) for _ in range(repeats))
    print(f"{'setup':>17} {'engine':>10} {'generic':>10} {'ratio':>7}")
    for r in rows:
        print(
            f"{r['setup']:>17} {r['engine']:10.3g} {r['generic_path']:10.3g}"
            f" {r['engine'] / r['generic_path']:6.1f}x"
        )
    print(f"double-integrator engine, same fleet: {double_integrator:.3g} agent-steps/s")
    print(f"vehicle-steps per second, N = {n}, remus100, best of {repeats}")
    print(
        json.dumps(
            {
                "benchmark": "auv",
                "vehicle_steps_per_second": rows,
                "double_integrator": double_integrator,
            }
        )
    )


if __name__ == "__main__":
    main()
