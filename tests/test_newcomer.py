"""The newcomer's friction points of issue 14, each shown gone (the CLI run as a user runs it)."""

import json
import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import shoal
from shoal.scenario.load import packaged_text

ROOT = Path(__file__).parent.parent


def cli(*args, cwd=None, env=None, timeout=300):
    return subprocess.run(
        [sys.executable, "-m", "shoal.cli", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=cwd,
        env=None if env is None else {**os.environ, **env},
    )


def test_version_list_and_help_explain_themselves():
    proc = cli("--version")
    assert proc.returncode == 0 and proc.stdout.strip() == f"shoal {shoal.__version__}"
    listing = cli("list").stdout
    for name in (
        "survey-remus100",
        "paper-sim1",
        "remus100",
        "cybership2",
        "torpedo",
        "rotating_polygon",
        "cycle (i hears i-1, 1 hears N)",
        "tdma",
    ):
        assert name in listing, name
    for command in (
        "",
        "design",
        "simulate",
        "plot",
        "animate",
        "reproduce",
        "sweep",
        "init",
        "list",
    ):
        text = cli(*([command] if command else []), "--help").stdout
        assert "<bool>" not in text, command
        assert "Exit codes: 0 when" in text and re.search(r"Examples?( \(start here\))?:", text), (
            command
        )


def test_a_fleet_of_ones_own_from_shoal_init(tmp_path):
    proc = cli("init", "my-fleet.toml", cwd=tmp_path)
    assert proc.returncode == 0 and "next: shoal design my-fleet.toml" in proc.stdout
    text = (tmp_path / "my-fleet.toml").read_text()
    assert text.count("#") > 20  # a commented template
    assert cli("init", "my-fleet.toml", cwd=tmp_path).returncode == 2  # no overwrite
    assert cli("init", "my-fleet.toml", "--force", cwd=tmp_path).returncode == 0
    assert cli("design", "my-fleet.toml", cwd=tmp_path).returncode == 0
    proc = cli("simulate", "my-fleet.toml", "-o", "run", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    final = float(re.search(r"final error E = (\S+),", proc.stdout).group(1))
    assert final < 1e-6
    # the key metrics at the end
    assert "closest approach" in proc.stdout and "peak control |u|" in proc.stdout
    assert "below 1 % of E(0) from t =" in proc.stdout


def test_progress_goes_to_an_interactive_stderr_and_quiet_silences_it(tmp_path):
    tty = {"TTY_INTERACTIVE": "1", "TTY_COMPATIBLE": "1"}
    loud = cli("simulate", "paper-sim1", "-o", tmp_path / "a", env=tty)
    assert "simulating paper-sim1: 60 s at dt = 0.01 s, 5 vehicles" in loud.stderr
    quiet = cli("simulate", "paper-sim1", "-o", tmp_path / "b", "--quiet", env=tty)
    assert quiet.stderr == "" and quiet.returncode == 0
    piped = cli("simulate", "paper-sim1", "-o", tmp_path / "c")  # not a terminal: no spinner
    assert piped.stderr == ""


def test_warnings_go_to_stderr_on_one_line_each(tmp_path):
    path = tmp_path / "coarse.toml"
    path.write_text(
        packaged_text("paper-sim1")
        .replace("dt = 0.01", "dt = 1.0")
        .replace("output_dt = 0.05", "output_dt = 1.0")
    )
    proc = cli("design", path)
    assert "warning" not in proc.stdout
    (line,) = [w for w in proc.stderr.splitlines() if "rk4 at dt = 1 s" in w]
    assert len(line) > 100 and "use dt below 0.105 s" in line  # unwrapped, with the dt to use


def test_missing_sections_are_reported_at_once_and_defaults_fill_the_rest(tmp_path):
    path = tmp_path / "empty.toml"
    path.write_text("dimension = 2\n")
    proc = cli("design", path)
    assert proc.returncode == 2
    assert "required keys are missing: name, topology, formation" in proc.stderr
    path.write_text(
        'name = "minimal"\n[topology]\nkind = "cycle"\nagents = 4\n'
        '[formation]\nshape = "rotating_polygon"\nparameters = { radius = 5.0, omega = 0.1 }\n'
    )
    sc = shoal.load_scenario(path)
    # the documented defaults: centre modes at -0.2 (K1 = [-0.04, -0.4]), seeded random theta(0)
    assert pytest.approx([-0.04, -0.4]) == sc.gains.K1
    again = shoal.load_scenario(path)
    assert (sc.initial_position == again.initial_position).all() and sc.initial_position.std() > 0.1
    assert shoal.design(sc).ok
    bad = tmp_path / "agents.toml"
    bad.write_text(path.read_text().replace("agents = 4", 'agents = "4"'))
    proc = cli("design", bad)
    assert proc.returncode == 2 and "topology.agents" in proc.stderr


def test_step_size_warnings_say_which_dt_to_use_and_that_a_divergence_is_numerical(tmp_path):
    for dt, word in ((1.0, "is coarse"), (2.0, "is unstable")):
        path = tmp_path / f"dt{dt}.toml"
        path.write_text(
            packaged_text("paper-sim1")
            .replace("dt = 0.01", f"dt = {dt}")
            .replace("output_dt = 0.05", f"output_dt = {dt}")
        )
        proc = cli("simulate", path, "-o", tmp_path / f"out{dt}")
        assert (
            f"rk4 at dt = {dt:g} s {word}" in proc.stderr and "use dt below 0.105 s" in proc.stderr
        )
    assert "a divergence is numerical" in proc.stderr


def test_a_duration_that_is_no_multiple_of_dt_ends_exactly_there():
    sc = shoal.parse_scenario(
        packaged_text("paper-sim1").replace("duration = 60.0", "duration = 60.005")
    )
    ds = shoal.simulate(sc)
    assert float(ds["time"].values[-1]) == pytest.approx(60.005, abs=1e-12)
    assert float(ds["time"].values[-2]) == pytest.approx(60.0, abs=1e-12)


def test_simulate_warns_when_vehicles_come_too_close(tmp_path):
    proc = cli("simulate", "paper-sim3", "-o", tmp_path / "s3")
    assert re.search(r"warning: vehicles 1 and 2 come within 0\.2\d+ m of each other", proc.stderr)
    proc = cli("simulate", "paper-sim3", "-o", tmp_path / "s3b", "--min-distance", "0.1")
    assert "come within" not in proc.stderr


def test_a_reversed_graph_is_named_as_such(tmp_path):
    path = tmp_path / "reversed.toml"
    # agent 1 hears agents 2 and 3: a star written sender-row (2 and 3 are two roots)
    path.write_text(
        'name = "reversed"\n[topology]\nkind = "adjacency"\nadjacency = [[0, 1, 1], [0, 0, 0], [0, 0, 0]]\n'
        '[formation]\nshape = "regular_polygon"\nparameters = { radius = 5.0 }\n[gains]\nK2 = [1.0, 1.0]\n'
    )
    failures = json.loads(cli("design", path, "--json").stdout)["failures"]
    assert "its reverse has one: was W written sender-row?" in failures[0]
    fine = shoal.load_scenario("paper-sim1")
    assert not shoal.design(fine).reverse_has_tree


def test_no_doc_cites_a_file_the_repository_does_not_have():
    texts = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    texts += sorted((ROOT / "src" / "shoal").rglob("*.py")) + sorted(
        (ROOT / "src" / "shoal").rglob("*.toml")
    )
    for path in texts:
        text = path.read_text(encoding="utf-8")
        for spec in ("MATH.md", "VEHICLES.md", "DESIGN.md", "STYLE.md", "../shared"):
            assert spec not in text, f"{path.relative_to(ROOT)} cites {spec}"
        for cited in re.findall(r"\bdocs/[a-z_]+\.md", text):
            assert (ROOT / cited).is_file(), f"{path.relative_to(ROOT)} cites {cited}"


def test_the_scenario_template_is_the_one_documented():
    template = tomllib.loads((ROOT / "src" / "shoal" / "templates" / "scenario.toml").read_text())
    assert template["topology"]["kind"] == "cycle" and template["simulation"]["dt"] == 0.01


def test_figures_read_as_marine_users_expect(tmp_path):
    from shoal.output import plots

    sc = shoal.parse_scenario(packaged_text("survey-remus100").replace("600.0", "60.0"))
    ds = shoal.simulate(sc)
    fig = plots.trajectories(ds)
    ax = fig.axes[0]
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("east (m)", "north (m)")
    # the fleet runs north: the drawn paths climb the vertical axis
    path = ax.lines[0].get_xydata()
    assert path[-1, 1] - path[0, 1] > 80.0 and abs(path[-1, 0] - path[0, 0]) < 10.0
    texts = [t.get_text() for t in ax.texts]
    assert "current 0.2 m/s" in texts  # the current, drawn as an arrow with its speed
    legend = ax.get_legend()
    labels = [t.get_text() for t in legend.get_texts()]
    assert "fleet centre (measured)" in labels and "c(t), offsets' centre (predicted)" in labels
    # the legend sits outside the data, to the right of the axes
    fig.canvas.draw()
    assert legend.get_window_extent().x0 > ax.get_window_extent().x1
    written = shoal.save_figures(ds, tmp_path / "figs", snapshot_times=[10.0, 20.0])
    assert {p.stem for p in written} >= {"trajectories", "graph", "forces", "snapshots"}
    snap = plots.snapshots(ds, [10.0, 20.0])
    assert [a.get_title() for a in snap.axes] == ["t = 10.0 s", "t = 20.0 s"]


def test_the_graph_figure_and_the_animation_options(tmp_path):
    from PIL import Image
    from scipy.io import loadmat

    proc = cli("design", "paper-sim1", "--plot", tmp_path / "graph.png")
    assert proc.returncode == 0 and (tmp_path / "graph.png").stat().st_size > 10_000
    assert cli("design", "paper-sim1", "--plot", tmp_path / "graph.png").returncode == 2  # exists
    assert cli("design", "paper-sim1", "--plot", tmp_path / "graph.txt").returncode == 2
    run = tmp_path / "run"
    assert cli("simulate", "paper-sim1", "-o", run, "--format", "netcdf,mat").returncode == 0
    gif = tmp_path / "fleet.gif"
    proc = cli(
        "animate",
        run / "result.nc",
        "-o",
        gif,
        "--size",
        "640x480",
        "--fps",
        "10",
        "--frames",
        "12",
    )
    assert proc.returncode == 0, proc.stderr
    image = Image.open(gif)
    assert image.size == (640, 480) and image.info["duration"] == 100 and image.n_frames == 12
    assert (
        cli("animate", run / "result.nc", "-o", tmp_path / "x.gif", "--size", "big").returncode == 2
    )
    mat = loadmat(run / "result.mat", simplify_cells=True)
    assert mat["units"]["position"] == "m" and mat["units"]["time"] == "s"
    assert mat["dims"]["position"] == "time x agent x axis"
    assert mat["frame"].startswith("x north, y east") and 'name = "paper-sim1"' in mat["scenario"]


def test_sweep_figures_carry_units_and_titles(tmp_path, monkeypatch):
    from shoal.sweep import plots as sweep_plots

    drawn = []
    monkeypatch.setattr(sweep_plots, "_save_png", lambda fig, path: drawn.append(fig) or path)
    rows = [
        {"status": "ok", "gains.K2": [1.0, float(k)], "min_distance": 2.0 + k} for k in range(6)
    ]
    sweep_plots.sweep_figures(rows, ["gains.K2"], ["min_distance"], tmp_path)
    hist, scatter = drawn
    assert hist.axes[0].get_xlabel() == "closest approach between vehicles (m)"
    assert scatter.axes[0].get_ylabel() == "closest approach between vehicles (m)"
    assert scatter.axes[0].get_title() == "min_distance against gains.K2"
