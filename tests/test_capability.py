"""The capability check's inverse dynamics, the simulate verdict and design to the envelope."""

import json
import subprocess
import sys
import tomllib

import numpy as np
import pytest

import shoal
from shoal.scenario.load import build_scenario, packaged_text
from shoal.toml_text import dumps
from shoal.vehicles.capability import heading_response


def _cli(*args, timeout=300):
    return subprocess.run(
        [sys.executable, "-m", "shoal.cli", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def test_inverse_dynamics_along_the_ideal_path_is_what_the_inner_loop_applies():
    # two routes to the same forces: the check's inverse dynamics along the ideal fleet's
    # path (with the heading loop's own lag), and the computed-torque loop integrated
    # forwards (which, nominal, flies the ideal fleet exactly)
    data = tomllib.loads(packaged_text("paper-sim1"))
    data["vehicle"] = {"model": "auv3dof", "parameters": "remus100"}
    sc = build_scenario(data)
    cert = shoal.design(sc)
    ds = shoal.simulate(sc, certificate=cert)
    cap = cert.capability
    late = ds["time"].values >= cap.window_start
    force = np.abs(ds["force"].values[late])
    for k, name in enumerate(("surge force", "sway force", "yaw moment")):
        predicted = cap.demand(name).peak
        simulated = force[:, :, k].max(axis=0)
        # both sample every 0.05 s, the check's heading loop by Euler steps with the course
        # linear between samples: at the curvature flips (where the peaks are) they part by
        # up to 1.7 %; taking the heading on the course (no loop lag) was 7.7 % off in sway
        assert predicted == pytest.approx(simulated, rel=0.03), name


def test_the_heading_loop_answers_a_jump_of_the_course_rate_with_a_finite_yaw_acceleration():
    t = np.linspace(0.0, 20.0, 2001)
    rate = np.where(t < 10.0, 0.2, -0.2)[:, None]
    course = np.concatenate(
        [[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(t)[:, None], axis=0)[:, 0]]
    )[:, None]
    _, r, rdot, _ = heading_response(t, course, rate, 2.0, 0.5, 1.0)
    # r' = g_r (r_ref - r): at most g_r times the 0.4 rad/s jump, and r settles on the course rate
    assert np.abs(rdot).max() <= 2.0 * 0.4 + 1e-9
    assert r[np.searchsorted(t, 9.9)] == pytest.approx(0.2, abs=1e-3)
    assert r[-1] == pytest.approx(-0.2, abs=1e-3)


STRONG_CURRENT = """
name = "remus-in-3-m-s"
dimension = 2
[topology]
kind = "cycle"
agents = 4
[formation]
parameters = { d = 10.0, U = 1.0 }
position = ["U*t", "d*(i - 2.5)"]
velocity = ["U", "0"]
[gains]
K1 = [-0.01, -0.2]
[initial]
position = [[0, -15], [0, -5], [0, 5], [0, 15]]
velocity = [[1.0, 0], [1.0, 0], [1.0, 0], [1.0, 0]]
[vehicle]
model = "auv3dof"
parameters = "remus100"
limits = { surge = 40.0, sway = 40.0, yaw = 10.0 }
[environment]
current = { speed = 3.0, direction = 90.0 }
[simulation]
duration = 120.0
dt = 0.01
output_dt = 0.1
"""


def test_simulate_warns_and_exits_1_when_the_fleet_loses_its_formation(tmp_path):
    path = tmp_path / "strong.toml"
    path.write_text(STRONG_CURRENT)
    design = json.loads(_cli("design", path, "--json").stdout)
    assert design["capability"]["ok"] is False
    proc = _cli("simulate", path, "-o", tmp_path / "out")
    assert proc.returncode == 1
    assert "warning: the formation is not where it was designed" in proc.stderr
    assert "warning: saturation dominates" in proc.stderr
    verdict = json.loads((tmp_path / "out" / "summary.json").read_text())["formation"]
    assert verdict["held"] is False and verdict["centre_error"] > 100.0
    # a fleet that holds its formation exits 0 without a warning
    proc = _cli("simulate", "survey-remus100", "-o", tmp_path / "survey")
    assert proc.returncode == 0 and "warning" not in proc.stderr


def test_design_fit_writes_a_slower_scenario_that_the_hulls_fly(tmp_path):
    base = tmp_path / "sim1.toml"
    base.write_text(
        packaged_text("paper-sim1")
        + '\n[vehicle]\nmodel = "auv3dof"\nparameters = "remus100"\n'
        + "limits = { surge = 40.0, sway = 40.0, yaw = 10.0 }\n"
    )
    fitted = tmp_path / "fitted.toml"
    proc = _cli("design", base, "--json", "--fit", fitted)
    fit = json.loads(proc.stdout)["capability"]["fit"]
    assert proc.returncode == 0  # Theorem 1 holds; the hulls are the envelope's business
    assert 2.0 < fit["time_factor"] < 5.0 and fit["over_by"] > 2.0
    text = fitted.read_text()
    assert text.startswith("# paper-sim1, slowed down") and "fitted" in text
    cert = json.loads(_cli("design", fitted, "--json").stdout)
    assert cert["capability"]["ok"] is True
    proc = _cli("simulate", fitted, "-o", tmp_path / "run")
    assert proc.returncode == 0, proc.stderr
    verdict = json.loads((tmp_path / "run" / "summary.json").read_text())["formation"]
    assert verdict["held"] and verdict["saturation_fraction"] == 0.0
    # the slowed fleet flies the original paths: its duration is the factor times 60 s
    assert tomllib.loads(text)["simulation"]["duration"] == pytest.approx(
        60.0 * fit["time_factor"], abs=0.01
    )
    # no overwrite without --force
    proc = _cli("design", base, "--fit", fitted)
    assert proc.returncode == 2 and "--force" in proc.stderr


def test_design_fit_says_when_nothing_fits(tmp_path):
    base = tmp_path / "sim1-torpedo.toml"
    base.write_text(
        packaged_text("paper-sim1") + '\n[vehicle]\nmodel = "torpedo"\nparameters = "remus100"\n'
    )
    proc = _cli("design", base, "--fit", tmp_path / "f.toml")
    assert proc.returncode == 1 and "nothing written" in proc.stderr
    assert not (tmp_path / "f.toml").exists()


def test_toml_text_reads_back_as_written():
    data = {
        "name": 'a "quoted" name\twith tab',
        "dimension": 2,
        "flag": True,
        "formation": {
            "position": ["x*(t/2.5)", "0"],
            "parameters": {"r": 7.0, "w": np.float64(0.2)},
        },
        "vehicle": {"limits": {"surge": 40.0}, "initial_heading": [0.1, -2.5e-9]},
        "environment": {"current": {"speed": 0.3, "direction": 45.0}},
    }
    back = tomllib.loads(dumps(data, header="first line\nsecond"))
    assert back["name"] == data["name"] and back["formation"]["parameters"]["w"] == 0.2
    assert back["vehicle"] == {"limits": {"surge": 40.0}, "initial_heading": [0.1, -2.5e-9]}
    assert back["environment"]["current"] == {"speed": 0.3, "direction": 45.0}


def test_simulate_reuses_the_design_s_ideal_fleet_exactly_when_it_is_the_same_run():
    from shoal.mission import simulation
    from shoal.vehicles import IDEAL_VEHICLE

    data = tomllib.loads(packaged_text("paper-sim1"))
    data["vehicle"] = {"model": "auv3dof", "parameters": "remus100"}
    sc = build_scenario(data)
    cert = shoal.design(sc)
    times = shoal.simulate(sc, certificate=cert)["time"].values
    reused = simulation._ideal_position(sc, cert, None, times)
    assert reused is cert.ideal_path.position  # the capability check's run, not a second one
    fresh = simulation._run(sc, cert, None, IDEAL_VEHICLE).position
    assert np.array_equal(reused, fresh)
    # another integrator is another run
    assert simulation._ideal_position(sc, cert, "adaptive", times) is not cert.ideal_path.position
