"""``shoal sweep``: a parameter sweep on a local or remote Dask cluster."""

from __future__ import annotations

import importlib
import shutil
import threading
import time
from pathlib import Path
from typing import Annotated

import typer

from shoal.cli.common import _EPILOG_SWEEP, _err, _fail, _out, app
from shoal.errors import (
    ScenarioError,
    ShoalError,
)
from shoal.text import for_terminal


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
    connect_timeout: Annotated[
        float | None,
        typer.Option(
            "--connect-timeout",
            min=0.1,
            metavar="SECONDS",
            help="Seconds the --scheduler has to answer (default: 20).",
        ),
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

    from shoal.sweep.execute import CONNECT_SECONDS, execute
    from shoal.sweep.report import Outcome, finish
    from shoal.sweep.runner import METRICS, SAFETY_METRICS
    from shoal.sweep.spec import load_sweep
    from shoal.sweep.store import open_folder

    _check_cluster_options(scheduler, workers, connect_timeout)
    fresh = not output.exists()  # a folder this command makes is removed if nothing ran
    try:
        sweep = load_sweep(sweep_file)
        folder = open_folder(output, sweep.fingerprint, restart=restart, force=force)
    except ShoalError as exc:
        raise _fail(exc) from None
    # matplotlib takes about half a second to import: a thread does it while the sweep runs
    threading.Thread(target=importlib.import_module, args=("shoal.sweep.plots",)).start()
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
            from shoal.sweep import plots as sweep_plots

            metrics = [c for c in outcome.columns if c in METRICS or c in SAFETY_METRICS]
            sweep_plots.sweep_figures(outcome.rows, sweep.keys, metrics, folder.path / "figures")

        try:
            outcome = execute(
                sweep,
                folder,
                scheduler,
                workers,
                keep_results,
                progress,
                then=write_outputs,
                connect_seconds=connect_timeout or CONNECT_SECONDS,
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


def _check_cluster_options(
    scheduler: str | None, workers: int | None, connect_timeout: float | None
) -> None:
    """Refuse options that do not fit together (one line, exit 2), before any folder."""
    if scheduler is not None and workers is not None:
        raise _fail(ScenarioError("--workers", "applies to the local cluster, not --scheduler"))
    if connect_timeout is not None and scheduler is None:
        raise _fail(ScenarioError("--connect-timeout", "applies to --scheduler"))
    if scheduler is not None and not scheduler.startswith(("tcp://", "tls://", "inproc://")):
        raise _fail(ScenarioError("--scheduler", f"expected tcp://HOST:PORT, got {scheduler!r}"))
