"""The torpedo AUV (issue 13): its plant against Prestero, its tracker, its input errors."""

import json
import math
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

import shoal
from shoal.scenario.load import packaged_text
from shoal.vehicles.auv_equations import MODEL_SIZE
from shoal.vehicles.hulls import PRESTERO_REMUS100
from shoal.vehicles.torpedo import Torpedo
from shoal.vehicles.torpedo_equations import OUT_WIDTH, STATE_WIDTH, torpedo_rates
from shoal.vehicles.torpedo_sets import TORPEDOES

P = PRESTERO_REMUS100


def prestero_rates(nu, thrust, rudder):
    """u', v', r' of Prestero's planar equations with his fin terms, written out here.

    m (u' - v r) = X_u|u| u|u| + X_udot u' + X_vr v r + X_rr r^2 + X_prop
    m (v' + u r) = Y_v|v| v|v| + Y_r|r| r|r| + Y_vdot v' + Y_rdot r' + Y_ur u r + Y_uv u v
                   + Y_uudr u^2 delta
    Izz r'       = N_v|v| v|v| + N_r|r| r|r| + N_vdot v' + N_rdot r' + N_ur u r + N_uv u v
                   + N_uudr u^2 delta
    """
    u, v, r = nu
    m = P["m"]
    lhs = np.array(
        [
            [m - P["X_udot"], 0.0, 0.0],
            [0.0, m - P["Y_vdot"], -P["Y_rdot"]],
            [0.0, -P["N_vdot"], P["Izz"] - P["N_rdot"]],
        ]
    )
    rhs = np.array(
        [
            m * v * r + P["X_uu"] * u * abs(u) - P["Y_vdot"] * v * r - P["Y_rdot"] * r * r + thrust,
            -m * u * r
            + P["Y_vv"] * v * abs(v)
            + P["Y_rr"] * r * abs(r)
            + P["Y_ur"] * u * r
            + P["Y_uv"] * u * v
            + P["Y_uudr"] * u * u * rudder,
            P["N_vv"] * v * abs(v)
            + P["N_rr"] * r * abs(r)
            + P["N_ur"] * u * r
            + P["N_uv"] * u * v
            + P["N_uudr"] * u * u * rudder,
        ]
    )
    return np.linalg.solve(lhs, rhs)


def test_the_torpedo_plant_is_prestero_s_with_his_fin_terms(rng):
    p = shoal.parse_scenario(packaged_text("survey-remus100")).vehicle.parameters[0]
    worst = 0.0
    for _ in range(200):
        y = np.zeros(STATE_WIDTH)
        y[6:8] = rng.normal(0, 20, 2)
        y[8] = rng.uniform(-math.pi, math.pi)
        y[9:12] = [rng.uniform(0.3, 2.5), rng.normal(0, 0.3), rng.normal(0, 0.3)]
        y[12] = rng.uniform(-10, 10)  # the lagged thrust is a state
        y[13] = rng.uniform(-0.26, 0.26)  # so is the rudder
        vc = rng.normal(0, 0.3, 2)
        out = np.empty(OUT_WIDTH)
        torpedo_rates(
            y,
            0.0,
            0.0,
            vc[0],
            vc[1],
            0.0,
            0.0,
            p[:MODEL_SIZE],
            p[MODEL_SIZE : 2 * MODEL_SIZE],
            p[2 * MODEL_SIZE :],
            out,
        )
        c, s = math.cos(y[8]), math.sin(y[8])
        bc = np.array([c * vc[0] + s * vc[1], -s * vc[0] + c * vc[1]])
        nu_r = np.array([y[9] - bc[0], y[10] - bc[1], y[11]])
        expected = prestero_rates(nu_r, y[12], y[13])
        # a constant earth current turns in the body frame: nu_c' = -S(r) nu_c
        expected[:2] += [y[11] * bc[1], -y[11] * bc[0]]
        worst = max(worst, np.abs(out[9:12] - expected).max() / (1 + np.abs(expected).max()))
        # position rates: J(psi) nu over ground
        assert out[6:8] == pytest.approx([c * y[9] - s * y[10], s * y[9] + c * y[10]], abs=1e-14)
    assert worst < 1e-12


class NumpyTorpedo(Torpedo):
    """The same arithmetic without the compiled twin (a subclass declares none)."""


def test_the_compiled_twin_flies_as_the_numpy_path():
    sc = shoal.parse_scenario(packaged_text("survey-remus100").replace("600.0", "120.0"))
    cert = shoal.design(sc)
    v = sc.vehicle
    twin = NumpyTorpedo(v.plant, v.controller, v.actuators, current=v.current)
    fast = shoal.simulate(sc, certificate=cert)
    slow = shoal.simulate(replace(sc, vehicle=twin), certificate=cert)
    assert np.abs(fast["position"].values - slow["position"].values).max() < 1e-9
    assert np.abs(fast["rudder_angle"].values - slow["rudder_angle"].values).max() < 1e-9


def test_the_survey_fleet_holds_its_formation_with_its_limits_on():
    sc = shoal.parse_scenario(packaged_text("survey-remus100"))
    cert = shoal.design(sc)
    assert cert.capability.ok, cert.capability.warnings()
    ds = shoal.simulate(sc, certificate=cert)
    t = ds["time"].values
    track = ds["tracking_error"].values
    # no feed-forward of the 0.2 m/s cross current: the hull drifts until the guidance
    # integral takes it up, then tracks within centimetres
    assert 0.5 < track.max() < 3.0
    assert track[t >= 60.0].max() < 0.1
    assert ds["saturated"].values[t >= cert.capability.window_start].sum() == 0
    from shoal.output.metrics import shape_fraction

    shape = shape_fraction(ds, cert.capability.window_start)
    assert shape < 0.01
    # the rudder and thrust the check predicts along the references' path are what the
    # tracker uses once it has settled (the same physics by two routes: inverse dynamics
    # along the ideal path, and the closed loop integrated forwards)
    late = t >= 120.0
    thrust = np.abs(ds["force"].values[late, :, 0]).max()
    assert thrust == pytest.approx(cert.capability.demand("thrust").peak.max(), rel=0.02)


def test_paper_sim1_on_torpedoes_is_refused_for_the_minimum_speed(tmp_path):
    path = tmp_path / "sim1-torpedo.toml"
    path.write_text(
        packaged_text("paper-sim1") + '\n[vehicle]\nmodel = "torpedo"\nparameters = "remus100"\n'
    )
    proc = subprocess.run(
        [sys.executable, "-m", "shoal.cli", "design", str(path), "--json"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    cap = json.loads(proc.stdout)["capability"]
    assert cap["ok"] is False
    assert cap["reasons"][0].startswith("minimum speed during the transient")
    speed = next(d for d in cap["demands"] if d["name"] == "minimum speed")
    # the fleet starts at 0.04 to 0.26 m/s: below the rudder's 0.5 m/s
    assert min(speed["transient_peak"]) < 0.1 and speed["limit"] == 0.5


@pytest.mark.parametrize(
    ("table", "key"),
    [
        ("limits = { rudder = 0.0 }", "vehicle.limits.rudder"),
        ("thrust_lag = -1.0", "vehicle.thrust_lag"),
        ("limits = { sway = 40.0 }", "vehicle.limits.sway"),
        ("limits = { yaw = 10.0 }", "vehicle.limits.yaw"),
        ("heading = { fixed = 0.0 }", "vehicle.heading"),
        ('parameters = "cybership2"', "vehicle.parameters"),
        # issue 21: values that overflowed the tracker or divided by zero (exit 70)
        ("inner_loop = { guidance_gain = 1e308 }", "vehicle.inner_loop.guidance_gain"),
        ("inner_loop = { max_turn_rate = 1e308 }", "vehicle.inner_loop.max_turn_rate"),
        ("uncertainty = { mass = 1e-300 }", "vehicle.uncertainty.mass"),
        ("min_speed = 1e308", "vehicle.min_speed"),
        ("limits = { surge = 1e308 }", "vehicle.limits.surge"),
    ],
)
def test_bad_torpedo_input_is_exit_2_naming_the_key(tmp_path, table, key):
    text = packaged_text("survey-remus100")
    head, tail = text.split('parameters = "remus100"', 1)
    if table.startswith("parameters"):
        body = head + table + tail
    else:
        body = head + 'parameters = "remus100"\n' + table + tail
    path = tmp_path / "bad.toml"
    path.write_text(body)
    proc = subprocess.run(
        [sys.executable, "-m", "shoal.cli", "design", str(path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2, proc.stderr
    assert key in proc.stderr and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) <= 2


def test_the_packaged_remus100_torpedo_cites_its_numbers():
    remus = TORPEDOES["remus100"]
    assert (remus.rudder_force, remus.rudder_moment) == (P["Y_uudr"], P["N_uudr"])
    # full thrust drives the packaged hull at the published 2.5 m/s top speed: its surge
    # damping balances the thrust there (the hull's own coefficients, as the kernel packs them)
    from shoal.vehicles.hulls import hull

    d11 = dict(
        zip(
            ("c0", "cu", "cv", "cr", "cuu", "cu_signed"),
            hull("remus100").damping_coefficients()[0],
            strict=True,
        )
    )
    speed = np.roots([d11["cu"] + d11["cuu"], d11["c0"], -remus.thrust_max]).real.max()
    assert speed == pytest.approx(2.5, abs=1e-9)
    assert len(remus.sources) >= 4


def test_a_torpedo_given_by_numbers_flies_as_the_packaged_one():
    import tomllib

    from shoal.scenario.load import build_scenario
    from shoal.vehicles.hulls import hull

    remus = hull("remus100")
    masses = np.add(remus.rigid_mass, remus.added_mass)
    table = dict(zip(("m11", "m22", "m33", "m23"), masses.tolist(), strict=True))
    table |= {e: dict(t) for e, t in remus.damping.items()}
    table |= {"rudder_force": 9.64, "rudder_moment": -6.15, "length": 1.33}
    data = tomllib.loads(packaged_text("survey-remus100"))
    data["simulation"]["duration"] = 60.0
    packaged = shoal.simulate(build_scenario(data))
    data["vehicle"] = {
        "model": "torpedo",
        "parameters": table,
        "thrust_lag": 1.0,
        "limits": {
            "surge": 10.125,
            "rudder": math.radians(15.0),
            "rudder_rate": math.radians(30.0),
        },
    }
    inline = shoal.simulate(build_scenario(data))
    assert np.abs(inline["position"].values - packaged["position"].values).max() < 1e-12
    # without the packaged actuators, the limits must be given
    del data["vehicle"]["limits"]["rudder"]
    with pytest.raises(shoal.ScenarioError, match=r"vehicle\.limits\.rudder"):
        build_scenario(data)


def test_a_batch_of_torpedo_runs_each_in_its_own_current_equals_separate_runs():
    import tomllib

    from shoal.scenario.load import build_scenario
    from shoal.sim import Fleet, run

    runs = []
    for speed in (0.1, 0.4):
        data = tomllib.loads(packaged_text("survey-remus100"))
        data["simulation"]["duration"] = 40.0
        data["environment"]["current"]["speed"] = speed
        runs.append(build_scenario(data))
    sc = runs[0]
    cert = shoal.design(sc)
    steps = {"duration": 40.0, "dt": 0.05, "output_dt": 0.5}
    pair = Fleet(
        sc.topology,
        cert.K1,
        cert.K2,
        np.stack([sc.initial_position] * 2),
        np.stack([sc.initial_velocity] * 2),
        vehicle=[r.vehicle for r in runs],
    )
    both = run(pair, sc.formation, **steps)
    for b, r in enumerate(runs):
        alone = run(sc.fleet(cert.K1, cert.K2, r.vehicle), sc.formation, **steps)
        assert np.abs(both.position[:, b] - alone.position).max() < 1e-9
    # the two currents do differ: the runs part
    assert np.abs(both.position[:, 0] - both.position[:, 1]).max() > 0.1
