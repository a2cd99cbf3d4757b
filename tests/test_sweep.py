"""Sweeps (issue 5): checked input, rows equal to separate runs, resume, and a killed worker.

The cluster tests start real processes on 127.0.0.1: ``dask scheduler`` and two ``dask
worker`` for the kill test, the embedded local cluster for the others; the CLI runs in a
subprocess as a user would run it.
"""

import csv
import json
import math
import multiprocessing
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import shoal
from shoal.output.metrics import summary
from shoal.scenario.load import build_scenario, packaged_text
from shoal.sweep import runner
from shoal.sweep.execute import execute
from shoal.sweep.runner import run_chunk
from shoal.sweep.spec import parse_sweep
from shoal.sweep.store import open_folder

BIN = Path(sys.executable).parent
SHOAL = str(BIN / "shoal")
DASK = str(BIN / "dask")


def _shoal(*args, timeout=300):
    return subprocess.run([SHOAL, *map(str, args)], capture_output=True, text=True, timeout=timeout)


def _rows(folder):
    with open(folder / "runs.csv", newline="") as f:
        return list(csv.DictReader(f))


def _long_base(tmp_path, duration=600.0):
    """paper-sim1 over a longer horizon, so that a chunk takes long enough to interrupt."""
    text = packaged_text("paper-sim1").replace("duration = 60.0", f"duration = {duration}")
    text = text.replace("output_dt = 0.05", "output_dt = 1.0")
    path = tmp_path / "long.toml"
    path.write_text(text)
    return path


def _sweep_file(tmp_path, base, samples=24, chunk=2, extra=""):
    path = tmp_path / "sweep.toml"
    path.write_text(
        f'base = "{base}"\nmode = "random"\nsamples = {samples}\nseed = 3\n'
        f"chunk_size = {chunk}\n[vary]\n"
        '"initial.random.seed" = { range = [0, 100000] }\n'
        '"initial.random.scale" = { uniform = [1.0, 5.0] }\n' + extra
    )
    return path


def _check_against_separate_runs(sweep_path, rows, which):
    sweep = parse_sweep(sweep_path.read_text(), folder=sweep_path.parent)
    for k in which:
        ds = shoal.simulate(build_scenario(sweep.scenario_data(k)))
        want = summary(ds)
        row = rows[k]
        assert int(row["run"]) == k and row["status"] == "ok"
        assert int(row["initial.random.seed"]) == sweep.runs[k]["initial.random.seed"]
        for name in ("final_error", "min_distance", "peak_control", "control_energy"):
            assert math.isclose(float(row[name]), want[name], rel_tol=1e-9, abs_tol=1e-15), name
        assert float(row["settling_time_1pct"]) == want["settling_time_1pct"]


# ---------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("vary", "mode", "named"),
    [
        ('"gains.K9" = [[1.0, 2.0]]', "grid", "vary.gains.K9"),
        ('"formation.parameters.radius" = [1.0]', "grid", "vary.formation.parameters.radius"),
        ('"initial.random.seed" = { range = [5, 5] }', "grid", "vary.initial.random.seed"),
        ('"environment.current.speed" = { uniform = [0.5, 0.5] }', "random", "vary.environment"),
        ('"gains.K1" = [[-2.0, -1.2], [1.0]]', "grid", "vary.gains.K1"),
        ('"simulation.dt" = [0.01, -0.1]', "grid", "vary.simulation.dt"),
        ('"formation.parameters.r" = { uniform = [1.0, 2.0] }', "grid", "needs mode"),
    ],
)
def test_bad_sweep_input_exits_2_naming_the_key_before_any_work(tmp_path, vary, mode, named):
    samples = "samples = 4\n" if mode == "random" else ""
    path = tmp_path / "bad.toml"
    path.write_text(f'base = "paper-sim1"\nmode = "{mode}"\n{samples}[vary]\n{vary}\n')
    out = tmp_path / "out"
    proc = _shoal("sweep", path, "-o", out)
    assert proc.returncode == 2, proc.stderr
    assert named in proc.stderr
    assert "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) <= 2
    assert not out.exists()


@pytest.mark.parametrize(
    ("header", "named"),
    [
        ('mode = "random"\nsamples = 0', "samples: must be > 0"),
        ('mode = "random"\nsamples = -3', "samples: must be > 0"),
        ('mode = "random"', "samples: required"),
        ('mode = "grid"\nbogus = 1', "bogus: unknown key"),
    ],
)
def test_bad_sweep_settings_are_refused(header, named):
    text = f'base = "paper-sim1"\n{header}\n[vary]\n"gains.K1" = [[-2.0, -1.2]]\n'
    with pytest.raises(shoal.ScenarioError, match=named):
        parse_sweep(text)


def test_unknown_base_is_refused():
    with pytest.raises(shoal.ScenarioError, match="base: no scenario file"):
        parse_sweep('base = "no-such-scenario"\n[vary]\n"gains.K1" = [[-2.0, -1.2]]\n')


def test_grid_mode_takes_every_combination_and_random_mode_is_seeded():
    grid = parse_sweep(
        'base = "paper-sim1"\n[vary]\n"formation.parameters.r" = { linspace = [5.0, 7.0, 3] }\n'
        '"gains.K1" = [[-2.0, -1.2], [-1.0, -1.0]]\n'
    )
    assert len(grid.runs) == 6
    assert {(r["formation.parameters.r"], tuple(r["gains.K1"])) for r in grid.runs} == {
        (r, k) for r in (5.0, 6.0, 7.0) for k in ((-2.0, -1.2), (-1.0, -1.0))
    }
    text = (
        'base = "paper-sim1"\nmode = "random"\nsamples = 50\nseed = 11\n[vary]\n'
        '"initial.random.seed" = { range = [10, 20] }\n'
        '"formation.parameters.r" = { uniform = [5.0, 6.0] }\n'
    )
    a, b = parse_sweep(text), parse_sweep(text)
    assert a.runs == b.runs
    seeds = [r["initial.random.seed"] for r in a.runs]
    radii = [r["formation.parameters.r"] for r in a.runs]
    assert set(seeds) <= set(range(10, 20)) and len(set(seeds)) > 5
    assert all(5.0 <= r < 6.0 for r in radii) and np.std(radii) > 0.15


def test_a_runs_scenario_shares_the_base_tables_it_does_not_change():
    # apply_values copies only the tables on each key's path: after building every run's
    # scenario (and simulating a chunk) the base is what it was, deep down
    import copy

    sweep = parse_sweep(
        'base = "paper-sim1"\n[vary]\n"initial.random.seed" = { range = [0, 3] }\n'
        '"initial.random.scale" = [2.0, 4.0]\n"formation.parameters.r" = [6.0, 7.0]\n'
    )
    before = copy.deepcopy(sweep.base_data)
    data = [sweep.scenario_data(k) for k in range(len(sweep.runs))]
    run_chunk(sweep.base_data, list(enumerate(sweep.runs)))
    assert sweep.base_data == before
    assert data[0]["topology"] is sweep.base_data["topology"]  # shared, not copied
    assert data[0]["initial"] is not sweep.base_data["initial"]
    assert "position" not in data[0]["initial"] and "position" in before["initial"]
    assert {(d["initial"]["random"]["seed"], d["formation"]["parameters"]["r"]) for d in data} == {
        (s, r) for s in range(3) for r in (6.0, 7.0)
    }


# ---------------------------------------------------------------------------- rows
def test_a_chunk_gives_the_rows_of_separate_runs_and_diverged_runs_become_rows():
    sweep = parse_sweep(
        'base = "paper-sim1"\n[vary]\n"gains.K1" = [[-2.0, -1.2], [-2.0, 9.0], [-1.0, -1.0]]\n'
        '"formation.parameters.r" = [6.0, 7.0]\n'
    )
    rows = run_chunk(sweep.base_data, list(enumerate(sweep.runs)))
    assert [r["run"] for r in rows] == list(range(6))
    for k, row in enumerate(rows):
        values = sweep.runs[k]
        if values["gains.K1"][1] > 0:
            # an unstable centre mode: the state passes 1e12 and the run is a row, not a crash
            assert row["status"] == "diverged" and "diverged" in row["failure"]
            assert math.isnan(row["final_error"])
            continue
        assert row["status"] == "ok"
        want = summary(shoal.simulate(build_scenario(sweep.scenario_data(k))))
        for name in ("final_error", "min_distance", "peak_control", "control_energy"):
            assert math.isclose(row[name], want[name], rel_tol=1e-9, abs_tol=1e-15), name


def test_an_adaptive_batch_with_a_diverging_run_still_gives_every_other_row():
    """The adaptive integrator stops a batch at its first divergence; the chunk then runs
    that batch's runs one by one, so the stable run's row is its separate run's."""
    sweep = parse_sweep(
        'base = "paper-sim1"\n[vary]\n"gains.K1" = [[-2.0, -1.2], [-2.0, 9.0]]\n'
        '"simulation.integrator" = ["adaptive"]\n"simulation.duration" = [10.0]\n'
    )
    rows = run_chunk(sweep.base_data, list(enumerate(sweep.runs)))
    assert rows[1]["status"] == "diverged" and "diverged" in rows[1]["failure"]
    assert rows[0]["status"] == "ok"
    want = summary(shoal.simulate(build_scenario(sweep.scenario_data(0))))
    for name in ("final_error", "min_distance", "peak_control", "control_energy"):
        assert math.isclose(rows[0][name], want[name], rel_tol=1e-9, abs_tol=1e-15), name


def test_auv_runs_with_their_own_current_and_hull_share_one_batch(tmp_path, monkeypatch):
    base = tmp_path / "auv.toml"
    base.write_text(
        packaged_text("paper-sim1").replace("duration = 60.0", "duration = 20.0")
        + '\n[vehicle]\nmodel = "auv3dof"\nparameters = "remus100"\n'
        "limits = { surge = 40.0, sway = 40.0, yaw = 10.0 }\n"
        "[environment]\ncurrent = { speed = 0.2, direction = 30.0 }\n"
    )
    sweep = parse_sweep(
        'base = "auv.toml"\n[vary]\n"environment.current.speed" = [0.0, 0.3]\n'
        '"vehicle.uncertainty.damping" = [0.8, 1.0]\n',
        folder=tmp_path,
    )
    batches = []
    real_run = runner.run

    def counted(fleet, formation, **kwargs):
        batches.append(len(fleet.vehicle))
        return real_run(fleet, formation, **kwargs)

    monkeypatch.setattr(runner, "run", counted)
    rows = run_chunk(sweep.base_data, list(enumerate(sweep.runs)))
    assert batches == [4]  # four currents and hulls, one integration
    for k, row in enumerate(rows):
        assert row["status"] == "ok"
        want = summary(shoal.simulate(build_scenario(sweep.scenario_data(k))))
        for name in ("final_error", "min_distance", "peak_control", "control_energy"):
            assert math.isclose(row[name], want[name], rel_tol=1e-9, abs_tol=1e-15), name
        assert row["saturation_time"] == max(want["saturation_time"].values())
    assert max(row["saturation_time"] for row in rows) > 1.0  # the limits were reached


def test_sweep_cli_writes_rows_json_figures_and_kept_results(tmp_path):
    path = _sweep_file(tmp_path, "paper-sim1", samples=6, chunk=3)
    out = tmp_path / "out"
    proc = _shoal("sweep", path, "-o", out, "--workers", "2", "--keep-results")
    assert proc.returncode == 0, proc.stderr
    rows = _rows(out)
    assert [int(r["run"]) for r in rows] == list(range(6))
    info = json.loads((out / "sweep.json").read_text())
    assert info["state"] == "complete" and info["runs"] == 6 and info["counts"] == {"ok": 6}
    assert info["shoal_version"] == shoal.__version__ and info["chunks"] == 2
    assert (out / "figures" / "hist-final_error.png").stat().st_size > 5000
    assert (out / "figures" / "final_error-vs-initial_random_seed.png").is_file()
    _check_against_separate_runs(path, rows, [0, 5])
    kept = shoal.output.io.read_result(out / "runs" / "run-000005.nc")
    sweep = parse_sweep(path.read_text(), folder=tmp_path)
    ds = shoal.simulate(build_scenario(sweep.scenario_data(5)))
    assert np.abs(kept["position"].values - ds["position"].values).max() <= 1e-12
    # the same command again does nothing new; another sweep is refused in that folder
    again = _shoal("sweep", path, "-o", out, "--workers", "1")
    assert again.returncode == 0 and "2 chunks were already done, 0 computed" in again.stdout
    other = _sweep_file(tmp_path, "paper-sim2", samples=2, chunk=1)
    refused = _shoal("sweep", other, "-o", out)
    assert refused.returncode == 2 and "holds a different sweep" in refused.stderr


def test_execute_hands_its_outcome_over_before_returning_and_always_stops_its_cluster(tmp_path):
    """``then`` (runs.csv and figures in the CLI) runs while the embedded cluster closes:
    it gets the outcome that execute returns, and a failure in it still stops the workers."""
    sweep = parse_sweep('base = "paper-sim1"\n[vary]\n"initial.random.seed" = { range = [0, 3] }')
    seen = []
    others = set(multiprocessing.active_children())  # anything an earlier test left running

    def then(outcome):
        seen.append((outcome, (tmp_path / "a" / "chunks").is_dir()))

    folder = open_folder(tmp_path / "a", sweep.fingerprint, restart=False, force=False)
    outcome = execute(sweep, folder, workers=1, then=then)
    assert len(seen) == 1 and seen[0][0] is outcome and seen[0][1]
    assert [row["run"] for row in outcome.rows] == [0, 1, 2] and outcome.counts == {"ok": 3}
    assert set(multiprocessing.active_children()) <= others

    def broken(outcome):
        raise OSError("disk full")

    folder = open_folder(tmp_path / "b", sweep.fingerprint, restart=False, force=False)
    with pytest.raises(OSError, match="disk full"):
        execute(sweep, folder, workers=1, then=broken)
    assert set(multiprocessing.active_children()) <= others


# ---------------------------------------------------------------------------- faults
def _wait_for_chunks(folder, count, proc, timeout=240):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        files = sorted((folder / "chunks").glob("chunk-*.json"))
        if len(files) >= count:
            return files
        if proc.poll() is not None:
            raise AssertionError(f"sweep ended early: {proc.stderr.read()}")
        time.sleep(0.05)
    raise AssertionError("no chunks appeared in time")


def test_an_interrupted_sweep_resumes_without_repeating_finished_chunks(tmp_path):
    path = _sweep_file(tmp_path, _long_base(tmp_path).name, samples=12, chunk=1)
    out = tmp_path / "out"
    cmd = [SHOAL, "sweep", str(path), "-o", str(out), "--workers", "1"]
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # a shell's background job inherits SIGINT ignored; a user's Ctrl-C is not
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    files = _wait_for_chunks(out, 3, proc)
    proc.send_signal(signal.SIGINT)  # Ctrl-C
    proc.communicate(timeout=120)
    assert proc.returncode != 0
    before = {f.name: (f.stat().st_mtime_ns, f.read_bytes()) for f in (out / "chunks").glob("*")}
    assert 3 <= len(before) < 12 and len(files) >= 3
    assert not (out / "runs.csv").exists()
    resumed = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    done, computed = len(before), 12 - len(before)
    assert f"{done} chunks were already done, {computed} computed" in resumed.stdout
    for name, (mtime, content) in before.items():
        f = out / "chunks" / name
        assert f.stat().st_mtime_ns == mtime and f.read_bytes() == content, name
    rows = _rows(out)
    assert [int(r["run"]) for r in rows] == list(range(12))
    assert all(r["status"] == "ok" for r in rows)


def _scheduler_address(scheduler_file, scheduler, timeout=60.0):
    """The address in Dask's scheduler file once the file is whole.

    The scheduler creates the file and then writes it: read as soon as it exists, it can be
    empty or half written (a JSONDecodeError on a busy machine). Poll until it parses.
    """
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert scheduler.poll() is None, "the scheduler exited"
        try:
            return json.loads(scheduler_file.read_text())["address"]
        except (FileNotFoundError, json.JSONDecodeError, KeyError):
            time.sleep(0.1)
    raise AssertionError(f"no complete scheduler file after {timeout:g} s")


def test_a_sweep_on_a_real_scheduler_survives_a_killed_worker(tmp_path):
    scheduler_file = tmp_path / "scheduler.json"
    common = {
        "cwd": tmp_path,
        "start_new_session": True,
        "stdout": subprocess.DEVNULL,
        "stderr": subprocess.DEVNULL,
    }
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    scheduler = subprocess.Popen(
        [
            DASK,
            "scheduler",
            "--host",
            "127.0.0.1",
            "--port",
            "0",
            "--no-dashboard",
            "--scheduler-file",
            str(scheduler_file),
        ],
        env=env,
        **common,
    )
    workers = []
    try:
        address = _scheduler_address(scheduler_file, scheduler)
        assert address.startswith("tcp://127.0.0.1:")
        for _ in range(2):
            workers.append(
                subprocess.Popen(
                    [
                        DASK,
                        "worker",
                        address,
                        "--nthreads",
                        "1",
                        "--no-dashboard",
                        "--host",
                        "127.0.0.1",
                        "--no-nanny",
                    ],
                    env=env,
                    **common,
                )
            )
        path = _sweep_file(tmp_path, _long_base(tmp_path).name, samples=24, chunk=2)
        out = tmp_path / "out"
        proc = subprocess.Popen(
            [SHOAL, "sweep", str(path), "-o", str(out), "--scheduler", address],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        files = _wait_for_chunks(out, 2, proc)
        os.killpg(workers[0].pid, signal.SIGKILL)  # mid-sweep: its chunk in flight is lost
        workers[0].wait(timeout=30)
        assert len(files) < 12
        _, stderr = proc.communicate(timeout=400)
        assert proc.returncode == 0, stderr
        rows = _rows(out)
        assert [int(r["run"]) for r in rows] == list(range(24))  # exactly one row per run
        assert all(r["status"] == "ok" for r in rows)
        _check_against_separate_runs(path, rows, [0, 13, 23])
        info = json.loads((out / "sweep.json").read_text())
        assert info["chunks_computed"] == 12 and info["counts"] == {"ok": 24}
    finally:
        for p in [*workers, scheduler]:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=30)


def test_a_run_past_its_delay_margin_is_uncertified_not_ok(tmp_path):
    """paper-sim1 over a 'relative' delay channel has the margin 1.0728282 s
    (test_delay_channel): at 0.95 of it the run is ok; at 1.05 it finishes, its error grows,
    and the row says so instead of ok (the sweep then exits 1)."""
    margin = 1.0728282
    text = packaged_text("paper-sim1").replace(
        "[simulation]",
        '[channel]\nkind = "delay"\ndelay = 1.0\ninformation = "relative"\n\n[simulation]',
    )
    (tmp_path / "base.toml").write_text(text)
    sweep = parse_sweep(
        f'base = "base.toml"\n[vary]\n"channel.delay" = [{0.95 * margin}, {1.05 * margin}]\n'
        '"simulation.duration" = [150.0]\n',
        folder=tmp_path,
    )
    rows = run_chunk(sweep.base_data, list(enumerate(sweep.runs)))
    assert rows[0]["status"] == "ok" and rows[0]["conditions_met"] is True
    assert rows[1]["status"] == "uncertified" and rows[1]["conditions_met"] is False
    assert "delay margin 1.07283" in rows[1]["failure"]
    # both finished, so both have their metrics: inside the margin the error dies, past it
    # it grows (the real part of the crossing root is small: 150 s tell them apart)
    # measured: 0.0111 against 1.55 after 150 s
    assert rows[1]["final_error"] > 50 * rows[0]["final_error"]


def test_a_scheduler_that_never_answers_is_refused_and_leaves_no_folder(tmp_path):
    """Any TCP listener accepts the connection; the Client's own timeout then never fired
    (the sweep hung for good) and the output folder was left behind."""
    import socket

    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    listener.listen(8)  # accepts into its backlog, says nothing
    port = listener.getsockname()[1]
    sweep = tmp_path / "sweep.toml"
    sweep.write_text('base = "paper-sim1"\n[vary]\n"gains.K1" = [[-2.0, -1.2]]\n')
    out = tmp_path / "out"
    address = f"tcp://127.0.0.1:{port}"
    try:  # a hang fails as TimeoutExpired (the deadline is 1.25 x 2 s here, 25 s by default)
        proc = _shoal(
            "sweep", sweep, "-o", out, "--scheduler", address, "--connect-timeout", "2", timeout=120
        )
    finally:
        listener.close()
    assert proc.returncode == 2, proc.stderr
    assert f"error: --scheduler: no answer from {address} within 2.5 s" in proc.stderr
    assert "--connect-timeout gives it longer" in proc.stderr
    assert not out.exists()
    # the option is the remote scheduler's: without one it is refused, before any folder
    proc = _shoal("sweep", sweep, "-o", out, "--connect-timeout", "2", timeout=120)
    assert proc.returncode == 2 and proc.stderr.startswith("error: --connect-timeout"), proc.stderr
    assert not out.exists()
