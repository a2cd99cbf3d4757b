"""Fleet events: vehicles lost, links cut and restored, from the file to the result files."""

import json
import subprocess
import sys
import warnings

import numpy as np
import pytest

import shoal
from shoal.graph.events import FleetEvents, check_events
from shoal.output.io import read_result
from shoal.scenario.load import packaged_text, parse_scenario
from shoal.sim.engine import run

SHOAL = [sys.executable, "-m", "shoal.cli"]


def cli(*args):
    return subprocess.run([*SHOAL, *map(str, args)], capture_output=True, text=True, timeout=300)


def with_events(*tables: str, name: str = "paper-sim2") -> str:
    return packaged_text(name) + "".join(f"\n[[events]]\n{t}\n" for t in tables)


@pytest.mark.parametrize(
    ("tables", "where", "what"),
    [
        (["time = 5.0\nlose = 9"], "events[0].lose", "not in the fleet (1..5)"),
        (["time = 5.0\ncut = [1, 3]"], "events[0].cut", "no link 1 -> 3"),
        (["time = 60.0\nlose = 2"], "events[0].time", "outside the run"),
        (["time = 5.0\nlose = 2", "time = 9.0\nlose = 2"], "events[1].lose", "already lost"),
        (["time = 5.0\nrestore = [1, 2]"], "events[0].restore", "was not cut"),
        (["time = 5.0\ncut = [1, 2]", "time = 6.0\ncut = [1, 2]"], "events[1].cut", "already cut"),
        (["time = 5.0\nlose = 2\ncut = [1, 2]"], "events[0]", "exactly one of"),
        (["time = 5.0"], "events[0]", "exactly one of"),
        (["time = 5.0\ncut = [1, 2, 3]"], "events[0].cut", "[sender, receiver]"),
        (["time = 5.0\nlose = 2.0"], "events[0].lose", ""),
    ],
)
def test_bad_events_are_one_line_naming_the_event(tmp_path, tables, where, what):
    with pytest.raises(shoal.ScenarioError) as info:
        parse_scenario(with_events(*tables))
    assert str(info.value).startswith(where) and what in str(info.value)
    if what not in ("not in the fleet (1..5)", "exactly one of", "already lost"):
        return  # the CLI's path is the same for every event: three of them go through it
    path = tmp_path / "bad.toml"
    path.write_text(with_events(*tables))
    proc = cli("design", path)
    assert proc.returncode == 2
    assert where in proc.stderr and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) <= 2


def test_losing_every_vehicle_is_refused_and_one_left_is_a_fleet():
    tables = [f"time = {t}.0\nlose = {k}" for t, k in ((5, 1), (6, 2), (7, 3), (8, 4), (9, 5))]
    with pytest.raises(shoal.ScenarioError, match=r"events\[4\]\.lose: would leave no vehicle"):
        parse_scenario(with_events(*tables))
    sc = parse_scenario(with_events(*tables[:4]))  # vehicle 5 alone: trivially a tree
    verdicts = shoal.design(sc).resilience.events
    assert [v.spanning_tree for v in verdicts] == [True, True, True, True]
    assert verdicts[-1].roots == (4,) and verdicts[-1].stable is True


def test_a_loss_on_the_five_cycle_converges_onto_the_new_roots_centre():
    # paper-sim2's K1 = [-0.25, 0] (centre modes +-0.5j, a circling centre) on the 5-cycle
    # (i hears i-1): losing vehicle 3 leaves vehicle 4 hearing nobody, the only root. The
    # root's offset e = x_4 - m_4 then obeys e'' = -0.25 e (it hears nobody), so the centre
    # from t0 is e(t0) cos(w s) + e'(t0) sin(w s) / w, w = 0.5, s = t - t0: the closed form,
    # against the engine's restarted Lemma 5 and against the other vehicles' offsets.
    sc = parse_scenario(with_events("time = 20.0\nlose = 3"))
    ds = shoal.simulate(sc)
    np.testing.assert_array_equal(ds["piece_left_eigenvector"].values[1], [0, 0, 0, 1, 0])
    t = ds["time"].values
    offset = ds["position"].values - ds["formation_position"].values
    speed = ds["velocity"].values - ds["formation_velocity"].values
    at = int(np.searchsorted(t, 20.0))
    s = t[at:] - 20.0
    e0, de0 = offset[at, 3], speed[at, 3]
    closed = (
        e0[None, :] * np.cos(0.5 * s)[:, None] + de0[None, :] * (np.sin(0.5 * s) / 0.5)[:, None]
    )
    # the engine's centre against the closed form: quadrature to 1e-9 m over 40 s
    assert np.abs(ds["center_position"].values[at:] - closed).max() < 1e-9
    # the vehicles left converge onto it (K2 decays the disagreement by 1e-10 in 40 s)
    gap = np.linalg.norm(offset[at:][:, [0, 1, 3, 4]] - closed[:, None, :], axis=-1)
    assert gap[-1].max() < 1e-8 and gap[0].max() > 1e-4
    assert (
        np.isnan(ds["position"].values[at:, 2]).all()
        and np.isfinite(ds["position"].values[:at]).all()
    )
    assert ds["formation_error"].values[-1] < 1e-8  # E(t) over the vehicles left


def test_rk4_and_the_adaptive_integrator_agree_across_events():
    # the compiled rk4 changes the weights between blocks; DOP853 is restarted at the events
    sc = parse_scenario(
        with_events(
            "time = 7.3\nlose = 2", "time = 11.0\ncut = [4, 5]", "time = 15.0\nrestore = [4, 5]"
        )
    )
    cert = shoal.design(sc)
    kwargs = {"duration": 30.0, "dt": 0.01, "output_dt": 0.1, "events": sc.events}
    a = run(sc.fleet(cert.K1, cert.K2), sc.formation, **kwargs)
    b = run(sc.fleet(cert.K1, cert.K2), sc.formation, integrator="adaptive", **kwargs)
    # rk4 at dt = 0.01 against DOP853 at 1e-12: RK4's own error, about 1e-8 m here
    assert np.nanmax(np.abs(a.position - b.position)) < 1e-6
    assert [round(t, 9) for t, _, _ in a.event_states] == [7.3, 11.0, 15.0]
    np.testing.assert_array_equal(np.isnan(a.position), np.isnan(b.position))


def test_a_batch_with_events_equals_its_runs_one_by_one():
    sc = parse_scenario(with_events("time = 5.0\nlose = 1", "time = 8.0\ncut = [3, 4]"))
    cert = shoal.design(sc)
    rng = np.random.default_rng(3)
    p, v = rng.uniform(-5, 5, (3, 5, 2)), rng.uniform(-1, 1, (3, 5, 2))
    kwargs = {"duration": 12.0, "dt": 0.01, "output_dt": 0.1, "events": sc.events}
    fleet = shoal.sim.Fleet(sc.topology, cert.K1, cert.K2, p, v)
    batch = run(fleet, sc.formation, **kwargs)
    for k in range(3):
        one = run(
            shoal.sim.Fleet(sc.topology, cert.K1, cert.K2, p[k], v[k]), sc.formation, **kwargs
        )
        np.testing.assert_array_equal(batch.position[:, k], one.position)
        assert batch.event_states[1][1][k].tolist() == one.event_states[1][1].tolist()


def test_a_cut_and_restored_link_on_the_cycle_keeps_it_certified(tmp_path):
    # cutting 1 -> 2 opens the 5-cycle into a path rooted at 2: a spanning tree throughout
    path = tmp_path / "cut.toml"
    path.write_text(with_events("time = 10.0\ncut = [1, 2]", "time = 20.0\nrestore = [1, 2]"))
    proc = cli("design", path, "--json")
    assert proc.returncode == 0, proc.stderr
    events = json.loads(proc.stdout)["resilience"]["events"]
    assert [(e["spanning_tree"], e["stable"], e["roots"]) for e in events] == [
        (True, True, [2]),
        (True, True, [1, 2, 3, 4, 5]),
    ]
    assert events[0]["centre_weights"] == [0, 1, 0, 0, 0]
    out = tmp_path / "run"
    proc = cli("simulate", path, "-o", out)
    assert proc.returncode == 0, proc.stderr
    ds = read_result(out / "result.nc")  # the NetCDF file read back
    t = ds["time"].values
    live = ds["edge_live"].values.astype(bool)
    cut = (ds["edge_sender"].values == 1) & (ds["edge_receiver"].values == 2)
    during = (t >= 10.0) & (t < 20.0)
    assert not live[during][:, cut].any() and live[~during][:, cut].all()
    assert live[:, ~cut].all()
    assert ds["formation_error"].values[-1] < 1e-6
    assert "link 1 -> 2 cut at t = 10 s" in ds.attrs["events"]


def test_a_star_that_loses_its_leader_fails_design_and_simulate(tmp_path):
    text = """name = "star-loss"
[topology]
kind = "star"
agents = 4
[formation]
parameters = { r = 5.0 }
position = ["r*cos(2*pi*(i-1)/N)", "r*sin(2*pi*(i-1)/N)"]
[initial]
random = { seed = 1 }
[simulation]
duration = 20.0
[[events]]
time = 5.0
lose = 1
"""
    path = tmp_path / "star.toml"
    path.write_text(text)
    proc = cli("design", path)
    assert proc.returncode == 1
    assert "vehicle 1 lost at t = 5 s: the fleet left has no spanning tree" in proc.stderr
    proc = cli("simulate", path, "-o", tmp_path / "run")
    assert proc.returncode == 1
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert not summary["formation"]["held"]
    assert summary["design"]["resilience"]["critical_vehicles"] == [1]
    assert summary["metrics"]["peak_control"] is not None  # the vehicles left, not NaN


@pytest.mark.parametrize(
    "channel",
    [
        '[channel]\nkind = "delay"\ndelay = 0.2\n',
        '[channel]\nkind = "tdma"\nslot = 0.2\ninformation = "messages"\n',
        '[channel]\nkind = "tdma"\nslot = 0.2\ninformation = "relative"\n',
    ],
)
def test_events_over_channels_with_a_past(channel):
    # the zero weights of a dead link are all a change of graph is: every channel keeps
    # deciding what a receiver holds; a stable design over the channel converges after a loss
    text = packaged_text("paper-sim1") + "\n" + channel + "\n[[events]]\ntime = 20.0\nlose = 4\n"
    sc = parse_scenario(text)
    cert = shoal.design(sc)
    assert cert.channel is not None and cert.channel.stable
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds = shoal.simulate(sc, certificate=cert)
    assert np.isnan(ds["position"].values[-1, 3]).all()
    assert ds["formation_error"].values[-1] < 1e-3 * ds["formation_error"].values[0]


def test_a_lost_vehicle_with_the_safety_filter_is_refused():
    sc = parse_scenario(
        with_events("time = 5.0\nlose = 2")
        + "\n[safety]\ndistance = 0.25\nacceleration_limit = 2.0\n"
    )
    with pytest.raises(shoal.ScenarioError, match=r"events\[0\]: a lost vehicle with the safety"):
        shoal.simulate(sc)


def test_events_change_nothing_before_the_first():
    plain = shoal.load_scenario("paper-sim2")
    sc = parse_scenario(with_events("time = 30.0\nlose = 5"))
    a, b = shoal.simulate(plain), shoal.simulate(sc)
    before = a["time"].values < 30.0
    np.testing.assert_array_equal(a["position"].values[before], b["position"].values[before])
    np.testing.assert_array_equal(a["control"].values[before], b["control"].values[before])


def test_check_events_orders_by_time_and_pieces_follow():
    events = check_events(
        [(9.0, "restore", [1, 2], ""), (3.0, "cut", [1, 2], ""), (5.0, "lose", 4, "keep-slots")],
        {(0, 1), (1, 2), (2, 3), (3, 4), (4, 0)},
        5,
        10.0,
    )
    assert isinstance(events, FleetEvents)
    assert [(p.start, p.lost, p.cut) for p in events.pieces()] == [
        (0.0, (), ()),
        (3.0, (), ((0, 1),)),
        (5.0, (3,), ((0, 1),)),
        (9.0, (3,), ()),
    ]


def test_a_sweep_with_events_equals_its_runs_one_by_one(tmp_path):
    # the runs of a sweep share the events and are batched; each row equals the run alone,
    # and a kept run's file carries the restarted centre
    from shoal.output.metrics import summary
    from shoal.scenario.load import build_scenario
    from shoal.sweep.runner import run_chunk
    from shoal.sweep.spec import parse_sweep

    base = tmp_path / "loss.toml"
    base.write_text(
        with_events("time = 8.0\nlose = 3", "time = 12.0\ncut = [2, 3]").replace(
            "duration = 60.0", "duration = 20.0"
        )
    )
    sweep = parse_sweep(
        f'base = "{base}"\n[vary]\n"formation.parameters.d" = [6.0, 8.0, 10.0]\n', folder=tmp_path
    )
    kept = tmp_path / "kept"
    kept.mkdir()
    rows = run_chunk(sweep.base_data, list(enumerate(sweep.runs)), keep=str(kept))
    assert [row["status"] for row in rows] == ["ok"] * 3
    for k, row in enumerate(rows):
        ds = shoal.simulate(build_scenario(sweep.scenario_data(k)))
        want = summary(ds)
        for name in ("final_error", "min_distance", "peak_control", "control_energy"):
            assert row[name] == pytest.approx(want[name], rel=1e-9, abs=1e-12), name
        saved = read_result(kept / f"run-{k:06d}.nc")
        np.testing.assert_allclose(
            saved["center_position"].values,
            ds["center_position"].values,
            atol=1e-12,
            equal_nan=True,
        )
        assert np.isnan(saved["position"].values[-1, 2]).all()


def test_a_lost_hull_leaves_the_capability_check_and_the_metrics():
    # the capability check flies the ideal fleet with the events: the lost torpedo's NaN
    # samples count nowhere, the others' demands as before
    from shoal.output.metrics import summary

    plain = shoal.design(shoal.load_scenario("survey-remus100"))
    sc = parse_scenario(with_events("time = 20.0\nlose = 2", name="survey-remus100"))
    cert = shoal.design(sc)
    assert cert.capability is not None and cert.capability.ok == plain.capability.ok
    speed = next(d for d in cert.capability.demands if d.name == "speed")
    assert np.isnan(speed.peak[1]) and np.isfinite(np.delete(speed.peak, 1)).all()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds = shoal.simulate(sc, certificate=cert)
    s = summary(ds)
    assert np.isfinite(s["ideal_position_error_max"]) and np.isfinite(s["peak_force"]["thrust"])
    assert np.isnan(ds["heading"].values[-1, 1]) and np.isfinite(ds["heading"].values[-1, 0])
