"""Figures never cost more than the run, and a figure that fails loses nothing (issue 21)."""

import subprocess
import sys

import numpy as np
import pytest
from matplotlib.collections import LineCollection
from matplotlib.text import Annotation

import shoal
from shoal import graph
from shoal.output import figure_files, plots
from shoal.output.figure_sampling import DRAWN_AGENTS, FigureWarning, drawn_agents
from shoal.output.graph_plot import DRAWN_EDGES, LABELLED_AGENTS, graph_figure


def test_a_large_graph_is_one_line_collection_decimated_past_the_edge_budget():
    # 10^4 agents with 3 senders each: 3e4 edges, drawn as one collection of DRAWN_EDGES
    topology = graph.random(10_000, 3.0, (0.5, 1.5), seed=1)
    edges = len(topology.edges[0])
    fig = graph_figure(topology)
    ax = fig.axes[0]
    lines = [c for c in ax.collections if isinstance(c, LineCollection)]
    assert len(lines) == 1 and not ax.texts and not ax.patches  # no per-edge artist
    step = -(-edges // DRAWN_EDGES)
    assert len(lines[0].get_segments()) == -(-edges // step) <= DRAWN_EDGES
    assert f"{edges} edges" in ax.get_title()


def test_a_small_graph_keeps_one_arrow_per_edge_and_its_labels():
    topology = graph.random(LABELLED_AGENTS // 4, 2.0, (0.5, 1.5), seed=3)
    ax = graph_figure(topology).axes[0]
    arrows = [t for t in ax.texts if isinstance(t, Annotation)]
    assert len(arrows) == len(topology.edges[0])  # one arrow per edge
    assert len(ax.texts) - len(arrows) == topology.n_agents  # and the agents' numbers


def test_the_result_graph_figure_of_10_5_agents_is_drawn_in_memory_linear_in_edges():
    # the result's graph figure rebuilt the topology from a dense N x N array: 74.5 GiB at
    # 10^5 agents, so `shoal simulate` of a 10^5 ring lost that figure to MemoryError
    import tracemalloc

    import xarray as xr

    n = 100_000
    receivers = np.arange(1, n + 1)
    ds = xr.Dataset(
        {"edge_receiver": ("edge", receivers), "edge_sender": ("edge", receivers % n + 1)},
        coords={"agent": np.arange(1, n + 1)},
        attrs={"scenario_name": "ring"},
    )
    tracemalloc.start()
    try:
        fig = plots.graph(ds)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    lines = [c for c in fig.axes[0].collections if isinstance(c, LineCollection)]
    assert len(lines) == 1 and f"{n} edges" in fig.axes[0].get_title()
    # O(N + E): a few hundred bytes per agent (positions, masks, the sparse matrix), not
    # the 8 N^2 bytes of a dense one
    assert peak < 2_000 * n, peak


def test_a_figure_that_fails_is_one_warning_and_the_others_are_written(tmp_path, monkeypatch):
    ds = shoal.simulate(shoal.load_scenario("paper-sim1"))

    def broken(_ds):
        raise MemoryError("a figure too large")

    monkeypatch.setitem(figure_files.FIGURES, "velocities", broken)
    with pytest.warns(FigureWarning, match="figure velocities not drawn \\(MemoryError"):
        written = figure_files.save_figures(ds, tmp_path)
    names = {p.stem for p in written}
    assert "velocities" not in names and {"trajectories", "snapshots"} <= names
    assert not (tmp_path / "velocities.png").exists()


def test_per_agent_figures_draw_an_even_sample_of_a_large_fleet():
    assert list(drawn_agents(5)) == [0, 1, 2, 3, 4]
    sample = drawn_agents(10_000)
    assert sample.size == DRAWN_AGENTS and sample[0] == 0 and sample[-1] == 9_999
    assert np.all(np.diff(sample) > 200)  # spread over the fleet, not its first agents


def test_simulate_of_a_large_fleet_keeps_its_result_and_draws_every_figure(tmp_path):
    # a 10^4-agent cycle hung in the graph figure (one annotation per edge) and then in the
    # trajectories' legend (one entry per agent), for more than 150 s
    scenario = tmp_path / "big.toml"
    scenario.write_text(
        'name = "big"\ndimension = 2\n'
        '[topology]\nkind = "random"\nagents = 10000\nmean_in_degree = 3.0\nseed = 1\n'
        "weights = [0.5, 1.5]\n"
        "[formation]\nparameters = { R = 50.0, w = 0.05 }\n"
        'position = ["R*cos(w*t + 2*pi*(i-1)/N)", "R*sin(w*t + 2*pi*(i-1)/N)"]\n'
        "[gains]\nK1 = [-2.0, -1.2]\nK2 = [0.5, 1.0]\n"
        "[initial]\nrandom = { seed = 2, scale = 10.0 }\n"
        "[simulation]\nduration = 1.0\ndt = 0.01\noutput_dt = 0.5\n",
        encoding="utf-8",
    )
    proc = subprocess.run(
        [sys.executable, "-m", "shoal.cli", "simulate", str(scenario), "-o", "out", "-q"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=600,
    )
    assert (tmp_path / "out" / "result.nc").exists(), proc.stderr
    figures = {p.stem for p in (tmp_path / "out" / "figures").glob("*.png")}
    assert {"graph", "trajectories", "velocities", "snapshots"} <= figures, figures
    assert "not drawn" not in proc.stderr, proc.stderr


def test_the_closest_approach_of_a_large_fleet_is_the_brute_force_one():
    # above 200 agents a k-d tree (the pairwise route held N^2 distances: 0.8 GB at 10^4)
    from shoal.output.metrics import minimum_distance

    rng = np.random.default_rng(0)
    for n in (201, 700):
        p = rng.normal(size=(3, n, 2)) * 10.0
        best = (np.inf, 0, (0, 0))
        for k in range(3):
            d = np.linalg.norm(p[k][:, None] - p[k][None], axis=-1) + np.diag(np.full(n, np.inf))
            i, j = np.unravel_index(np.argmin(d), d.shape)
            if d[i, j] < best[0]:
                best = (float(d[i, j]), k, (int(min(i, j)), int(max(i, j))))
        assert minimum_distance(p) == (pytest.approx(best[0], rel=1e-15), best[1], best[2])


def test_a_library_warning_while_drawing_is_one_line_without_its_source_path(capsys):
    # matplotlib's layout engine warned on crowded figures with its own source path and
    # line (the figures were drawn outside the CLI's warning summary)
    import warnings

    from shoal.cli import common

    def draw():
        for _ in range(3):
            warnings.warn("constrained_layout not applied: axes sizes collapse", stacklevel=1)
        warnings.warn("figure links not drawn (MemoryError)", FigureWarning, stacklevel=1)
        warnings.warn("a library's deprecation", DeprecationWarning, stacklevel=1)
        return []

    with warnings.catch_warnings():  # Python's own default for a library's deprecation
        warnings.simplefilter("ignore", DeprecationWarning)
        written, failed = common._drawn(draw)
    err = capsys.readouterr().err
    assert written == [] and failed == ["figure links not drawn (MemoryError)"]
    lines = [line for line in err.splitlines() if line.strip()]
    assert lines == ["warning: constrained_layout not applied: axes sizes collapse (3 times)"]
    assert ".py" not in err and "deprecation" not in err  # Python's filters hide it
