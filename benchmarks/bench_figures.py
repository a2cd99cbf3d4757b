"""Benchmark: figures never cost more than the simulation (issue 21).

The steps of `shoal simulate` for a 10^4- and a 10^5-agent directed ring, each timed in
this process: the simulation, then writing result.nc and summary.json, then drawing every
figure. The target: result and figures within twice the simulation's time (ratio <= 2). Then the communication-graph
figure alone at both sizes, in this process (the drawing is one decimated collection, so
10^5 costs a small multiple of 10^4, not 100x).

Before the fix a 10^4 ring hung for more than 150 s inside the graph figure (one annotation
per edge over a dense N x N array) and a 10^5 ring lost its result to "out of memory".

Usage: python benchmarks/bench_figures.py
"""

from __future__ import annotations

import io
import json
import tempfile
import time
from pathlib import Path

from shoal import graph
from shoal.output.graph_plot import graph_figure

SCENARIO = """
name = "ring"
[topology]
kind = "cycle"
agents = {agents}
[formation]
parameters = {{ R = 50.0, w = 0.05 }}
position = ["R*cos(w*t + 2*pi*(i-1)/N)", "R*sin(w*t + 2*pi*(i-1)/N)"]
[gains]
K1 = [-2.0, -1.2]
K2 = [0.5, 1.0]
[initial]
random = {{ seed = 2, scale = 10.0 }}
[simulation]
duration = {duration}
dt = 0.01
output_dt = 0.5
"""


def simulate_row(agents: int, duration: float) -> dict[str, float]:
    """Design, simulate, write and draw, as `shoal simulate` does, each step timed."""
    import shoal
    from shoal.output import figure_files, metrics, result_files
    from shoal.scenario.load import load_scenario

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "ring.toml"
        path.write_text(SCENARIO.format(agents=agents, duration=duration), encoding="utf-8")
        scenario = load_scenario(path)
    certificate = shoal.design(scenario)
    start = time.perf_counter()
    ds = shoal.simulate(scenario, certificate=certificate)
    simulation = time.perf_counter() - start
    summary = {"design": certificate.to_dict(), "metrics": metrics.summary(ds)}
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        result_files.write_result_folder(ds, summary, Path(tmp), ())
        written = time.perf_counter() - start
        start = time.perf_counter()
        figures = figure_files.save_figures(ds, Path(tmp) / "figures")
        drawn = time.perf_counter() - start
    return {
        "agents": agents,
        "simulation_s": simulation,
        "write_s": written,
        "figures_s": drawn,
        "figures": len(figures),
        "ratio": (written + drawn) / simulation,
    }


def graph_figure_seconds(agents: int) -> float:
    start = time.perf_counter()
    graph_figure(graph.cycle(agents)).savefig(io.BytesIO(), format="png", dpi=60)
    return time.perf_counter() - start


def main() -> None:
    rows = [simulate_row(10_000, 20.0), simulate_row(100_000, 4.0)]
    print(f"{'agents':>8} {'simulate s':>11} {'write s':>8} {'figures s':>10} {'ratio':>6}")
    for r in rows:
        print(
            f"{r['agents']:>8} {r['simulation_s']:>11.2f} {r['write_s']:>8.2f} "
            f"{r['figures_s']:>10.2f} {r['ratio']:>6.2f}  ({r['figures']} figures)"
        )
    graph_s = {n: graph_figure_seconds(n) for n in (10_000, 100_000)}
    print(
        f"graph figure: 10^4 {graph_s[10_000]:.2f} s, 10^5 {graph_s[100_000]:.2f} s "
        f"({graph_s[100_000] / graph_s[10_000]:.1f}x for 10x the agents)"
    )
    print(json.dumps({"simulate": rows, "graph_figure_s": graph_s}))


if __name__ == "__main__":
    main()
