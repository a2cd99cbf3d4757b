"""The ``shoal`` console script: signals, the last-resort error line, the exit code."""

from __future__ import annotations

import contextlib
import errno
import os
import signal
import sys
import warnings
from typing import Any

from shoal.cli.common import _SHOWN_WARNINGS, _err, _one_line, _print_warning, _show_warning, app
from shoal.errors import (
    Terminated,
    request_interrupt,
    request_termination,
    stop_requested,
)
from shoal.text import for_terminal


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
