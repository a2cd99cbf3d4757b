"""Faults (issue 10): a fresh machine, two sweeps at once, a failing chunk or run, signals
and a full disk lose nothing and leave nothing half-written.

Real processes throughout: the CLI in a subprocess, the embedded Dask cluster, a tmpfs
filled by the write itself.
"""

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import shoal
from shoal.errors import DiskFullError, ScenarioError
from shoal.scenario.load import packaged_text
from shoal.sweep import execute as execute_module
from shoal.sweep import runner
from shoal.sweep.execute import execute
from shoal.sweep.spec import parse_sweep
from shoal.sweep.store import open_folder

SHOAL = str(Path(sys.executable).parent / "shoal")


def _shoal(*args, env=None, timeout=300):
    return subprocess.run(
        [SHOAL, *map(str, args)], capture_output=True, text=True, timeout=timeout, env=env
    )


def _rows(folder):
    with open(folder / "runs.csv", newline="") as f:
        return list(csv.DictReader(f))


def _sweep(tmp_path, base="paper-sim1", samples=4, chunk=1, name="sweep.toml"):
    path = tmp_path / name
    path.write_text(
        f'base = "{base}"\nmode = "random"\nsamples = {samples}\nseed = 5\n'
        f'chunk_size = {chunk}\n[vary]\n"initial.random.seed" = {{ range = [0, 1000] }}\n'
    )
    return path


def _leftovers(folder):
    """Hidden staging folders and temporary files anywhere below ``folder``."""
    return sorted(
        str(p.relative_to(folder))
        for p in Path(folder).rglob("*")
        if ".incomplete-" in p.name or ".part" in p.name or ".old-" in p.name
    )


# ---------------------------------------------------------------------------- sweeps
def test_a_two_worker_sweep_on_a_fresh_machine_with_an_empty_numba_cache(tmp_path):
    # every kernel compiles in both workers at once, as on a new cluster node
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    out = tmp_path / "out"
    proc = _shoal("sweep", _sweep(tmp_path), "-o", out, "--workers", "2", env=env)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    rows = _rows(out)
    assert [r["status"] for r in rows] == ["ok"] * 4, [r["failure"] for r in rows]
    assert any((tmp_path / "cache").rglob("*.nbi"))  # the kernels were compiled there


def test_two_sweeps_into_one_folder_the_second_is_refused(tmp_path):
    long_base = tmp_path / "long.toml"
    long_base.write_text(
        packaged_text("paper-sim1")
        .replace("duration = 60.0", "duration = 600.0")
        .replace("output_dt = 0.05", "output_dt = 1.0")
    )
    first = _sweep(tmp_path, base="long.toml", samples=8, name="a.toml")
    second = _sweep(tmp_path, samples=2, name="b.toml")
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [SHOAL, "sweep", str(first), "-o", str(out), "--workers", "1"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 120
        while not (out / "sweep.json").is_file():  # the first holds the folder now
            assert proc.poll() is None and time.monotonic() < deadline, proc.stderr
            time.sleep(0.05)
        for other in (second, first):  # another sweep, or the same one started twice
            refused = _shoal("sweep", other, "-o", out, "--workers", "1")
            assert refused.returncode == 2, refused.stderr
            assert "in use by another shoal sweep (pid" in refused.stderr
            assert len(refused.stderr.strip().splitlines()) == 1
    finally:
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=120)
    # its chunks are its own: every saved chunk belongs to the first sweep
    fingerprint = parse_sweep(first.read_text(), folder=tmp_path).fingerprint
    for chunk in (out / "chunks").glob("chunk-*.json"):
        assert fingerprint in chunk.read_text()
    # once the first has ended, the folder can be resumed
    resumed = _shoal("sweep", first, "-o", out, "--workers", "1")
    assert resumed.returncode == 0 and len(_rows(out)) == 8


def test_a_failing_chunk_is_reported_and_retried_never_saved(tmp_path, monkeypatch):
    from dask.distributed import LocalCluster

    sweep = parse_sweep(_sweep(tmp_path).read_text())
    real = runner.timed_chunk

    def flaky(base, runs, keep=None, threads=None):
        if any(run_id == 2 for run_id, _ in runs):
            raise RuntimeError("the worker's numba could not start")
        return real(base, runs, keep, threads)

    monkeypatch.setattr(execute_module, "timed_chunk", flaky)
    monkeypatch.setattr(execute_module, "TASK_RETRIES", 0)
    with LocalCluster(n_workers=1, processes=False, dashboard_address=None) as cluster:
        folder = open_folder(tmp_path / "out", sweep.fingerprint, restart=False, force=False)
        outcome = execute(sweep, folder, scheduler=cluster.scheduler_address)
        folder.release()
    status = {row["run"]: row["status"] for row in outcome.rows}
    assert status == {0: "ok", 1: "ok", 2: "failed", 3: "ok"}
    assert "numba could not start" in outcome.rows[2]["failure"]
    saved = sorted(p.name for p in (tmp_path / "out" / "chunks").iterdir())
    assert saved == ["chunk-000000.json", "chunk-000001.json", "chunk-000003.json"]
    # the next run computes only the chunk that failed
    monkeypatch.setattr(execute_module, "timed_chunk", real)
    with LocalCluster(n_workers=1, processes=False, dashboard_address=None) as cluster:
        folder = open_folder(tmp_path / "out", sweep.fingerprint, restart=False, force=False)
        again = execute(sweep, folder, scheduler=cluster.scheduler_address)
        folder.release()
    assert again.computed_chunks == 1 and again.skipped_chunks == 3
    assert again.counts == {"ok": 4}


def test_one_failing_run_is_one_row_its_batch_goes_on(monkeypatch):
    sweep = parse_sweep(
        'base = "paper-sim1"\n[vary]\n"initial.random.seed" = { range = [0, 6] }\n'
        '"initial.random.scale" = [1.0, 9.0]\n'
    )
    runs = list(enumerate(sweep.runs))
    real = runner.run

    def fragile(fleet, formation, **kwargs):
        if np.asarray(fleet.initial_position).max() > 1.0:  # only the runs drawn at scale 9
            raise FloatingPointError("overflow in a run of its own")
        return real(fleet, formation, **kwargs)

    monkeypatch.setattr(runner, "run", fragile)
    rows = runner.run_chunk(sweep.base_data, runs)
    for (_, values), row in zip(runs, rows, strict=True):
        if values["initial.random.scale"] == 9.0:
            assert row["status"] == "failed" and "overflow in a run of its own" in row["failure"]
        else:
            assert row["status"] == "ok" and row["final_error"] < 1e-6


def test_a_bad_value_deep_in_a_sweep_list_is_refused_before_any_work():
    seeds = [*range(150), -1, *range(300)]
    with pytest.raises(ScenarioError) as info:
        parse_sweep(f'base = "paper-sim1"\n[vary]\n"initial.random.seed" = {seeds}\n')
    assert info.value.where == "vary.initial.random.seed"
    assert info.value.what.startswith("value 150 (-1):")
    agents = [5] * 250 + [10**9] + [5] * 10
    with pytest.raises(ScenarioError, match=r"value 250 \(1000000000\): input should be less"):
        parse_sweep(f'base = "paper-sim1"\n[vary]\n"topology.agents" = {agents}\n')
    for spec in ("{ linspace = [1, 2, 1000000000] }", "{ range = [0, 1000000000000] }"):
        with pytest.raises(ScenarioError, match="more than 1000000 runs"):
            parse_sweep(f'base = "paper-sim1"\n[vary]\n"simulation.duration" = {spec}\n')
    # random mode draws from a huge range without building it; each draw is checked
    sweep = parse_sweep(
        'base = "paper-sim1"\nmode = "random"\nsamples = 5\n[vary]\n'
        '"initial.random.seed" = { range = [0, 1000000000000] }\n'
    )
    assert len(sweep.runs) == 5 and max(r["initial.random.seed"] for r in sweep.runs) > 10**9


# ---------------------------------------------------------------------------- files
def _popen_simulate(text_path, out, formats="netcdf"):
    return subprocess.Popen(
        [SHOAL, "simulate", str(text_path), "-o", str(out), "--format", formats, "--force"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _big_scenario(tmp_path):
    """200 agents on a star (lambda_2 = 1, so K2 is modest), 60 s: a large CSV to write."""
    text = (
        'name = "big"\n[topology]\nkind = "star"\nagents = 200\n[formation]\n'
        'position = ["10*cos(0.2*t + 2*pi*i/N)", "10*sin(0.2*t + 2*pi*i/N)"]\n'
        "[gains]\nK1 = [-2.0, -1.2]\n[initial]\nrandom = { seed = 1, scale = 5.0 }\n"
        "[simulation]\nduration = 60.0\ndt = 0.01\n"
    )
    path = tmp_path / "big.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("moment", ["integrating", "writing"])
def test_sigterm_leaves_the_previous_folder_and_no_temporary_file(tmp_path, moment):
    out = tmp_path / "out"
    first = _shoal("simulate", "paper-sim1", "-o", out)
    assert first.returncode == 0
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    proc = _popen_simulate(_big_scenario(tmp_path), out, formats="netcdf,csv")
    deadline = time.monotonic() + 120
    while True:
        stages = list(tmp_path.glob(".out.incomplete-*"))
        parts = [p for s in stages for p in s.glob(".*.part*")]
        if (moment == "integrating" and stages) or (moment == "writing" and parts):
            break
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.01 if moment == "writing" else 0.5)
    proc.send_signal(signal.SIGTERM)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 143 and stderr.strip().splitlines()[-1] == "terminated", stderr
    assert _leftovers(tmp_path) == []
    after = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    assert after == before  # the previous complete result, untouched


_SWALLOWING_CHILD = """
import sys
import shoal.cli
import shoal.output.io
from shoal.errors import request_termination

class SwallowedBy:  # a finaliser's exception is 'ignored', as in a ctypes callback
    def __del__(self):
        request_termination()

write = shoal.output.io.atomic_write
def atomic_write(target, body):
    SwallowedBy()  # SIGTERM lands here, and Python swallows its exception
    return write(target, body)
shoal.output.io.atomic_write = atomic_write
sys.argv = ["shoal", "simulate", "paper-sim1", "-o", sys.argv[1], "--force"]
shoal.cli.main()
"""


def test_a_sigterm_swallowed_by_a_callback_still_ends_the_command_with_143(tmp_path):
    # the signal landed inside numba's object-cache callback on CI: the handler's exception
    # was printed as 'Exception ignored' and the command went on to exit 0
    out = tmp_path / "out"
    assert _shoal("simulate", "paper-sim2", "-o", out).returncode == 0
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    child = subprocess.run(
        [sys.executable, "-c", _SWALLOWING_CHILD, str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert child.returncode == 143, child.stderr
    assert child.stderr.strip().splitlines()[-1] == "terminated"
    assert "Exception ignored" not in child.stderr and "Traceback" not in child.stderr
    assert _leftovers(tmp_path) == []
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before


def test_force_replaces_the_whole_folder_and_refuses_a_foreign_one(tmp_path):
    out = tmp_path / "out"
    assert _shoal("simulate", "paper-sim1", "-o", out, "--format", "netcdf,csv,mat").returncode == 0
    assert {"result.csv", "result.mat"} <= {p.name for p in out.iterdir()}
    again = _shoal("simulate", "paper-sim2", "-o", out, "--force")
    assert again.returncode == 0, again.stderr
    names = {p.name for p in out.iterdir()}
    assert "result.csv" not in names and "result.mat" not in names  # no stale file stays
    assert shoal.output.io.read_result(out / "result.nc").attrs["scenario_name"] == "paper-sim2"
    # --force never deletes a folder shoal did not write
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("years of work")
    refused = _shoal("simulate", "paper-sim1", "-o", mine, "--force")
    assert refused.returncode == 2 and "shoal did not write" in refused.stderr
    assert (mine / "thesis.tex").read_text() == "years of work"


@pytest.fixture(scope="module")
def saved_result(tmp_path_factory):
    """A paper-sim1 result folder written by the CLI, shared by the tests that read it."""
    folder = tmp_path_factory.mktemp("saved") / "r"
    assert _shoal("simulate", "paper-sim1", "-o", folder).returncode == 0
    return folder


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["simulate", "paper-sim1", "-o", "/proc/shoal-out"], "cannot write"),
        (["simulate", "paper-sim1", "-o", "/dev/null/x"], "is not a folder"),
        (["plot", "RESULT", "-o", "/dev/null/x"], "is not a folder"),
        (["animate", "RESULT", "-o", "FOLDER.gif"], "is a folder"),
        (["animate", "RESULT", "-o", "/dev/null/x.gif"], "is not a folder"),
    ],
)
def test_output_paths_that_cannot_be_written(saved_result, tmp_path, args, message):
    result = saved_result
    (tmp_path / "FOLDER.gif").mkdir()
    args = [
        str(result / "result.nc")
        if a == "RESULT"
        else str(tmp_path / a)
        if a == "FOLDER.gif"
        else a
        for a in args
    ]
    proc = _shoal(*args)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in proc.stderr


def test_a_figures_symlink_in_a_sweep_folder_is_not_written_through(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (out / "figures").symlink_to(elsewhere)
    proc = _shoal("sweep", _sweep(tmp_path), "-o", out, "--force")
    assert proc.returncode == 2 and "symbolic link" in proc.stderr
    assert list(elsewhere.iterdir()) == []


@pytest.fixture
def small_disk(tmp_path):
    """A 800 kB tmpfs: room for paper-sim1's result.nc (568 kB), not for its figures too."""
    mount = tmp_path / "small"
    mount.mkdir()
    proc = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=800k", "tmpfs", str(mount)], capture_output=True
    )
    if proc.returncode != 0:
        pytest.skip(f"this machine cannot mount a small filesystem: {proc.stderr.decode()}")
    yield mount
    subprocess.run(["umount", str(mount)], check=True)


def test_a_full_disk_during_the_write_is_one_line_and_exit_1(small_disk):
    proc = _shoal("simulate", "paper-sim1", "-o", small_disk / "out")
    assert proc.returncode == 1, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "disk full" in lines[0], proc.stderr
    assert list(small_disk.iterdir()) == []  # no half-written folder, no temporary file
    # known too large in advance: refused before the run
    proc = _shoal("simulate", "paper-sim1", "-o", small_disk / "out", "--format", "netcdf,csv")
    assert proc.returncode == 1 and "the output needs about" in proc.stderr
    assert list(small_disk.iterdir()) == []


def test_write_netcdf_on_a_full_disk_raises_and_cleans_up(small_disk):
    ds = shoal.simulate(shoal.load_scenario("paper-sim1"))
    shoal.output.io.write_netcdf(ds, small_disk / "one.nc")  # 568 kB fits
    with pytest.raises(DiskFullError, match="disk full"):
        shoal.output.io.write_netcdf(ds, small_disk / "two.nc")
    assert sorted(p.name for p in small_disk.iterdir()) == ["one.nc"]


def test_plot_and_animate_draw_a_diverged_result_and_refuse_a_foreign_file(saved_result, tmp_path):
    ds = shoal.output.io.read_result(saved_result / "result.nc")
    diverged = ds.copy(deep=True)
    diverged["position"][600:] = np.nan  # a run that diverged half-way
    diverged["position"][300:600, 2] = 1e308  # and one agent astronomically far
    diverged.to_netcdf(tmp_path / "diverged.nc")
    ds.drop_vars("position").to_netcdf(tmp_path / "foreign.nc")
    plotted = _shoal("plot", tmp_path / "diverged.nc", "-o", tmp_path / "figs")
    assert plotted.returncode == 0 and plotted.stderr == "", plotted.stderr
    assert {p.name for p in (tmp_path / "figs").glob("*.png")} >= {"trajectories.png", "error.png"}
    animated = _shoal(
        "animate", tmp_path / "diverged.nc", "-o", tmp_path / "fleet.gif", "--frames", "12"
    )
    assert animated.returncode == 0 and animated.stderr == "", animated.stderr
    assert (tmp_path / "fleet.gif").read_bytes()[:6] == b"GIF89a"
    for command, out in (("plot", "figs2"), ("animate", "x.gif")):
        proc = _shoal(command, tmp_path / "foreign.nc", "-o", tmp_path / out)
        assert proc.returncode == 2 and "no variable 'position'" in proc.stderr
        assert len(proc.stderr.strip().splitlines()) == 1


def test_a_change_to_a_vehicle_file_renames_the_compiled_loop(tmp_path, monkeypatch):
    # numba keys a cached function by its own file's time stamp; the generated loop lives
    # in compiled_rk4.py, so its name carries a digest of the bound functions' files: an
    # edited vehicle or channel file must give a new name (a stale loop once sliced the
    # AUV's parameters at their old length and divided by zero)
    import importlib
    import sys

    from shoal.sim.loop_compiler import sources_digest

    module = tmp_path / "shoal_test_kernel.py"
    module.write_text("from numba import njit\n\n@njit\ndef rates(x):\n    return x + 1.0\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    first = sources_digest((importlib.import_module("shoal_test_kernel").rates, None))
    assert first == sources_digest((sys.modules["shoal_test_kernel"].rates, None))  # stable
    module.write_text("from numba import njit\n\n@njit\ndef rates(x):\n    return x + 2.0\n")
    second = sources_digest((importlib.reload(sys.modules["shoal_test_kernel"]).rates, None))
    assert second != first
    # and a change to a compiled helper it calls from another file (the torpedo's kernel
    # calls the AUV's coriolis_damping) renames it too
    helper = tmp_path / "shoal_test_helper.py"
    helper.write_text("from numba import njit\n\n@njit\ndef bump(x):\n    return x + 1.0\n")
    caller = tmp_path / "shoal_test_caller.py"
    caller.write_text(
        "from numba import njit\nfrom shoal_test_helper import bump\n\n"
        "@njit\ndef rates(x):\n    return bump(x)\n"
    )
    before = sources_digest((importlib.import_module("shoal_test_caller").rates,))
    helper.write_text("from numba import njit\n\n@njit\ndef bump(x):\n    return x + 3.0\n")
    importlib.reload(importlib.import_module("shoal_test_helper"))
    after = sources_digest((importlib.reload(sys.modules["shoal_test_caller"]).rates,))
    assert after != before
