import json
import subprocess
import sys

import numpy as np
import pytest
from scipy.io import loadmat

import shoal
from shoal.output.io import read_result
from shoal.scenario.load import packaged_text

SHOAL = [sys.executable, "-m", "shoal.cli"]


def run(*args):
    return subprocess.run([*SHOAL, *map(str, args)], capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    out = tmp_path_factory.mktemp("sim") / "run"
    proc = run("simulate", "paper-sim1", "-o", out, "--format", "netcdf,csv,mat")
    return out, proc


def test_cli_simulate_writes_result_summary_and_figures(simulated):
    out, proc = simulated
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    names = {p.name for p in out.iterdir()}
    assert {"result.nc", "summary.json", "result.csv", "result.mat", "figures"} <= names
    assert {p.name for p in (out / "figures").iterdir()} == {
        "trajectories.png",
        "velocities.png",
        "snapshots.png",
        "error.png",
        "center.png",
        "graph.png",  # who hears whom
    }
    summary = json.loads((out / "summary.json").read_text())
    m = summary["metrics"]
    assert summary["design"]["gains"]["K2_source"] == "theorem2"
    assert m["final_error"] < 1e-6 and m["settling_time_1e-3"] < 20
    assert m["min_distance"] > 0 and m["peak_control"] > 0 and m["control_energy"] > 0
    assert not any(p.name.endswith(".part") or ".part." in p.name for p in out.iterdir())


def test_cli_result_equals_library_result(simulated):
    out, _ = simulated
    back = read_result(out / "result.nc")
    ds = shoal.simulate(shoal.load_scenario("paper-sim1"))
    for name in ds.data_vars:
        assert np.array_equal(back[name].values, ds[name].values), name


def test_cli_csv_and_mat_exports_hold_the_same_numbers(simulated):
    out, _ = simulated
    back = read_result(out / "result.nc")
    table = np.genfromtxt(out / "result.csv", delimiter=",", names=True)
    assert table.size == back.sizes["time"] * back.sizes["agent"]
    assert np.array_equal(table["position_x"], back["position"].values[:, :, 0].ravel())
    assert np.array_equal(table["agent"][:5], [1, 2, 3, 4, 5])
    mat = loadmat(out / "result.mat")
    assert np.array_equal(mat["velocity"], back["velocity"].values)
    assert np.allclose(mat["K2"].ravel(), back.attrs["K2"])


def test_cli_refuses_existing_output_without_force(simulated):
    out, _ = simulated
    before = (out / "result.nc").stat().st_mtime_ns
    proc = run("simulate", "paper-sim1", "-o", out)
    assert proc.returncode == 2 and "--force" in proc.stderr and "Traceback" not in proc.stderr
    assert (out / "result.nc").stat().st_mtime_ns == before


def test_cli_plot_and_animate_from_saved_result(simulated, tmp_path):
    out, _ = simulated
    proc = run("plot", out / "result.nc", "-o", tmp_path / "figs", "--pdf")
    assert proc.returncode == 0, proc.stderr
    assert (
        len(list((tmp_path / "figs").glob("*.pdf"))) == 6
        and len(list((tmp_path / "figs").glob("*.png"))) == 6
    )
    gif = tmp_path / "fleet.gif"
    proc = run("animate", out / "result.nc", "-o", gif, "--frames", "8")
    assert proc.returncode == 0, proc.stderr
    from PIL import Image

    with Image.open(gif) as img:
        assert img.format == "GIF" and img.n_frames == 8
    proc = run("animate", out / "result.nc", "-o", gif)
    assert proc.returncode == 2 and "exists" in proc.stderr
    proc = run("plot", tmp_path / "missing.nc", "-o", tmp_path / "f2")
    assert proc.returncode == 2 and "no such result file" in proc.stderr


def test_cli_simulate_diverging_run_exits_one_with_partial_result(tmp_path):
    proc = run("simulate", "paper-sim2-as-printed", "-o", tmp_path / "out")
    assert proc.returncode == 1, proc.stderr
    assert (
        "warning:" in proc.stderr and "diverged" in proc.stderr and "Traceback" not in proc.stderr
    )
    ds = read_result(tmp_path / "out" / "result.nc")
    assert ds.attrs["partial"] == 1 and ds["time"].values[-1] < 60


BASE = packaged_text("paper-sim1")
BAD = [
    (BASE.replace("dt = 0.01", "dt = 0.0", 1), "simulation.dt"),
    (BASE.replace("dt = 0.01", "dt = -1.0", 1), "simulation.dt"),
    (BASE.replace("dt = 0.01", "dt = 120.0", 1), "simulation.dt: must not exceed duration"),
    (
        BASE.replace("output_dt = 0.05", "output_dt = 0.025", 1),
        "simulation.output_dt: must be a whole multiple",
    ),
    (BASE.replace("[0.16, 0.07], ", "", 1), "initial.position"),
    (BASE.replace("[0.03, 0.03], ", "[0.03], ", 1), "initial.velocity[0]"),
    (BASE.replace("[0.16, 0.07]", "[nan, 0.07]", 1), "initial.position[0]"),
    (BASE.replace("duration = 60.0", "duration = inf", 1), "simulation.duration"),
]


@pytest.mark.parametrize(("text", "where"), BAD, ids=[w for _, w in BAD])
def test_cli_simulate_bad_input_exit_2(tmp_path, text, where):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    proc = run("simulate", path, "-o", tmp_path / "out")
    assert proc.returncode == 2
    assert where in " ".join(proc.stderr.split()) and "Traceback" not in proc.stderr
    assert not (tmp_path / "out").exists()  # refused before any work


def test_cli_simulate_bad_options(tmp_path):
    proc = run("simulate", "paper-sim1", "-o", tmp_path / "o", "--format", "xlsx")
    assert proc.returncode == 2 and "unknown format 'xlsx'" in proc.stderr
    proc = run("simulate", "paper-sim1", "-o", tmp_path / "o", "--integrator", "euler")
    assert proc.returncode == 2 and "--integrator" in proc.stderr


def test_ctrl_c_during_reproduce_ends_its_workers_at_once(tmp_path):
    """The process pool's shutdown waited for the running jobs: 18-31 s after Ctrl-C."""
    import signal
    import time

    proc = subprocess.Popen(
        [*SHOAL, "reproduce", "paper", "-o", str(tmp_path / "paper")],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    time.sleep(10.0)  # the workers have started their jobs
    assert proc.poll() is None
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=15)  # TimeoutExpired is the bug
    assert proc.returncode == 130
    assert "Traceback" not in err and "leaked semaphore" not in err, err
    assert not (tmp_path / "paper" / "REPORT.md").exists()


def test_cli_reproduce_paper(tmp_path):
    proc = run("reproduce", "paper", "-o", tmp_path / "paper")
    assert proc.returncode == 0, proc.stderr
    report = (tmp_path / "paper" / "REPORT.md").read_text()
    assert "| K2 by Theorem 2 | [0.3416, 0.7330] | [0.3416, 0.7330] |" in report
    assert "unstable: max Re 0.4085" in report and "residual 7.844" in report
    assert "period 12.566 s" in report
    for name in ("paper-sim1", "paper-sim3-as-printed"):
        assert (tmp_path / "paper" / name / "figures" / "trajectories.png").is_file()
    # the REMUS 100 section: nominal is the ideal fleet, though its start from rest asks
    # more than the assumed limits; sim3 asks 7.5 m/s of a 2.6 m/s hull
    row = next(line for line in report.splitlines() if line.startswith("| paper-sim1 | nominal |"))
    assert row.split("|")[3].strip().startswith("exceeds: surge force")
    assert float(row.split("|")[4]) < 1e-6
    assert "| paper-sim3 | nominal | exceeds: speed," in report
    # torpedoes: sim1 is refused, first for the minimum speed; the survey holds
    assert "| paper-sim1 | torpedo | exceeds: minimum speed," in report
    assert "| torpedo | ok |" in report and "| torpedo-feedforward | ok |" in report
    survey = next(line for line in report.splitlines() if line.startswith("| torpedo | ok |"))
    assert survey.rstrip().endswith("| yes |")
    assert "| full-actuation-limits | exceeds:" in report
    limits = tmp_path / "paper" / "remus100" / "paper-sim1-remus100-limits"
    assert (limits / "figures" / "forces.png").is_file()
    assert json.loads((limits / "summary.json").read_text())["metrics"]["saturation_fraction"] > 0.5
    # the paper at sea: every corrected simulation over both modems and information models
    rows = [line.split("|") for line in report.splitlines() if line.startswith("| paper-sim")]
    sea = {(r[1].strip(), r[2].strip(), r[3].strip()): r for r in rows if len(r) == 13}
    assert len(sea) == 12
    for base in ("paper-sim1", "paper-sim2", "paper-sim3"):
        for modem in ("fast", "slow"):
            messages, relative = sea[(base, modem, "messages")], sea[(base, modem, "relative")]
            assert messages[4].strip() == "stable" and messages[10].strip() == "yes"
            if base != "paper-sim1":  # a moving centre: relative links fail at these rounds
                assert relative[4].strip() == "UNSTABLE" and relative[10].strip() == "no"
    assert (
        "| paper-sim2 | slow | messages |" in report
        and "damped at" in sea[("paper-sim2", "slow", "messages")][7]
    )
    at_sea = tmp_path / "paper" / "at-sea" / "paper-sim2-at-sea-slow-messages"
    assert (at_sea / "figures" / "links.png").is_file()
    channel = json.loads((at_sea / "summary.json").read_text())["metrics"]["channel"]
    assert 0.05 < channel["loss_fraction"] < 0.4  # 20 % of about 50 packets
    proc = run("reproduce", "thesis", "-o", tmp_path / "x")
    assert proc.returncode == 2 and "only 'paper'" in proc.stderr


def test_cli_refuses_an_oversized_output_before_creating_anything(tmp_path):
    path = tmp_path / "huge.toml"
    path.write_text(
        'name = "huge"\n[topology]\nkind = "cycle"\nagents = 20000\n'
        '[formation]\nposition = ["0*t", "0*t"]\n[gains]\nK1 = [-1.0, -1.0]\nK2 = [1.0, 1.0]\n'
        "[initial]\nrandom = { seed = 1 }\n[simulation]\nduration = 1000.0\ndt = 0.01\noutput_dt = 0.01\n"
    )
    proc = run("simulate", path, "-o", tmp_path / "out")
    assert proc.returncode == 2 and "simulation.output_dt" in proc.stderr and "GB" in proc.stderr
    assert not (tmp_path / "out").exists()
