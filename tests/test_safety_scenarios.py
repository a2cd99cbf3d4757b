"""[safety] from a scenario file to the result: the paper's runs kept apart, the real CLI
(design, simulate, NetCDF read back), refusals, deadlocks and bad input."""

import json
import subprocess
import sys

import numpy as np
import pytest

import shoal
from shoal.output.io import read_result
from shoal.output.metrics import formation_verdict
from shoal.output.safety_summary import closest_per_time, safety_summary
from shoal.scenario.load import packaged_text

SHOAL = [sys.executable, "-m", "shoal.cli"]


def cli(*args):
    return subprocess.run([*SHOAL, *map(str, args)], capture_output=True, text=True, timeout=300)


def with_safety(tmp_path, name, table, text=None):
    path = tmp_path / f"{name}-safe.toml"
    path.write_text((packaged_text(name) if text is None else text) + "\n[safety]\n" + table)
    return path


@pytest.mark.parametrize("name", ["paper-sim2", "paper-sim3"])
def test_paper_runs_keep_a_distance_below_their_closest_start(tmp_path, name):
    # both start with their closest pair 0.29 m apart; unfiltered, sim2 comes to 0.03 m
    sc = shoal.load_scenario(
        with_safety(tmp_path, name, "distance = 0.25\nacceleration_limit = 2.0\n")
    )
    cert = shoal.design(sc)
    assert cert.ok and cert.safety.guaranteed
    ds = shoal.simulate(sc, certificate=cert)
    least, _ = closest_per_time(ds["position"].values)
    assert least.min() >= 0.25 * (1 - 1e-6)
    verdict = formation_verdict(ds)
    assert verdict["held"] and verdict["shape_fraction"] < 1e-6  # the shape is reached
    block = safety_summary(ds, verdict["held"])
    assert block["violations"] == 0 and block["infeasible_steps"] == 0
    assert block["clear_time"] == 0.0 and block["deadlock"] is None


@pytest.mark.parametrize("name", ["paper-sim2", "paper-sim3"])
def test_a_start_inside_the_distance_clears_within_seconds_and_stays_clear(tmp_path, name):
    sc = shoal.load_scenario(
        with_safety(tmp_path, name, "distance = 1.0\nacceleration_limit = 2.0\n")
    )
    ds = shoal.simulate(sc)
    least, _ = closest_per_time(ds["position"].values)
    assert least[0] < 1.0  # inside at the start
    block = safety_summary(ds, True)
    assert block["clear_time"] is not None and block["clear_time"] < 2.0  # measured 0.9 s, 0.15 s
    t = ds["time"].values
    assert least[t >= block["clear_time"]].min() >= 1.0 * (1 - 1e-6)
    assert block["violations"] == 0


def test_cli_design_and_simulate_with_safety(tmp_path):
    path = with_safety(tmp_path, "paper-sim2", "distance = 0.25\nacceleration_limit = 2.0\n")
    design = cli("design", path, "--json")
    assert design.returncode == 0, design.stderr
    block = json.loads(design.stdout)["safety"]
    assert block["guaranteed"] is True and block["distance"] == 0.25
    assert block["formation_clearance"] > 0.25 and len(block["formation_clearance_pair"]) == 2
    assert block["assumptions"] and block["sensing"] == "range"
    table = cli("design", path)
    assert table.returncode == 0 and "guaranteed" in table.stdout and "clearance" in table.stdout
    out = tmp_path / "run"
    proc = cli("simulate", path, "-o", out)
    assert proc.returncode == 0, proc.stderr
    ds = read_result(out / "result.nc")
    assert ds["safety_active"].dims == ("time", "agent")
    assert ds["safety_correction"].dims == ("time", "agent", "axis")
    summary = json.loads((out / "summary.json").read_text())["safety"]
    least, _ = closest_per_time(ds["position"].values)
    assert summary["min_distance"] == pytest.approx(least.min(), abs=1e-12)
    assert summary["violations"] == 0 and 0 < summary["active_fraction"] < 0.1
    # where the filter acted its correction is non-zero, elsewhere exactly zero
    active = ds["safety_active"].values
    correction = np.abs(ds["safety_correction"].values).max(axis=-1)
    assert np.all(correction[~active] == 0.0) and np.all(correction[active] > 0.0)


def test_the_packaged_runs_have_no_safety_block():
    # opt-in: a scenario without [safety] designs and simulates as it did
    cert = shoal.design(shoal.load_scenario("paper-sim1"))
    assert cert.safety is None and "safety" not in cert.to_dict()


def test_a_formation_closer_than_the_distance_is_refused(tmp_path):
    # paper-sim1's formation brings two offsets within its clearance: ask for more
    sc = shoal.load_scenario("paper-sim1")
    from shoal.certify.clearance import formation_clearance

    c = formation_clearance(sc.formation, sc.simulation.duration)
    path = with_safety(
        tmp_path, "paper-sim1", f"distance = {1.01 * c.distance}\nacceleration_limit = 2.0\n"
    )
    proc = cli("design", path)
    assert proc.returncode == 1
    assert f"vehicles {c.pair[0] + 1} and {c.pair[1] + 1}" in proc.stdout + proc.stderr
    assert "unsafe formation" in proc.stdout + proc.stderr


def test_clearance_equals_a_dense_brute_force():
    # the grid-and-refine clearance against every pair at 20,001 times
    sc = shoal.load_scenario("paper-sim3")
    from shoal.certify.clearance import formation_clearance

    c = formation_clearance(sc.formation, sc.simulation.duration)
    t = np.linspace(0, sc.simulation.duration, 20001)
    m = sc.formation.evaluate(t).position
    iu = np.triu_indices(m.shape[1], 1)
    d = np.linalg.norm(m[:, iu[0]] - m[:, iu[1]], axis=-1)
    assert c.distance <= d.min() + 1e-12
    assert c.distance == pytest.approx(d.min(), abs=1e-6)
    p = sc.formation.evaluate(np.array([c.time])).position[0]
    assert np.linalg.norm(p[c.pair[0]] - p[c.pair[1]]) == pytest.approx(c.distance, abs=1e-12)


SWAP = """name = "swap"
dimension = 2
[topology]
kind = "complete"
agents = 2
[formation]
position = ["5*(3 - 2*i)", "0"]
[gains]
K1 = [-0.5, -1.0]
[initial]
position = [[-5.0, 0.0], [5.0, 0.0]]
velocity = [[0.0, 0.0], [0.0, 0.0]]
[simulation]
duration = 40.0
dt = 0.01
output_dt = 0.1
"""


def test_a_symmetric_swap_deadlocks_and_simulate_says_so(tmp_path):
    # two vehicles asked to swap places along one line meet head-on and the filter holds
    # them apart for good: reported with the vehicles and the time, exit 1
    path = with_safety(tmp_path, "swap", "distance = 1.0\nacceleration_limit = 1.0\n", SWAP)
    out = tmp_path / "run"
    proc = cli("simulate", path, "-o", out)
    assert proc.returncode == 1
    assert "deadlock" in proc.stderr and "vehicles 1, 2" in proc.stderr
    summary = json.loads((out / "summary.json").read_text())["safety"]
    assert summary["deadlock"]["vehicles"] == [1, 2]
    assert 0 < summary["deadlock"]["since"] < 30.0
    assert summary["violations"] == 0 and summary["min_distance"] >= 1.0 * (1 - 1e-6)


@pytest.mark.parametrize(
    ("table", "key"),
    [
        ("distance = -1.0\nacceleration_limit = 1.0\n", "safety.distance"),
        ("distance = 1.0\n", "safety.acceleration_limit"),
        ('distance = 1.0\nacceleration_limit = 1.0\nsensing = "sonar"\n', "safety.sensing"),
        ("distance = 1.0\nacceleration_limit = 1.0\nsensing_range = 0.5\n", "safety.sensing_range"),
        ("distance = 1.0\nacceleration_limit = 1.0\nrange = 5.0\n", "safety.range"),
    ],
)
def test_bad_safety_tables_are_one_line_errors(tmp_path, table, key):
    proc = cli("design", with_safety(tmp_path, "paper-sim1", table))
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and key in lines[0], proc.stderr


def survey(tmp_path, duration, table, replace=()):
    text = packaged_text("survey-remus100").replace("duration = 600.0", f"duration = {duration}")
    for old, new in replace:
        assert old in text
        text = text.replace(old, new)
    return with_safety(tmp_path, "survey-remus100", table, text)


def test_remus_survey_references_keep_the_margin_and_hulls_the_distance(tmp_path):
    # the line abreast narrows to 10.5 m at t = 225 s; 7.5 m between hulls is 10.16 m between
    # references (twice the 1.33 m tracking bound on top), which the formation itself keeps
    sc = shoal.load_scenario(survey(tmp_path, 240.0, "distance = 7.5\n"))
    cert = shoal.design(sc)
    plan = cert.safety
    assert plan.guaranteed and plan.margin == pytest.approx(2 * 1.33)
    assert plan.clearance.distance == pytest.approx(10.5, abs=0.05)
    assert 200 < plan.clearance.time < 250
    ds = shoal.simulate(sc, certificate=cert)
    hulls, _ = closest_per_time(ds["position"].values)
    references, _ = closest_per_time(ds["reference_position"].values)
    assert references.min() >= plan.safety.distance and hulls.min() >= 7.5
    block = safety_summary(ds, True)
    assert block["tracking_bound_held"] and block["max_tracking_error"] < 1.33
    assert block["violations"] == 0


def test_a_hull_that_strays_past_its_margin_is_reported(tmp_path):
    # vehicle 3 thrown towards vehicle 2 at the start: its reference turns at once, the hull
    # lags 4 m behind it, past the 1.33 m the margin assumed; simulate warns
    out = tmp_path / "run"
    path = survey(
        tmp_path,
        60.0,
        "distance = 3.0\n",
        [
            ("[0.0, 0.0], [0.0, 15.0]", "[0.0, -8.0], [0.0, 15.0]"),
            ("[1.5, 0.0], [1.5, 0.094]", "[1.5, -0.5], [1.5, 0.094]"),
        ],
    )
    proc = cli("simulate", path, "-o", out)
    assert "strayed" in proc.stderr and "guarantee does not hold" in proc.stderr
    block = json.loads((out / "summary.json").read_text())["safety"]
    assert not block["tracking_bound_held"] and block["max_tracking_error"] > 1.33
    assert block["reference_min_distance"] >= 5.66 * (1 - 1e-6)


FLYBY = """name = "flyby"
dimension = 2
[topology]
kind = "complete"
agents = 2
[formation]
parameters = { s = [1.0, -1.0] }
position = ["s*(10 - 3*t)", "0.6*s"]
[gains]
K1 = [-0.5, -1.0]
[initial]
position = [[10.0, 0.6], [-10.0, -0.6]]
velocity = [[-3.0, 0.0], [3.0, 0.0]]
[simulation]
duration = 8.0
dt = 0.01
"""


def test_a_formation_that_closes_faster_than_it_could_stop_is_refused(tmp_path):
    # two offsets fly past 1.2 m apart at 6 m/s: never closer than D = 1 m, yet long before
    # the pass they close faster than 2 m/s^2 of braking could stop them: h < 0
    path = with_safety(tmp_path, "flyby", "distance = 1.0\nacceleration_limit = 1.0\n", FLYBY)
    cert = shoal.design(shoal.load_scenario(path))
    assert cert.safety.clearance.distance == pytest.approx(1.2, abs=1e-6)
    assert cert.safety.slack.slack < 0 and not cert.ok
    assert any("crosses the barrier" in line for line in cert.failures)


def test_barrier_slack_equals_finite_differences_of_h_along_the_formation():
    # half of gain h^3 + dh/dt at the formation, dh/dt by central differences of h(t)
    from shoal.certify.barrier import barrier_value
    from shoal.certify.clearance import formation_barrier_slack

    sc = shoal.load_scenario("paper-sim3")
    slack = formation_barrier_slack(sc.formation, sc.simulation.duration, 0.3, 4.0, 1.0, 1e3)
    i, j = slack.pair

    def h(t):
        f = sc.formation.evaluate(np.array([t]))
        dp = f.position[0, i] - f.position[0, j]
        dv = f.velocity[0, i] - f.velocity[0, j]
        d = np.linalg.norm(dp)
        return barrier_value(d, dp @ dv / d, 0.3, 4.0)

    step = 1e-5
    rate = (h(slack.time + step) - h(slack.time - step)) / (2 * step)
    assert slack.slack == pytest.approx(0.5 * (h(slack.time) ** 3 + rate), rel=1e-6)


def test_the_capability_check_flies_the_filtered_fleet(tmp_path):
    # with [safety] the hulls are asked the references' filtered accelerations: the design's
    # ideal path is the filtered double-integrator fleet, which differs where the filter acts
    from shoal.sim import run

    table = "distance = 3.0\n"
    path = survey(
        tmp_path,
        60.0,
        table,
        [
            ("[0.0, 0.0], [0.0, 15.0]", "[0.0, -8.0], [0.0, 15.0]"),
            ("[1.5, 0.0], [1.5, 0.094]", "[1.5, -0.5], [1.5, 0.094]"),
        ],
    )
    sc = shoal.load_scenario(path)
    cert = shoal.design(sc)
    from shoal.vehicles import IDEAL_VEHICLE

    s = sc.simulation
    kwargs = {"duration": s.duration, "dt": s.dt, "output_dt": s.output_dt}
    plain = run(sc.fleet(cert.K1, cert.K2, IDEAL_VEHICLE), sc.formation, **kwargs)
    filtered = run(
        sc.fleet(cert.K1, cert.K2, IDEAL_VEHICLE), sc.formation, safety=cert.safety.safety, **kwargs
    )
    path_acc = cert.ideal_path.acceleration
    assert path_acc.shape == filtered.control.shape
    assert np.array_equal(path_acc, filtered.control)
    assert not np.array_equal(path_acc, plain.control)


def test_the_trajectory_figure_marks_where_the_filter_acted(tmp_path):
    from shoal.output.plots import trajectories

    sc = shoal.load_scenario(
        with_safety(tmp_path, "paper-sim2", "distance = 1.0\nacceleration_limit = 2.0\n")
    )
    ds = shoal.simulate(sc)
    fig = trajectories(ds)
    marks = [line for line in fig.axes[0].lines if line.get_label() == "safety filter acted"]
    assert len(marks) == 1
    east, north = marks[0].get_data()
    active = ds["safety_active"].values
    assert len(east) == min(int(active.sum()), 2000)
    t, k = np.nonzero(active)
    position = ds["position"].values
    drawn = set(zip(np.round(east, 9), np.round(north, 9), strict=True))
    acted = set(zip(np.round(position[t, k, 1], 9), np.round(position[t, k, 0], 9), strict=True))
    assert drawn <= acted


def test_make_scenario_takes_a_safety_table():
    from shoal.errors import ScenarioError

    sc = shoal.load_scenario("paper-sim2")
    args = (sc.name, sc.topology, sc.formation, sc.initial_position, sc.initial_velocity)
    made = shoal.make_scenario(*args, safety={"distance": 0.25, "acceleration_limit": 2.0})
    cert = shoal.design(made)
    assert cert.safety.safety.distance == 0.25 and cert.safety.guaranteed
    with pytest.raises(ScenarioError, match=r"safety\.distance"):
        shoal.make_scenario(*args, safety={"distance": 0.0, "acceleration_limit": 2.0})


@pytest.mark.parametrize("n_agents", [3, 8, 20, 32])
def test_pairwise_clearance_and_slack_equal_the_kd_tree_search(monkeypatch, n_agents):
    # small fleets are searched pair by pair (compiled); the k-d tree per time, which larger
    # fleets use, is the independent route: random offsets spinning and breathing at their
    # own rates, same closest pair, time and distance, same least slack
    from shoal.certify import clearance
    from shoal.formation.callable_formation import CallableFormation

    rng = np.random.default_rng(n_agents)
    centre, spin, breath = rng.normal(0, 5, (n_agents, 2)), rng.normal(0, 0.3, n_agents), 0.2

    def moving(t):
        # offsets rotating at their own rates, the whole pattern breathing; both paths read
        # the same velocities and accelerations, so they need only be the motion's own
        angle = spin[None, :] * t[:, None]
        c, s = np.cos(angle), np.sin(angle)
        scale = (1.0 + breath * np.sin(0.5 * t))[:, None, None]
        turned = np.stack(
            [c * centre[:, 0] - s * centre[:, 1], s * centre[:, 0] + c * centre[:, 1]], -1
        )
        ahead = np.stack([-turned[..., 1], turned[..., 0]], -1) * spin[None, :, None]
        rate = (0.5 * breath * np.cos(0.5 * t))[:, None, None]
        return (
            scale * turned,
            scale * ahead + rate * turned,
            -scale * spin[None, :, None] ** 2 * turned,
        )

    formation = CallableFormation(moving, n_agents, 2)
    pairwise = clearance.formation_clearance(formation, 30.0)
    slack_pairwise = clearance.formation_barrier_slack(formation, 30.0, 0.5, 4.0, 1.0, 6.0)
    monkeypatch.setattr(clearance, "PAIRWISE_AGENTS", 0)
    tree = clearance.formation_clearance(formation, 30.0)
    slack_tree = clearance.formation_barrier_slack(formation, 30.0, 0.5, 4.0, 1.0, 6.0)
    assert pairwise.pair == tree.pair and pairwise.time == pytest.approx(tree.time, abs=1e-9)
    assert pairwise.distance == pytest.approx(tree.distance, rel=1e-13)
    assert slack_pairwise.pair == slack_tree.pair and slack_pairwise.time == slack_tree.time
    assert slack_pairwise.slack == pytest.approx(slack_tree.slack, rel=1e-13)
    assert np.isfinite(slack_tree.slack)  # some pair came within the 6 m reach
