"""How a generated loop is compiled: twice (serial and parallel), under a name numba's cache can trust.

numba keys its on-disk cache by a function's name and its own file's time stamp;
:func:`compile_twice` gives each copy its own name and rebinds the globals it calls (the
vehicle's and the channel's twins), and :func:`sources_digest` makes that name change
whenever a file the loop inlines changes.
"""

from __future__ import annotations

import hashlib
import types
from pathlib import Path
from typing import Any

from numba import njit


def compile_twice(
    source: Any,
    name: str,
    bindings: dict[str, Any] | None = None,
    variants: dict[str, tuple[Any, Any]] | None = None,
) -> tuple:
    """``source`` compiled under its own names, on one core and spread over the cores.

    One source, two machine codes (``prange`` runs as ``range`` on one core); distinct
    names keep numba's on-disk caches apart. ``bindings`` replace globals of ``source``
    (the vehicle's and channel's functions) in both copies, ``variants`` one value in the
    serial copy and another in the parallel one (a function compiled twice itself).
    Returns (serial, parallel).

    Parameters
    ----------
    source : function
        A Python function whose globals name the numba functions it calls.
    name : str
        The generated functions' name (numba's cache is keyed by it).
    bindings : dict, optional
        Globals to rebind in the copies (the vehicle's and the channel's functions).
    variants : dict, optional
        Globals to rebind to (serial copy's value, parallel copy's value).
    """
    copies = []
    for index, (suffix, parallel) in enumerate((("serial", False), ("parallel", True))):
        namespace = dict(source.__globals__)
        namespace.update(bindings or {})
        namespace.update({key: pair[index] for key, pair in (variants or {}).items()})
        qualname = f"{name}_{suffix}"
        func = types.FunctionType(source.__code__, namespace, qualname, source.__defaults__)
        func.__qualname__ = qualname
        func.__doc__ = source.__doc__
        copies.append(njit(cache=True, nogil=True, parallel=parallel)(func))
    return copies[0], copies[1]


def sources_digest(functions: tuple, files: tuple[str, ...] = ()) -> str:
    """A digest of the files of ``functions``, of the compiled functions they call, and of ``files``.

    ``functions`` are numba functions or None.

    numba keys a cached function by its own file's time stamp only: the generated loop
    lives in shoal/sim/compiled_rk4.py, so a change to a vehicle's or a channel's file (a constant, an
    equation) would leave a stale loop in the cache. The digest in the loop's name makes
    such a change a new name, compiled afresh.

    Parameters
    ----------
    functions : tuple
        The numba functions the loop inlines (None entries are skipped).
    files : tuple of str
        Further files whose text the loop depends on.
    """
    digest = hashlib.sha1(usedforsecurity=False)
    seen: set[str] = set()
    pending = list(functions)
    while pending:  # the functions and the compiled functions they call, file by file
        function = pending.pop()
        python = getattr(function, "py_func", function)
        source = getattr(python, "__code__", None)
        if source is None:
            continue
        called = getattr(python, "__globals__", {})
        pending += [called[n] for n in source.co_names if hasattr(called.get(n), "py_func")]
        if source.co_filename in seen:
            continue
        seen.add(source.co_filename)
        try:
            digest.update(Path(source.co_filename).read_bytes())
        except OSError:  # no file (an interactive definition): its name is enough
            digest.update(source.co_filename.encode())
        digest.update(source.co_name.encode())
    for name in files:
        digest.update(Path(name).read_bytes())
    return digest.hexdigest()[:10]
