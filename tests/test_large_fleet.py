"""Large fleets (issue 5): a 10^5-agent run with decimated output stays under 2 GB."""

import json
import subprocess
import sys

import numba
import numpy as np

import shoal
from conftest import count_parallel_calls
from shoal.formation import formation_from_expressions
from shoal.formation.batch import weighted_sums
from shoal.sim import Fleet, run
from shoal.vehicles import double_integrator

SCRIPT = """
import json, resource
import shoal
from shoal.scenario.load import build_scenario
data = {
    "name": "large-fleet",
    "topology": {"kind": "random", "agents": 100000, "mean_in_degree": 3.0, "seed": 1,
                 "weights": [0.5, 1.5]},
    "formation": {"parameters": {"R": 50.0, "w": 0.05},
                  "position": ["R*cos(w*t + 2*pi*(i-1)/N)", "R*sin(w*t + 2*pi*(i-1)/N)"]},
    "gains": {"K1": [-2.0, -1.2], "K2": [0.5, 1.0]},
    "initial": {"random": {"seed": 2, "scale": 10.0}},
    "simulation": {"duration": 1.0, "dt": 0.01, "output_dt": 1.0},
}
sc = build_scenario(data)
cert = shoal.design(sc)
ds = shoal.simulate(sc, certificate=cert)
print(json.dumps({
    "peak": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
    "dense": cert.eigenvalues is not None, "re_lambda2": cert.re_lambda2, "ok": cert.ok,
    "e": ds["formation_error"].values.tolist(), "times": ds.sizes["time"],
}))
"""


def test_a_hundred_thousand_agents_stay_under_two_gigabytes():
    proc = subprocess.run(
        [sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=600
    )
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["peak"] < 2 * 1024**3, out["peak"]
    # the design stayed sparse: no dense spectrum, Re(lambda_2) by the sparse route
    assert out["dense"] is False and 1e-4 < out["re_lambda2"] < 0.1 and out["ok"]
    assert out["times"] == 2 and np.all(np.isfinite(out["e"])) and out["e"][1] < out["e"][0]


def test_weighted_sums_by_the_separable_form_equal_direct_sums(rng):
    f = formation_from_expressions(50, ["3*cos(0.2*t + 2*pi*i/N) + t", "sin(0.2*t - i)"])
    w = rng.random(50)
    t = np.linspace(0.0, 30.0, 41)
    fast = weighted_sums(f, w, t)
    direct = f.evaluate(t)
    for got, values in zip(
        fast, (direct.position, direct.velocity, direct.acceleration), strict=True
    ):
        want = np.einsum("j,tjk->tk", w, values)
        assert np.abs(got - want).max() <= 1e-12 * (1 + np.abs(want).max())
    # and a switching formation takes the direct route
    sim1 = shoal.load_scenario("paper-sim1").formation
    xs, _, _ = weighted_sums(sim1, np.full(5, 0.2), t)
    assert np.abs(xs - 0.2 * sim1.evaluate(t).position.sum(axis=1)).max() <= 1e-12


def test_the_multi_core_kernel_equals_the_one_core_kernel(monkeypatch, rng):
    n = 2000
    topo = shoal.graph.random(n, 3.0, (0.5, 1.5), seed=3)
    form = formation_from_expressions(
        n, ["5*cos(0.1*t + 2*pi*(i-1)/N)", "5*sin(0.1*t + 2*pi*(i-1)/N)"]
    )
    x0, v0 = rng.normal(size=(2, n, 2)), rng.normal(size=(2, n, 2))
    k1 = np.array([[-2.0, -1.2], [-1.5, -1.0]])
    k2 = np.array([[0.5, 1.0], [0.6, 1.1]])
    one_core = run(Fleet(topo, k1, k2, x0, v0), form, duration=1.0, dt=0.01, output_dt=0.1)
    calls = count_parallel_calls(monkeypatch)
    monkeypatch.setattr(double_integrator, "PARALLEL_MIN_VALUES", 1)
    multi_core = run(Fleet(topo, k1, k2, x0, v0), form, duration=1.0, dt=0.01, output_dt=0.1)
    if numba.get_num_threads() > 1:
        assert calls  # the multi-core kernel ran
    # every agent's arithmetic is the same on any thread: bit for bit
    assert np.array_equal(one_core.position, multi_core.position)
    assert np.array_equal(one_core.velocity, multi_core.velocity)
