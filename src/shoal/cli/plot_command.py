"""``shoal plot``: the figures of a saved result."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from shoal.cli.common import (
    _EPILOG_PLOT,
    Force,
    Pdf,
    Quiet,
    Snapshots,
    _drawn,
    _fail,
    _out,
    _print_warning,
    _snapshot_times,
    _stage,
    app,
)
from shoal.errors import (
    ShoalError,
)
from shoal.text import for_terminal


@app.command("plot", epilog=_EPILOG_PLOT)
def plot_command(
    result: Annotated[Path, typer.Argument(help="A result.nc written by shoal simulate.")],
    output: Annotated[
        Path, typer.Option("-o", "--output", metavar="DIR", help="Folder for the figures.")
    ],
    force: Force = False,
    pdf: Pdf = False,
    snapshots: Snapshots = None,
    quiet: Quiet = False,
) -> None:
    """Redraw the figures of a saved result."""
    from shoal.output import figure_files, io

    try:
        ds = io.read_result(result)
        folder = io.check_output_folder(output, force)
        with io.staged_folder(folder, force) as stage, _stage("drawing the figures", quiet):
            written, failed = _drawn(
                lambda: figure_files.save_figures(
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
