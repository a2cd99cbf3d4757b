"""``shoal simulate``: design, run, write the result and draw the figures."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import typer

from shoal.cli.common import (
    _EPILOG_SIMULATE,
    Force,
    Formats,
    Pdf,
    Quiet,
    Snapshots,
    _drawn,
    _err,
    _fail,
    _out,
    _print_warning,
    _snapshot_times,
    _stage,
    _warned,
    app,
)
from shoal.errors import (
    ShoalError,
)
from shoal.mission.design import design
from shoal.scenario.load import load_scenario
from shoal.sim.integrators import INTEGRATORS, check_integrator_name
from shoal.text import for_terminal


@app.command("simulate", epilog=_EPILOG_SIMULATE)
def simulate_command(
    scenario: Annotated[str, typer.Argument(help="Scenario file or packaged scenario name.")],
    output: Annotated[Path, typer.Option("-o", "--output", metavar="DIR", help="Output folder.")],
    force: Force = False,
    formats: Formats = "netcdf",
    integrator: Annotated[
        str | None,
        typer.Option("--integrator", metavar="NAME", help=f"{' or '.join(INTEGRATORS)}."),
    ] = None,
    pdf: Pdf = False,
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
    warning says which), or, with a [safety] table, two vehicles come closer than its
    distance once clear of it or the filter holds vehicles in a deadlock; 2 for bad input.
    """
    from shoal.mission.simulation import check_output_size, simulate
    from shoal.output import result_files

    try:
        kinds = result_files.parse_formats(formats)
        times = _snapshot_times(snapshots)
        if integrator is not None:
            check_integrator_name(integrator, "--integrator")
        sc = load_scenario(scenario)
        check_output_size(sc)
        written = run_and_write(
            sc,
            output,
            force,
            kinds,
            pdf,
            times,
            quiet,
            lambda cert: simulate(sc, integrator=integrator, certificate=cert),
        )
    except ShoalError as exc:
        raise _fail(exc) from None
    raise typer.Exit(report(sc, written, min_distance))


@dataclass(frozen=True)
class Written:
    """What :func:`run_and_write` did.

    Attributes
    ----------
    folder : pathlib.Path
        The output folder.
    summary : dict
        ``summary.json``'s content.
    files : list of pathlib.Path
        Every file written.
    figures_failed : list of str
        The figures that could not be drawn, one line each.
    """

    folder: Path
    summary: dict[str, Any]
    files: list[Path]
    figures_failed: list[str]


def run_and_write(
    sc: Any,
    output: Path,
    force: bool,
    kinds: list[str],
    pdf: bool,
    times: Any,
    quiet: bool,
    produce: Callable[[Any], Any],
    extra: Callable[[], dict[str, Any]] | None = None,
) -> Written:
    """Design ``sc``, run ``produce(design)`` into a staged folder, write it all there.

    The result files (``kinds``), ``summary.json`` (with ``extra()``'s blocks added) and the
    figures, as ``simulate`` writes them; the folder appears whole or not at all.

    Parameters
    ----------
    sc : Scenario
    output : pathlib.Path
        The folder.
    force : bool
        Replace a folder that has files.
    kinds : list of str
        The result formats.
    pdf : bool
        Also draw the figures as PDF.
    times : object
        The snapshot times of the figures (``--snapshots``).
    quiet : bool
        No progress on stderr.
    produce : callable
        The run: the design in, the result Dataset out.
    extra : callable, optional
        More blocks for ``summary.json``.
    """
    from shoal.mission.simulation import estimated_output_bytes
    from shoal.output import figure_files, io, metrics, result_files, safety_summary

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
            ds = _warned(lambda: produce(cert))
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
        if "safety_active" in ds:
            summary["safety"] = safety_summary.safety_summary(ds, verdict["held"])
        if extra is not None:
            summary.update(extra())
        with _stage("writing the result and drawing the figures", quiet):
            written = result_files.write_result_folder(ds, summary, stage, kinds)
            figures = ("png", "pdf") if pdf else ("png",)
            drawn, figures_failed = _drawn(
                lambda: figure_files.save_figures(ds, stage / "figures", figures, times)
            )
            written += drawn
    return Written(folder, summary, written, figures_failed)


def report(sc: Any, written: Written, min_distance: float | None) -> int:
    """Print what a run did and every warning; the exit code (0, or 1 for a failed run).

    Parameters
    ----------
    sc : Scenario
    written : Written
        What :func:`run_and_write` did.
    min_distance : float or None
        ``--min-distance`` (two hull lengths, or 1 m, when None).
    """
    summary, verdict = written.summary, written.summary["formation"]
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
    _out.print(
        f"wrote {len(written.files)} files to {for_terminal(written.folder)}", highlight=False
    )
    for line in verdict["warnings"]:
        _err.print(
            f"[bold yellow]warning:[/] {for_terminal(line)}", highlight=False, soft_wrap=True
        )
    for line in written.figures_failed:
        _print_warning(UserWarning, f"{line}; the result files are written")
    for line in _safety_warnings(summary.get("safety")):
        _err.print(f"[bold yellow]warning:[/] {line}", highlight=False, soft_wrap=True)
    unsafe = _safety_failures(summary.get("safety"))
    for line in unsafe:
        _err.print(f"[bold red]unsafe:[/] {line}", highlight=False, soft_wrap=True)
    failed = m["partial"] or not verdict["held"] or written.figures_failed or unsafe
    return 1 if failed else 0


def _safety_warnings(block: dict[str, Any] | None) -> list[str]:
    """The guarantee's assumptions a filtered run broke, one line each."""
    if block is None:
        return []
    out = []
    if not block.get("tracking_bound_held", True):
        out.append(
            f"a hull strayed {block['max_tracking_error']:.3g} m from its reference, past the "
            f"{block['tracking_bound']:g} m the margin was made for: the guarantee does not hold"
        )
    if not block["speed_bound_held"]:
        out.append(
            f"a vehicle reached {block['max_speed']:.3g} m/s, past the speed bound "
            f"{block['speed_bound']:.3g} m/s the sensing range was made for"
        )
    if block["uncovered_steps"] or block["overflow_steps"]:
        out.append(
            f"at {block['uncovered_steps']} steps two squeezed vehicles' pair was nobody's, "
            f"and at {block['overflow_steps']} a vehicle sensed more pairs than it keeps: "
            f"the guarantee does not cover them"
        )
    return out


def _safety_failures(block: dict[str, Any] | None) -> list[str]:
    """A filtered run's violations and deadlock, one line each (none without a filter)."""
    if block is None:
        return []
    out = []
    if block["violations"]:
        out.append(
            f"{block['violations']} output times after t = {block['clear_time']} s with two "
            f"vehicles closer than {block['distance']:g} m (least {block['min_distance']:.4g} m)"
            if block["clear_time"] is not None
            else f"the vehicles never clear the distance {block['distance']:g} m"
        )
    if block["deadlock"] is not None:
        vehicles = ", ".join(str(v) for v in block["deadlock"]["vehicles"])
        out.append(
            f"deadlock: the filter holds vehicles {vehicles} short of the formation since "
            f"t = {block['deadlock']['since']:g} s"
        )
    return out


def _closest_allowed(sc: Any, given: float | None) -> float:
    """The distance under which ``simulate`` warns: given, two hull lengths, or 1 m."""
    if given is not None:
        return given
    hull = sc.vehicle.hull
    return 2.0 * hull.length if hull is not None and hull.length else 1.0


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
