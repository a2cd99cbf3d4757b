"""What every command shares: the app, the consoles, the options, errors and warnings.

Exit codes: 0 when every condition holds, 1 when a condition fails (reported with its
evidence), 2 for bad input (one line naming the key, no traceback).
"""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, TypeVar

import numpy as np
import typer
from rich.console import Console

from shoal.errors import (
    DiskFullError,
    ScenarioError,
    ShoalError,
)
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


#: ``--force`` of the commands that write a folder.
Force = Annotated[bool, typer.Option("--force", help="Write into a non-empty folder.", metavar="")]

#: ``--format`` of the commands that write a run's result files.
Formats = Annotated[
    str, typer.Option("--format", metavar="FORMATS", help="netcdf, csv, mat (comma-separated).")
]

#: ``--pdf`` of the commands that draw a run's figures.
Pdf = Annotated[bool, typer.Option("--pdf", help="Also draw figures as PDF.", metavar="")]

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
            "--version",
            callback=_print_version,
            is_eager=True,
            metavar="",
            help="Print the version and exit.",
        ),
    ] = False,
) -> None:
    """shoal: design, certify and simulate time-varying formation control for AUV fleets."""


def _fail(exc: ShoalError) -> typer.Exit:
    """Print ``exc`` as one line; exit 1 for a full disk (the input was fine), else 2."""
    _err.print(
        f"[bold red]error:[/] {for_terminal(_one_line(exc))}",
        markup=True,
        highlight=False,
        soft_wrap=True,
    )
    return typer.Exit(1 if isinstance(exc, DiskFullError) else 2)


def _one_line(exc: BaseException) -> str:
    """An exception's message on one line (a multi-line message is joined with spaces)."""
    return " ".join(line.strip() for line in str(exc).splitlines() if line.strip())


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

    Any other user or runtime warning (matplotlib's layout engine on a crowded figure) is
    printed once per kind with its count, as by :func:`_warned`, without the library's
    source path; deprecation warnings keep Python's filters (a user does not see them).
    """
    from shoal.output.figure_sampling import FigureWarning

    with warnings.catch_warnings(record=True) as caught:
        for category in (UserWarning, RuntimeWarning):  # FigureWarning is a UserWarning
            warnings.simplefilter("always", category)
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
    message: Warning | str,
    category: type[Warning],
    filename: str,
    lineno: int,
    file: Any = None,
    line: str | None = None,
) -> None:
    """``warnings.showwarning`` for the CLI: one line, no source path, once per kind."""
    key = (category, str(message))
    _SHOWN_WARNINGS[key] = _SHOWN_WARNINGS.get(key, 0) + 1
    if _SHOWN_WARNINGS[key] == 1:
        _print_warning(category, str(message))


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


def _check_new_file(path: Path, force: bool, option: str) -> None:
    """Refuse, before the work, a file that ``--force`` may not replace (:mod:`shoal.output.io`)."""
    from shoal.output.io import check_new_file

    check_new_file(path, force, option)
