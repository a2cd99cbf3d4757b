"""The ``shoal`` command line: a thin shell over the public functions.

Exit codes: 0 when every condition holds, 1 when a condition fails (reported with its
evidence), 2 for bad input (one line naming the key, no traceback).
"""

from __future__ import annotations

import contextlib
import errno
import importlib
import os
import shutil
import signal
import sys
import threading
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, TypeVar

import numpy as np
import typer
from rich.console import Console

from shoal.design import design
from shoal.design_table import print_design, print_gain_search
from shoal.errors import (
    DiskFullError,
    ScenarioError,
    ShoalError,
    Terminated,
    request_interrupt,
    request_termination,
    stop_requested,
)
from shoal.json_text import json_text
from shoal.scenario import load_scenario
from shoal.sim.integrators import INTEGRATORS, check_integrator_name
from shoal.text import for_terminal

T = TypeVar("T")

#: Exit codes, the same for every command.
_EXIT = (
    "Exit codes: 0 when every condition holds; 1 when one fails (reported with its "
    "evidence) or the run could not finish; 2 for bad input (one line naming what is "
    "wrong); 130 when interrupted."
)
_EPILOG_ROOT = (
    "\b\nExamples (start here):\n  shoal list\n  shoal init my-fleet.toml\n  shoal design my-fleet.toml\n"
    "  shoal simulate my-fleet.toml -o runs/my-fleet\n\n" + _EXIT
)
_EPILOG_LIST = "\b\nExample:\n  shoal list\n\n" + _EXIT
_EPILOG_INIT = "\b\nExample:\n  shoal init my-fleet.toml\n  shoal design my-fleet.toml\n\n" + _EXIT
_EPILOG_DESIGN = (
    "\b\nExamples:\n  shoal design paper-sim1\n  shoal design my-fleet.toml --json > cert.json\n"
    "  shoal design paper-sim1-at-sea --search-gains\n"
    "  shoal design my-remus-fleet.toml --fit slower.toml\n"
    "  shoal design my-fleet.toml --plot graph.png\n\n" + _EXIT
)
_EPILOG_SIMULATE = (
    "\b\nExamples:\n  shoal simulate paper-sim1 -o runs/sim1\n"
    "  shoal simulate survey-remus100 -o runs/survey --format netcdf,csv,mat --pdf\n\n" + _EXIT
)
_EPILOG_PLOT = (
    "\b\nExample:\n  shoal plot runs/sim1/result.nc -o runs/sim1/figures --force\n\n" + _EXIT
)
_EPILOG_ANIMATE = (
    "\b\nExample:\n  shoal animate runs/sim1/result.nc -o runs/sim1/fleet.gif\n\n" + _EXIT
)
_EPILOG_REPRODUCE = "\b\nExample:\n  shoal reproduce paper -o results/paper\n\n" + _EXIT
_EPILOG_SWEEP = (
    "\b\nExamples:\n  shoal sweep my-sweep.toml -o sweeps/gains\n"
    "  shoal sweep my-sweep.toml -o sweeps/gains --scheduler tcp://127.0.0.1:8786\n\n" + _EXIT
)

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    rich_markup_mode=None,
    help="Design, certify and simulate AUV formations.",
)
_out = Console()
_err = Console(stderr=True)


#: ``--quiet`` of the long commands.
Quiet = Annotated[bool, typer.Option("--quiet", "-q", metavar="", help="No progress on stderr.")]


#: ``--snapshots`` of simulate and plot.
Snapshots = Annotated[
    str | None,
    typer.Option(
        "--snapshots",
        metavar="T1,T2,...",
        help="Times of the snapshots figure (s), comma-separated; four over the last quarter "
        "by default.",
    ),
]


@contextlib.contextmanager
def _stage(label: str, quiet: bool) -> Any:
    """A spinner with ``label`` on stderr while the block runs (a terminal only, not quiet)."""
    if quiet or not _err.is_interactive:
        yield
        return
    with _err.status(f"{label} ...", spinner="dots"):
        yield


@contextlib.contextmanager
def _counted(label: str, quiet: bool) -> Any:
    """A progress bar on stderr, as the sweep's: yields ``progress(done, total)``."""
    if quiet or not _err.is_interactive:
        yield None
        return
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    columns = (label, BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(*columns, console=_err, transient=True) as bar:
        task = bar.add_task(label, total=None)

        def progress(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

        yield progress


def _print_version(value: bool) -> None:
    if value:
        from shoal._version import __version__

        _out.print(f"shoal {__version__}", highlight=False)
        raise typer.Exit(0)


@app.callback(epilog=_EPILOG_ROOT)
def _root(
    version: Annotated[
        bool,
        typer.Option(
            "--version", callback=_print_version, is_eager=True, metavar="",
            help="Print the version and exit.",
        ),
    ] = False,
) -> None:  # fmt: skip
    """shoal: design, certify and simulate time-varying formation control for AUV fleets."""


@app.command("list", epilog=_EPILOG_LIST)
def list_command() -> None:
    """List what shoal ships: scenarios, hulls, torpedoes, shapes, topologies, channels."""
    from shoal.formation.shapes import SHAPES
    from shoal.scenario import packaged_names, packaged_text, read_toml
    from shoal.scenario_registry import CHANNELS, VEHICLES
    from shoal.vehicles.hulls import HULLS
    from shoal.vehicles.torpedo import TORPEDOES

    lines = ["scenarios (shoal design NAME, shoal simulate NAME -o DIR):"]
    for name in packaged_names():
        about = read_toml(packaged_text(name), name).get("description", "")
        lines.append(f"  {name:<24} {about}")
    lines.append(f"vehicle models ([vehicle] model): {', '.join(VEHICLES)}")
    lines.append("hulls (model = 'auv3dof', parameters):")
    lines += [f"  {name:<24} {HULLS[name]().source}" for name in HULLS]
    lines.append("torpedoes (model = 'torpedo', parameters):")
    lines += [f"  {name:<24} {t.sources[0]}" for name, t in TORPEDOES.items()]
    lines.append(f"formation shapes ([formation] shape): {', '.join(SHAPES)}")
    lines.append(
        "topologies ([topology] kind): cycle (i hears i-1, 1 hears N), path (i hears i-1), "
        "star (all hear 1), complete, random, edges, adjacency"
    )
    lines.append(f"channels ([channel] kind): {', '.join(CHANNELS)}")
    for line in lines:
        _out.print(for_terminal(line), highlight=False, soft_wrap=True)


@app.command("init", epilog=_EPILOG_INIT)
def init_command(
    target: Annotated[Path, typer.Argument(help="The scenario file to write (.toml).")],
    force: Annotated[bool, typer.Option("--force", help="Overwrite it.", metavar="")] = False,
) -> None:
    """Write a commented scenario to start from: four vehicles, a rotating square, a ring."""
    from importlib import resources

    from shoal.io import atomic_write

    try:
        if target.suffix.lower() != ".toml":
            raise ScenarioError("target", f"expected a .toml file name, got {target.name!r}")
        _check_new_file(target, force, "target")
        text = (resources.files("shoal") / "templates" / "scenario.toml").read_text("utf-8")
        atomic_write(target, lambda tmp: tmp.write_text(text, encoding="utf-8"))
    except ShoalError as exc:
        raise _fail(exc) from None
    _out.print(
        f"wrote {for_terminal(target)}; next: shoal design {for_terminal(target)}", highlight=False
    )


def _fail(exc: ShoalError) -> typer.Exit:
    """Print ``exc`` as one line; exit 1 for a full disk (the input was fine), else 2."""
    _err.print(
        f"[bold red]error:[/] {for_terminal(_one_line(exc))}",
        markup=True,
        highlight=False,
        soft_wrap=True,
    )
    return typer.Exit(1 if isinstance(exc, DiskFullError) else 2)


@app.command("design", epilog=_EPILOG_DESIGN)
def design_command(
    scenario: Annotated[str, typer.Argument(help="Scenario file or packaged scenario name.")],
    as_json: Annotated[
        bool, typer.Option("--json", help="Print the certificate as JSON.", metavar="")
    ] = False,
    search_gains: Annotated[
        bool,
        typer.Option(
            "--search-gains",
            help="Also search the K2 that converges fastest over the scenario's channel "
            "(TDMA slots or one constant delay).",
        ),
    ] = False,
    center_decay: Annotated[
        tuple[float, float] | None,
        typer.Option(
            "--center-decay",
            metavar="SLOWEST FASTEST",
            help="With --search-gains, search K1 too: the centre's modes keep their "
            "frequencies and decay at a rate between SLOWEST and FASTEST (1/s).",
        ),
    ] = None,
    fit: Annotated[
        Path | None,
        typer.Option(
            "--fit",
            metavar="FILE",
            help="When the hulls cannot fly the formation, write the scenario slowed down "
            "(or else rescaled) until they can to FILE.",
        ),
    ] = None,
    force: Annotated[
        bool, typer.Option("--force", help="Overwrite the --fit or --plot file.", metavar="")
    ] = False,
    plot: Annotated[
        Path | None,
        typer.Option(
            "--plot",
            metavar="FILE",
            help="Draw the communication graph (who hears whom, roots marked) to FILE (.png, .pdf).",
        ),
    ] = None,
    quiet: Quiet = False,
) -> None:
    """Certify a scenario: spanning tree, Theorem 1 (feasibility, stability), Theorem 2 gains.

    A fleet of hulls also gets the capability check; when a demand exceeds a hull, the
    slow-down and the size scale at which every demand fits are searched and reported.
    Exit 0 when every condition holds, 1 when one fails (or --fit finds nothing that
    fits), 2 for bad input.
    """
    envelope = None
    try:
        if center_decay is not None and not search_gains:
            raise ScenarioError("--center-decay", "searches K1 with --search-gains only")
        sc = load_scenario(scenario)
        if fit is not None:
            _check_new_file(fit, force, "--fit")
        if plot is not None:
            if plot.suffix.lower() not in (".png", ".pdf"):
                raise ScenarioError("--plot", f"expected a .png or .pdf file, got {plot.name!r}")
            _check_new_file(plot, force, "--plot")
            _draw_graph(sc, plot)
        with _stage(f"designing {sc.name}", quiet):
            cert = design(sc)
        with _stage("searching the gains", quiet):
            found = _search_gains(sc, cert, center_decay) if search_gains else None
        with _stage("searching the slow-down and the size the hulls can fly", quiet):
            envelope = _envelope(sc, cert, fit)
    except ShoalError as exc:
        raise _fail(exc) from None
    if as_json:
        data = cert.to_dict()
        if found is not None:
            data["gain_search"] = found.to_dict()
        if envelope is not None and data.get("capability") is not None:
            data["capability"]["fit"] = envelope.as_json()
        sys.stdout.write(json_text(data) + "\n")
    else:
        print_design(cert, _out, _err)
        if found is not None:
            print_gain_search(found, _out)
        if envelope is not None:
            _err.print(
                f"[yellow]envelope:[/] {for_terminal(envelope.describe())}",
                highlight=False,
                soft_wrap=True,
            )
    if fit is not None and envelope is not None:
        if envelope.time_factor is None and envelope.size_factor is None:
            _err.print("no slow-down or size scale fits: nothing written", highlight=False)
            raise typer.Exit(1)
        _out.print(f"wrote {for_terminal(fit)}", highlight=False) if not as_json else None
    raise typer.Exit(0 if cert.ok else 1)


def _closest_allowed(sc: Any, given: float | None) -> float:
    """The distance under which ``simulate`` warns: given, two hull lengths, or 1 m."""
    if given is not None:
        return given
    length = getattr(getattr(sc.vehicle, "controller", None), "length", None)
    return 2.0 * length if length else 1.0


def _run_report(sc: Any, m: dict[str, Any]) -> list[str]:
    """The key metrics ``simulate`` prints: error, settling, closest approach, control."""
    settle = m.get("settling_time_1pct")
    lines = [
        f"{for_terminal(sc.name)}: simulated {m['final_time']:g} s in {m['wall_time']:.2f} s",
        f"  final error E = {m['final_error']:.3g}, from E(0) = {m['initial_error']:.3g}"
        + (
            f"; below 1 % of E(0) from t = {settle:g} s"
            if settle is not None and m["initial_error"] > 0
            else ""
        ),
        f"  closest approach {m['min_distance']:.3g} m (agents "
        f"{' and '.join(str(a) for a in m['min_distance_agents'])}, t = {m['min_distance_time']:g} s)",
        f"  peak control |u| = {m['peak_control']:.3g} m/s^2",
    ]
    if "saturation_fraction" in m:
        lines.append(
            f"  actuators saturated in {100 * m['saturation_fraction']:.1f} % of the samples"
        )
    return lines


def _snapshot_times(text: str | None) -> list[float] | None:
    """``--snapshots 10,20,30``: one to eight finite times (s), or None."""
    if text is None:
        return None
    try:
        times = [float(p) for p in text.split(",") if p.strip()]
    except ValueError:
        raise ScenarioError(
            "--snapshots", f"expected times in seconds, such as 10,20,30, got {text!r}"
        ) from None
    if not 1 <= len(times) <= 8 or not all(np.isfinite(times)) or min(times) < 0:
        raise ScenarioError("--snapshots", f"expected one to eight times >= 0 s, got {text!r}")
    return times


def _frame_size(text: str) -> tuple[int, int]:
    """``--size WxH`` as pixels: each side 100 to 4000."""
    parts = text.lower().split("x")
    if len(parts) != 2 or not all(p.strip().isdigit() for p in parts):
        raise ScenarioError(
            "--size", f"expected WIDTHxHEIGHT in pixels, such as 800x720, got {text!r}"
        )
    width, height = (int(p) for p in parts)
    if not (100 <= width <= 4000 and 100 <= height <= 4000):
        raise ScenarioError("--size", f"each side from 100 to 4000 pixels, got {text!r}")
    return width, height


def _draw_graph(sc: Any, target: Path) -> None:
    """The communication graph of ``sc`` into ``target``, atomically."""
    import matplotlib.pyplot as plt

    from shoal.graph_plot import graph_figure
    from shoal.io import atomic_write

    fig = graph_figure(sc.topology, f"{sc.name}: communication graph")
    fmt = target.suffix.lower().lstrip(".")
    atomic_write(target, lambda tmp: fig.savefig(tmp, format=fmt, dpi=150))
    plt.close(fig)


def _check_new_file(path: Path, force: bool, option: str) -> None:
    """Refuse, before the work, a file that ``--force`` may not replace (:mod:`shoal.io`)."""
    from shoal.io import check_new_file

    check_new_file(path, force, option)


def _envelope(sc: Any, cert: Any, target: Path | None) -> Any:
    """The fit of ``design`` when the capability check fails; writes ``target`` if given."""
    from shoal import fit as envelope
    from shoal.io import atomic_write
    from shoal.scenario import read_toml
    from shoal.toml_text import dumps

    if cert.capability is None or cert.capability.ok:
        if target is not None:
            raise ScenarioError("--fit", "the hulls already fly this formation: nothing to fit")
        return None
    data = read_toml(sc.source, sc.name)
    try:
        found = envelope.fit_envelope(data, sc, cert)
    except ScenarioError:
        if target is not None:
            raise
        return None
    if target is not None and (found.time_factor or found.size_factor):
        if found.time_factor is not None:
            values = envelope.time_scaled(data, sc, cert, found.time_factor)
            how = f"slowed down {found.time_factor:.4g} times"
        else:
            values = envelope.size_scaled(data, sc, found.size_factor)
            how = f"scaled {found.size_factor:.4g} times in size"
        values["name"] = f"{sc.name}-fitted"
        text = dumps(values, header=f"{sc.name}, {how} by shoal design --fit: every demand fits")
        atomic_write(target, lambda tmp: tmp.write_text(text, encoding="utf-8"))
    return found


def _search_gains(sc: Any, cert: Any, center_decay: tuple[float, float] | None) -> Any:
    """The gain search of ``design --search-gains`` (:mod:`shoal.gain_search`)."""
    from shoal.gain_search import search_scenario_gains

    return search_scenario_gains(sc, cert, center_decay)


def _warned(call: Callable[[], T]) -> T:
    """Run ``call``; print each kind of warning it raised as one line on stderr.

    A warning raised many times (a numpy overflow in every step of a run) is one line with
    its count, never a flood; the source path Python would print is left out.
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        value = call()
    _print_counted(caught)
    return value


def _print_counted(caught: list[warnings.WarningMessage]) -> None:
    """Each kind of recorded warning as one line, with how many times it was raised."""
    counts: dict[tuple[type, str], int] = {}
    for w in caught:
        key = (w.category, str(w.message))
        counts[key] = counts.get(key, 0) + 1
    for (category, message), count in counts.items():
        _print_warning(category, message, count)


def _drawn(call: Callable[[], list[Path]]) -> tuple[list[Path], list[str]]:
    """The figures ``call`` wrote, and one line for each it could not draw.

    Any other warning (matplotlib's layout engine on a crowded figure) is printed once per
    kind, as by :func:`_warned`, without the library's source path.
    """
    from shoal.plots import FigureWarning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        written = call()
    failed = [str(w.message) for w in caught if issubclass(w.category, FigureWarning)]
    _print_counted([w for w in caught if not issubclass(w.category, FigureWarning)])
    return written, failed


def _print_warning(category: type, message: str, count: int = 1) -> None:
    """One warning line on stderr: numpy's arithmetic warnings say they are numerical."""
    numerical = issubclass(category, RuntimeWarning) and "encountered in" in message
    text = f"numerical trouble: {message}" if numerical else message
    if count > 1:
        text += f" ({count} times)"
    _err.print(f"[bold yellow]warning:[/] {for_terminal(text)}", highlight=False, soft_wrap=True)


_SHOWN_WARNINGS: dict[tuple[type, str], int] = {}


def _show_warning(
    message: Warning | str, category: type[Warning], filename: str, lineno: int,
    file: Any = None, line: str | None = None,
) -> None:  # fmt: skip
    """``warnings.showwarning`` for the CLI: one line, no source path, once per kind."""
    key = (category, str(message))
    _SHOWN_WARNINGS[key] = _SHOWN_WARNINGS.get(key, 0) + 1
    if _SHOWN_WARNINGS[key] == 1:
        _print_warning(category, str(message))


@app.command("simulate", epilog=_EPILOG_SIMULATE)
def simulate_command(
    scenario: Annotated[str, typer.Argument(help="Scenario file or packaged scenario name.")],
    output: Annotated[Path, typer.Option("-o", "--output", metavar="DIR", help="Output folder.")],
    force: Annotated[
        bool, typer.Option("--force", help="Write into a non-empty folder.", metavar="")
    ] = False,
    formats: Annotated[
        str, typer.Option("--format", metavar="FORMATS", help="netcdf, csv, mat (comma-separated).")
    ] = "netcdf",
    integrator: Annotated[
        str | None,
        typer.Option("--integrator", metavar="NAME", help=f"{' or '.join(INTEGRATORS)}."),
    ] = None,
    pdf: Annotated[
        bool, typer.Option("--pdf", help="Also draw figures as PDF.", metavar="")
    ] = False,
    min_distance: Annotated[
        float | None,
        typer.Option(
            "--min-distance",
            metavar="METRES",
            min=0.0,
            help="Warn when two vehicles come closer (default: two hull lengths, or 1 m).",
        ),
    ] = None,
    snapshots: Snapshots = None,
    quiet: Quiet = False,
) -> None:
    """Simulate a scenario: DIR/result.nc, DIR/summary.json and DIR/figures/.

    Exit 0 when the run completes and the fleet holds its formation (a failed Theorem-1
    condition is a loud warning), 1 when the state diverged (the partial result is kept) or
    the formation is not reached or saturation dominates over the run's last quarter (a
    warning says which), 2 for bad input.
    """
    from shoal import io, metrics, plots
    from shoal.simulation import check_output_size, estimated_output_bytes, simulate

    try:
        kinds = io.parse_formats(formats)
        times = _snapshot_times(snapshots)
        if integrator is not None:
            check_integrator_name(integrator, "--integrator")
        sc = load_scenario(scenario)
        check_output_size(sc)
        folder = io.check_output_folder(output, force)
        with _stage(f"designing {sc.name}", quiet):
            cert = design(sc)
        with io.staged_folder(folder, force) as stage:
            # result.nc, and about three times as much again as CSV text
            needed = estimated_output_bytes(sc) * (1 + 3 * ("csv" in kinds) + ("mat" in kinds))
            io.check_free_space(stage, needed)
            start = time.perf_counter()
            with _stage(
                f"simulating {sc.name}: {sc.simulation.duration:g} s at dt = "
                f"{sc.simulation.dt:g} s, {sc.n_agents} vehicles",
                quiet,
            ):
                ds = _warned(lambda: simulate(sc, integrator=integrator, certificate=cert))
            elapsed = time.perf_counter() - start
            verdict = metrics.formation_verdict(
                ds, 0.0 if cert.capability is None else cert.capability.window_start
            )
            summary = {
                "design": cert.to_dict(),
                "metrics": metrics.summary(ds),
                "formation": verdict,
                "wall_time_s": elapsed,
            }
            summary["metrics"]["wall_time"] = elapsed
            with _stage("writing the result and drawing the figures", quiet):
                written = io.write_result_folder(ds, summary, stage, kinds)
                figures = ("png", "pdf") if pdf else ("png",)
                drawn, figures_failed = _drawn(
                    lambda: plots.save_figures(ds, stage / "figures", figures, times)
                )
                written += drawn
    except ShoalError as exc:
        raise _fail(exc) from None
    m = summary["metrics"]
    for line in _run_report(sc, m):
        _out.print(line, highlight=False, soft_wrap=True)
    closest = _closest_allowed(sc, min_distance)
    if m["min_distance"] < closest:
        pair = " and ".join(str(a) for a in m["min_distance_agents"])
        _err.print(
            f"[bold yellow]warning:[/] vehicles {pair} come within {m['min_distance']:.3g} m "
            f"of each other at t = {m['min_distance_time']:g} s (closer than "
            f"{closest:g} m)",
            highlight=False,
            soft_wrap=True,
        )
    _out.print(f"wrote {len(written)} files to {for_terminal(folder)}", highlight=False)
    for line in verdict["warnings"]:
        _err.print(
            f"[bold yellow]warning:[/] {for_terminal(line)}", highlight=False, soft_wrap=True
        )
    for line in figures_failed:
        _print_warning(UserWarning, f"{line}; the result files are written")
    raise typer.Exit(1 if m["partial"] or not verdict["held"] or figures_failed else 0)


@app.command("plot", epilog=_EPILOG_PLOT)
def plot_command(
    result: Annotated[Path, typer.Argument(help="A result.nc written by shoal simulate.")],
    output: Annotated[
        Path, typer.Option("-o", "--output", metavar="DIR", help="Folder for the figures.")
    ],
    force: Annotated[
        bool, typer.Option("--force", help="Write into a non-empty folder.", metavar="")
    ] = False,
    pdf: Annotated[
        bool, typer.Option("--pdf", help="Also draw figures as PDF.", metavar="")
    ] = False,
    snapshots: Snapshots = None,
    quiet: Quiet = False,
) -> None:
    """Redraw the figures of a saved result."""
    from shoal import io, plots

    try:
        ds = io.read_result(result)
        folder = io.check_output_folder(output, force)
        with io.staged_folder(folder, force) as stage, _stage("drawing the figures", quiet):
            written, failed = _drawn(
                lambda: plots.save_figures(
                    ds, stage, ("png", "pdf") if pdf else ("png",), _snapshot_times(snapshots)
                )
            )
    except ShoalError as exc:
        raise _fail(exc) from None
    _out.print(f"wrote {len(written)} figures to {for_terminal(folder)}", highlight=False)
    for line in failed:
        _print_warning(UserWarning, line)
    if failed:
        raise typer.Exit(1)


@app.command("animate", epilog=_EPILOG_ANIMATE)
def animate_command(
    result: Annotated[Path, typer.Argument(help="A result.nc written by shoal simulate.")],
    output: Annotated[
        Path, typer.Option("-o", "--output", metavar="FILE", help="The GIF to write.")
    ],
    force: Annotated[
        bool, typer.Option("--force", help="Overwrite an existing file.", metavar="")
    ] = False,
    frames: Annotated[
        int, typer.Option("--frames", min=2, max=2000, help="Frames in the GIF.")
    ] = 120,
    fps: Annotated[int, typer.Option("--fps", min=1, max=60, help="Frames per second.")] = 15,
    size: Annotated[
        str, typer.Option("--size", metavar="WxH", help="Frame size in pixels, such as 800x720.")
    ] = "800x720",
    quiet: Quiet = False,
) -> None:
    """An animated GIF (or MP4 where ffmpeg is) of the fleet with trails and the polygon."""
    from shoal import animation, io

    try:
        if output.suffix.lower() not in (".gif", ".mp4"):
            raise ScenarioError("-o", f"expected a .gif or .mp4 file name, got {output.name!r}")
        pixels = _frame_size(size)
        io.check_new_file(output, force, "-o")
        ds = io.read_result(result)
        with _stage(f"drawing {frames} frames", quiet):
            animation.animate(ds, output, frames=frames, fps=fps, size=pixels)
    except ShoalError as exc:
        raise _fail(exc) from None
    _out.print(f"wrote {for_terminal(output)}", highlight=False)


@app.command("reproduce", epilog=_EPILOG_REPRODUCE)
def reproduce_command(
    what: Annotated[str, typer.Argument(help="What to reproduce: 'paper'.")],
    output: Annotated[Path, typer.Option("-o", "--output", metavar="DIR", help="Output folder.")],
    force: Annotated[
        bool, typer.Option("--force", help="Write into a non-empty folder.", metavar="")
    ] = False,
    quiet: Quiet = False,
) -> None:
    """Reproduce the paper's three simulations, corrected and as printed, with REPORT.md."""
    from shoal import io
    from shoal.reproduce import reproduce_paper

    try:
        if what != "paper":
            raise ScenarioError("what", f"only 'paper' can be reproduced, got {what!r}")
        folder = io.check_output_folder(output, force)
        start = time.perf_counter()
        with io.staged_folder(folder, force) as stage:
            with _counted("reproducing the paper: runs", quiet) as progress:
                done = _warned(lambda: reproduce_paper(stage, progress=progress))
            report = folder / done.relative_to(stage)
    except ShoalError as exc:
        raise _fail(exc) from None
    _out.print(f"reproduced the paper in {time.perf_counter() - start:.1f} s", highlight=False)
    _out.print(f"report: {for_terminal(report)}", highlight=False)
    _out.print(f"figures: {for_terminal(folder)}/<scenario>/figures/", highlight=False)


@app.command("sweep", epilog=_EPILOG_SWEEP)
def sweep_command(
    sweep_file: Annotated[Path, typer.Argument(help="SWEEP.toml: base scenario and keys to vary.")],
    output: Annotated[Path, typer.Option("-o", "--output", metavar="DIR", help="Output folder.")],
    scheduler: Annotated[
        str | None,
        typer.Option("--scheduler", help="tcp://HOST:PORT of a running Dask scheduler."),
    ] = None,
    workers: Annotated[
        int | None,
        typer.Option("--workers", min=1, help="Local worker processes (default: one per core)."),
    ] = None,
    keep_results: Annotated[
        bool,
        typer.Option("--keep-results", help="Also write each run's NetCDF result.", metavar=""),
    ] = False,
    restart: Annotated[
        bool, typer.Option("--restart", help="Discard finished chunks and start over.", metavar="")
    ] = False,
    force: Annotated[
        bool,
        typer.Option("--force", help="Write into a folder that holds other files.", metavar=""),
    ] = False,
) -> None:
    """Run a parameter sweep: DIR/runs.csv, DIR/sweep.json and DIR/figures/.

    Re-running the same command resumes: finished chunks are skipped. Exit 0 when every
    run finished, 1 when some diverged or failed (each is a row), 2 for bad input.
    """
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeRemainingColumn,
    )

    from shoal.sweep.execute import Outcome, execute, finish
    from shoal.sweep.runner import METRICS
    from shoal.sweep.spec import load_sweep
    from shoal.sweep.store import open_folder

    if scheduler is not None and workers is not None:
        raise _fail(ScenarioError("--workers", "applies to the local cluster, not --scheduler"))
    if scheduler is not None and not scheduler.startswith(("tcp://", "tls://", "inproc://")):
        raise _fail(ScenarioError("--scheduler", f"expected tcp://HOST:PORT, got {scheduler!r}"))
    fresh = not output.exists()  # a folder this command makes is removed if nothing ran
    try:
        sweep = load_sweep(sweep_file)
        folder = open_folder(output, sweep.fingerprint, restart=restart, force=force)
    except ShoalError as exc:
        raise _fail(exc) from None
    # matplotlib takes about half a second to import: a thread does it while the sweep runs
    threading.Thread(target=importlib.import_module, args=("shoal.sweep_plots",)).start()
    columns = (
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("runs  {task.fields[rate]}"),
        TimeRemainingColumn(),
    )
    start = time.perf_counter()
    first: list[int] = []
    with Progress(*columns, console=_err, transient=False) as bar:
        task = bar.add_task("sweep", total=len(sweep.runs), rate="")

        def progress(done: int, total: int) -> None:
            if not first:
                first.append(done)
            spent = time.perf_counter() - start
            rate = (done - first[0]) / spent if spent > 0 else 0.0
            bar.update(task, completed=done, rate=f"{rate:.1f}/s" if rate else "")

        def write_outputs(outcome: Outcome) -> None:
            finish(sweep, folder, outcome, scheduler)
            from shoal import sweep_plots  # waits for the thread's import, if still going

            sweep_plots.sweep_figures(outcome.rows, sweep.keys, METRICS, folder.path / "figures")

        try:
            outcome = execute(
                sweep, folder, scheduler, workers, keep_results, progress, then=write_outputs
            )
        except ShoalError as exc:
            if fresh and not any(folder.chunk_folder.glob("*")):
                folder.release()
                shutil.rmtree(folder.path, ignore_errors=True)
            raise _fail(exc) from None
        except KeyboardInterrupt:
            _err.print("interrupted: finished chunks are saved; run the same command to resume")
            raise typer.Exit(130) from None
    counts = ", ".join(f"{n} {status}" for status, n in sorted(outcome.counts.items()))
    _out.print(
        f"{len(outcome.rows)} runs ({counts}) in {outcome.wall_seconds:.1f} s on "
        f"{outcome.workers} workers; {outcome.skipped_chunks} chunks were already done, "
        f"{outcome.computed_chunks} computed",
        highlight=False,
    )
    _out.print(f"wrote {for_terminal(folder.path / 'runs.csv')}", highlight=False)
    raise typer.Exit(0 if outcome.counts.get("ok", 0) == len(outcome.rows) else 1)


def _one_line(exc: BaseException) -> str:
    """An exception's message on one line (a multi-line message is joined with spaces)."""
    return " ".join(line.strip() for line in str(exc).splitlines() if line.strip())


def _quiet_unraisable(unraisable: Any) -> None:
    """Say nothing of a Ctrl-C or SIGTERM swallowed by a callback; the rest as Python does.

    The request is not lost: :func:`shoal.errors.raise_if_terminated` raises it again
    before any output is committed, and :func:`main` ends with 143.
    """
    if isinstance(unraisable.exc_value, (Terminated, KeyboardInterrupt)):
        return
    sys.__unraisablehook__(unraisable)


def _unexpected(exc: BaseException) -> int:
    """Report an exception that is not shoal's own in one line; return the exit code.

    A full disk is exit 1 (the run's input was fine); running out of memory is exit 1 with
    the advice to shrink the run; anything else is a bug in shoal (exit 70, EX_SOFTWARE),
    with its traceback only when ``SHOAL_DEBUG`` is set.
    """
    if os.environ.get("SHOAL_DEBUG"):
        import traceback

        traceback.print_exception(exc)
    if isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EDQUOT):
        _err.print(
            f"[bold red]error:[/] disk full: {for_terminal(_one_line(exc))}", highlight=False
        )
        return 1
    if isinstance(exc, MemoryError):
        _err.print(
            "[bold red]error:[/] out of memory: use fewer agents, a shorter run or a larger "
            "output_dt",
            highlight=False,
        )
        return 1
    _err.print(
        f"[bold red]error:[/] internal error (a bug in shoal; SHOAL_DEBUG=1 shows the "
        f"traceback): {type(exc).__name__}: {for_terminal(_one_line(exc))}",
        highlight=False,
        soft_wrap=True,
    )
    return 70


def main() -> None:
    """Entry point of the ``shoal`` console script.

    Once the command has finished and its output is flushed, the process ends with
    ``os._exit``: tearing down the interpreter's modules (sympy, scipy, matplotlib, dask)
    takes 0.3-0.6 s and does nothing that a finished command needs. Every file shoal
    writes is closed (and renamed into place) before its command returns.
    """
    signal.signal(signal.SIGTERM, request_termination)
    signal.signal(signal.SIGINT, request_interrupt)
    sys.unraisablehook = _quiet_unraisable
    warnings.showwarning = _show_warning
    try:
        app()
        code: object = 0
    except SystemExit as exc:
        code = exc.code
    except KeyboardInterrupt:
        _err.print("interrupted", highlight=False)
        code = 130
    except Terminated:
        _err.print("terminated", highlight=False)
        code = 143
    except Exception as exc:  # a last resort: one line, never a traceback
        code = _unexpected(exc)
    if code is None:
        code = 0
    stop = stop_requested()  # a signal whose exception a callback swallowed still counts
    if stop is Terminated and code != 143:
        _err.print("terminated", highlight=False)
        code = 143
    elif stop is KeyboardInterrupt and code not in (130, 143):
        _err.print("interrupted", highlight=False)
        code = 130
    elif not isinstance(code, int):  # sys.exit("message")
        print(code, file=sys.stderr)
        code = 1
    for (category, message), count in _SHOWN_WARNINGS.items():
        if count > 1:  # shown once when first raised; the count at the end
            _print_warning(category, f"{message} (raised {count} times in all)")
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):  # a closed pipe (| head) hears nothing
            stream.flush()
    os._exit(code)


if __name__ == "__main__":  # pragma: no cover
    main()
