import json
import subprocess
import sys

import numpy as np
import pytest

import shoal
from conftest import engine_args, swap
from shoal.output import metrics
from shoal.scenario.load import packaged_text
from shoal.sim import run
from shoal.vehicles.auv3dof import AUV3DOF, Current, GaussMarkov, ssa
from shoal.vehicles.hulls import HULLS, hull

REMUS = hull("remus100")


def setup(name):
    sc, cert, args = engine_args(name, 60.0)
    return sc, cert, {**args, "dt": 0.01, "output_dt": 0.05}


def shape_error(sc, cert, r):
    """E(t) over positions with the run's own u1~-weighted centre (the shape, wherever it is)."""
    f = sc.formation.evaluate(r.times)
    ex = r.position - f.position
    cx = np.einsum("j,tjk->tk", cert.left_vector, ex)
    return np.linalg.norm(ex - cx[:, None], axis=-1).max(axis=-1)


@pytest.fixture(scope="module")
def ideal():
    return {name: run(**setup(name)[2]) for name in ("paper-sim1", "paper-sim2", "paper-sim3")}


@pytest.mark.parametrize("name", ["paper-sim1", "paper-sim2", "paper-sim3"])
def test_inner_loop_linearises_exactly(ideal, name):
    _, _, args = setup(name)
    auv = run(**swap(args, vehicle=AUV3DOF(REMUS, REMUS)))
    assert not auv.partial
    assert np.abs(auv.position - ideal[name].position).max() < 1e-6
    assert np.abs(auv.velocity - ideal[name].velocity).max() < 1e-6


@pytest.mark.parametrize("name", ["paper-sim1", "paper-sim2", "paper-sim3"])
def test_current_feedforward_restores_exactness(ideal, name):
    _, _, args = setup(name)
    current = Current(0.3, np.radians(45.0))
    auv = run(**swap(args, vehicle=AUV3DOF(REMUS, REMUS, current=current, feedforward=True)))
    assert np.abs(auv.position - ideal[name].position).max() < 1e-6


def test_current_without_feedforward_leaves_a_bounded_steady_error(ideal):
    sc, cert, args = setup("paper-sim1")
    auv = run(**swap(args, vehicle=AUV3DOF(REMUS, REMUS, current=Current(0.3, np.radians(45.0)))))
    late = auv.times >= 40.0
    e = shape_error(sc, cert, auv)[late]
    gap = np.abs(auv.position - ideal["paper-sim1"].position).max()
    assert 0.1 < e.max() < 1.0  # measured 0.56 m: the current is felt, and it is bounded
    assert 0.3 < gap < 2.0  # measured 0.89 m from the ideal fleet


@pytest.mark.parametrize(("name", "bound"), [("cybership2", 0.15), ("diag185", 0.25)])
def test_plant_uncertainty_still_converges_on_paper_sim1(name, bound):
    sc, cert, args = setup("paper-sim1")
    nominal = hull(name)
    auv = run(**swap(args, vehicle=AUV3DOF(nominal.scaled(mass=1.1, damping=0.8), nominal)))
    assert not auv.partial
    e = shape_error(sc, cert, auv)
    assert e[auv.times >= 50.0].max() < bound  # measured 0.108 (cybership2), 0.179 (diag185)
    # a steady residual, not a slow divergence: the last 10 s are no worse than [30, 40]
    assert e[auv.times >= 50.0].max() < 1.2 * e[(auv.times >= 30.0) & (auv.times < 40.0)].max()


def test_saturation_is_flagged_exactly_where_tau_sits_at_its_limit():
    sc = shoal.parse_scenario(
        packaged_text("paper-sim1")
        + '\n[vehicle]\nmodel = "auv3dof"\nparameters = "remus100"\nlimits = { surge = 40.0, sway = 40.0, yaw = 10.0 }\n'
    )
    ds = shoal.simulate(sc)
    force = ds["force"].values
    sat = ds["saturated"].values.astype(bool)
    limits = np.array([40.0, 40.0, 10.0])
    assert np.all(np.abs(force) <= limits + 1e-12)
    assert sat.any() and not sat.all()
    assert np.allclose(np.abs(force[sat]), np.broadcast_to(limits, force.shape)[sat])
    assert np.all(np.abs(force[~sat]) <= np.broadcast_to(limits, force.shape)[~sat])
    summary = metrics.summary(ds)
    assert summary["saturation_time"]["sway"] > 10.0 and summary["energy"] > 0


def test_capability_flags_paper_sim3_and_passes_the_survey(tmp_path):
    demands = {}
    for name, ok in (("survey-remus100", True), ("paper-sim3", False)):
        text = packaged_text(name).split("[vehicle]")[0].split("[environment]")[0]
        path = tmp_path / f"{name}.toml"
        path.write_text(
            text
            + '\n[vehicle]\nmodel = "auv3dof"\nparameters = "remus100"\n'
            + (
                "[simulation]\nduration = 600.0\ndt = 0.05\noutput_dt = 0.5\n"
                if "survey" in name
                else ""
            )
        )
        proc = subprocess.run(
            [sys.executable, "-m", "shoal.cli", "design", str(path), "--json"],
            capture_output=True,
            text=True,
            timeout=120,
        )
        cap = json.loads(proc.stdout)["capability"]
        assert cap["ok"] is ok, cap["reasons"]
        demands[name] = {d["name"]: d for d in cap["demands"]}
        assert demands[name]["speed"]["limit"] == pytest.approx(2.6)
        assert len(demands[name]["speed"]["peak"]) == 5
    # paper-sim3 asks for omega r = 5 m/s plus the centre's motion; the survey for 1.5 m/s
    # plus the breathing of the line (0.19 m/s across at most)
    assert max(demands["paper-sim3"]["speed"]["peak"]) > 5.0
    assert max(demands["survey-remus100"]["speed"]["peak"]) == pytest.approx(
        np.hypot(1.5, 30 * 0.3 * 0.0209), rel=2e-3
    )


def test_dataset_has_the_vehicle_variables():
    sc = shoal.parse_scenario(
        packaged_text("paper-sim1") + '\n[vehicle]\nmodel = "auv3dof"\nparameters = "cybership2"\n'
    )
    ds = shoal.simulate(sc)
    assert ds["heading"].dims == ("time", "agent")
    assert ds["force"].dims == ("time", "agent", "dof") and list(ds["dof"].values) == [
        "surge",
        "sway",
        "yaw",
    ]
    assert ds["commanded_acceleration"].dims == ("time", "agent", "axis")
    assert np.allclose(ds["commanded_acceleration"].values, ds["control"].values)
    # nominal: the fleet is the ideal fleet
    assert np.abs(ds["position"].values - ds["ideal_position"].values).max() < 1e-6
    # course heading: the nose follows the earth velocity (it lags for about a second after
    # each curvature flip of the figure-eight, so the mean is what is tight)
    late = ds["time"].values >= 40.0
    vel = ds["velocity"].values[late]
    course = np.arctan2(vel[..., 1], vel[..., 0])
    miss = np.abs(ssa(ds["heading"].values[late] - course))
    assert miss.mean() < 0.02 and miss.max() < 0.5


def test_gauss_markov_current_is_seeded_and_clipped():
    gm = GaussMarkov(mu=0.01, sigma=0.05, seed=4, low=0.1, high=0.5)
    a = Current(0.3, 0.5, gm, horizon=100.0)
    b = Current(0.3, 0.5, gm, horizon=100.0)
    t = np.linspace(0, 100, 1001)
    assert np.array_equal(a.speed_at(t), b.speed_at(t))
    assert a.speed_at(t).min() >= 0.1 and a.speed_at(t).max() <= 0.5 and a.speed_at(t).std() > 0.01
    # the piecewise-constant rate integrates back to the speed
    rate = a.acceleration(t[:-1] + 1e-9)
    rebuilt = a.velocity(0.0) + np.concatenate([[[0, 0]], np.cumsum(rate * 0.1, axis=0)])
    assert np.allclose(rebuilt, a.velocity(t), atol=1e-9)


def test_packaged_hulls_match_published_totals():
    r = hull("remus100").mass_matrix
    assert np.allclose([r[0, 0], r[1, 1], r[2, 2], r[1, 2]], [31.41, 65.98, 8.33, -1.93])
    c = hull("cybership2").mass_matrix
    assert np.allclose([c[0, 0], c[1, 1], c[2, 2], c[1, 2]], [25.8, 33.8, 2.76, 1.0948])
    assert set(HULLS) == {"remus100", "cybership2", "diag185"}


VEHICLE = '\n[vehicle]\nmodel = "auv3dof"\n'
BAD_VEHICLE = [
    (VEHICLE + 'parameters = "remus200"\n', "vehicle.parameters: unknown parameter set"),
    (
        VEHICLE + "parameters = { m11 = -5.0, m22 = 10.0, m33 = 2.0 }\n",
        "vehicle.parameters.m11: mass must be > 0",
    ),
    (
        VEHICLE + "parameters = { m11 = 5.0, m22 = 1.0, m33 = 1.0, m23 = 3.0 }\n",
        "vehicle.parameters.m23: M is not positive definite",
    ),
    (
        VEHICLE + "parameters = { m11 = 5.0, m22 = 1.0 }\n",
        "vehicle.parameters.m33: required key is missing",
    ),
    (
        VEHICLE + 'parameters = "remus100"\nlimits = { surge = 0.0, sway = 1.0, yaw = 1.0 }\n',
        "vehicle.limits.surge",
    ),
    (
        VEHICLE + 'parameters = "remus100"\nlimits = { surge = 1.0, sway = 1.0 }\n',
        "vehicle.limits.yaw: required key is missing",
    ),
    (
        VEHICLE + 'parameters = "remus100"\nuncertainty = { mass = -1.0 }\n',
        "vehicle.uncertainty.mass",
    ),
    (
        VEHICLE + 'parameters = "remus100"\ninitial_heading = [0.0]\n',
        "vehicle.initial_heading: expected 5 headings",
    ),
    (VEHICLE + 'parameters = "remus100"\nheading = "north"\n', "vehicle.heading"),
    (VEHICLE + 'parameters = "remus100"\ncolour = "yellow"\n', "vehicle.colour: unknown key"),
    (VEHICLE, "vehicle.parameters: required for model"),
    ('\n[vehicle]\nmodel = "hovercraft"\n', "vehicle.model"),
    (
        "\n[environment]\ncurrent = { speed = 0.3, direction = 45.0 }\n",
        "environment.current: acts on the hull",
    ),
    (
        VEHICLE
        + 'parameters = "remus100"\n[environment]\ncurrent = { speed = -0.3, direction = 45.0 }\n',
        "environment.current.speed",
    ),
    (
        VEHICLE + 'parameters = "remus100"\n[environment]\ncurrent = { direction = 45.0 }\n',
        "environment.current.speed: required key is missing",
    ),
    (
        VEHICLE + 'parameters = "remus100"\n[environment]\ncurrent_feedforward = true\n',
        "environment.current_feedforward: needs environment.current",
    ),
    # issue 21: limits of 1e308 crashed a figure; a plant scaled by 1e-300 divided by zero
    (
        VEHICLE + 'parameters = "remus100"\nlimits = { surge = 1e308, sway = 1.0, yaw = 1.0 }\n',
        "vehicle.limits.surge: input should be less than or equal to 1000000000",
    ),
    (
        VEHICLE + 'parameters = "remus100"\nuncertainty = { damping = 1e-300 }\n',
        "vehicle.uncertainty.damping",
    ),
    (
        VEHICLE + 'parameters = "remus100"\ninner_loop = { heading_damping = 1e308 }\n',
        "vehicle.inner_loop.heading_damping",
    ),
]


@pytest.mark.parametrize(("extra", "where"), BAD_VEHICLE, ids=[w for _, w in BAD_VEHICLE])
def test_bad_vehicle_or_environment_input_names_the_key(extra, where):
    with pytest.raises(shoal.ScenarioError) as info:
        shoal.parse_scenario(packaged_text("paper-sim1") + extra)
    assert where in str(info.value)


@pytest.mark.parametrize(
    ("extra", "where"), BAD_VEHICLE[:6:2], ids=[w for _, w in BAD_VEHICLE[:6:2]]
)
def test_cli_bad_vehicle_input_exit_2(tmp_path, extra, where):
    path = tmp_path / "bad.toml"
    path.write_text(packaged_text("paper-sim1") + extra)
    proc = subprocess.run(
        [sys.executable, "-m", "shoal.cli", "design", str(path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert (
        proc.returncode == 2
        and where in " ".join(proc.stderr.split())
        and "Traceback" not in proc.stderr
    )
