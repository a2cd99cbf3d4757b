"""``shoal sitl``: the fleet as processes over UDP, written as ``simulate`` writes a run."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from shoal.cli.common import (
    _EXIT,
    Force,
    Formats,
    Pdf,
    Quiet,
    Snapshots,
    _fail,
    _snapshot_times,
    app,
)
from shoal.cli.simulate_command import report, run_and_write
from shoal.errors import ShoalError
from shoal.scenario.load import load_scenario

_EPILOG_SITL = (
    "\b\nExamples:\n  shoal sitl fleet.toml -o runs/sitl\n"
    "  shoal sitl fleet.toml -o runs/sitl-kill --kill 3@20 --fuzz 50\n\n" + _EXIT
)


@app.command("sitl", epilog=_EPILOG_SITL)
def sitl_command(
    scenario: Annotated[str, typer.Argument(help="Scenario file or packaged scenario name.")],
    output: Annotated[Path, typer.Option("-o", "--output", metavar="DIR", help="Output folder.")],
    force: Force = False,
    formats: Formats = "netcdf",
    kill: Annotated[
        list[str] | None,
        typer.Option("--kill", metavar="K@T", help="End vehicle K's process at T s (repeatable)."),
    ] = None,
    fuzz: Annotated[
        float,
        typer.Option("--fuzz", metavar="RATE", help="Garbage datagrams per second to every port."),
    ] = 0.0,
    realtime: Annotated[
        float | None,
        typer.Option("--realtime", metavar="FACTOR", help="Keep to the wall clock, FACTOR x."),
    ] = None,
    silence: Annotated[
        float | None,
        typer.Option(
            "--silence",
            metavar="SECONDS",
            min=0.0,
            help="Leave a neighbour out after this long without a frame (default: half a "
            "period over ideal links, never over TDMA).",
        ),
    ] = None,
    pdf: Pdf = False,
    snapshots: Snapshots = None,
    quiet: Quiet = False,
) -> None:
    """Run the fleet as processes, one per vehicle, and a sea: DIR as ``simulate`` writes it.

    Every vehicle runs the certified controller (shoal.runtime.Agent) in a process of its
    own and talks to the sea over UDP on 127.0.0.1: the sea integrates the hulls and carries
    the frames under the scenario's channel. Needs a [controller] period. Exit codes as
    ``simulate``'s; 1 also when a vehicle's process fails.
    """
    from shoal.mission.simulation import check_output_size
    from shoal.output import result_files
    from shoal.runtime.sitl import check_sitl, parse_kill, run_sitl
    from shoal.runtime.udp import SitlError

    record: dict[str, Any] = {}
    try:
        kinds = result_files.parse_formats(formats)
        times = _snapshot_times(snapshots)
        kills = [parse_kill(text) for text in kill or []]
        sc = check_sitl(load_scenario(scenario), kills, fuzz, realtime)
        check_output_size(sc)

        def produce(cert: Any) -> Any:
            ds, got = run_sitl(scenario, sc, cert, kills, fuzz, realtime, silence)
            record.update(got)
            return ds

        written = run_and_write(
            sc, output, force, kinds, pdf, times, quiet, produce, lambda: {"sitl": record}
        )
    except SitlError as exc:
        _fail(exc)
        raise typer.Exit(1) from None
    except ShoalError as exc:
        raise _fail(exc) from None
    raise typer.Exit(report(sc, written, None))
