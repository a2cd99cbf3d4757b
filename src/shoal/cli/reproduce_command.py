"""``shoal reproduce paper``: the paper's simulations and REPORT.md."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer

from shoal.cli.common import _EPILOG_REPRODUCE, Force, Quiet, _counted, _fail, _out, _warned, app
from shoal.errors import (
    ScenarioError,
    ShoalError,
)
from shoal.text import for_terminal


@app.command("reproduce", epilog=_EPILOG_REPRODUCE)
def reproduce_command(
    what: Annotated[str, typer.Argument(help="What to reproduce: 'paper'.")],
    output: Annotated[Path, typer.Option("-o", "--output", metavar="DIR", help="Output folder.")],
    force: Force = False,
    quiet: Quiet = False,
) -> None:
    """Reproduce the paper's three simulations, corrected and as printed, with REPORT.md."""
    from shoal.output import io
    from shoal.reproduce.paper import reproduce_paper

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
