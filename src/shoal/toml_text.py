"""Plain values written back as TOML text (what ``shoal design --fit`` writes).

The standard library reads TOML but does not write it; scenario files hold only strings,
booleans, finite numbers, lists and tables, which this writes so that ``tomllib`` reads the
same values back.
"""

from __future__ import annotations

import json
import math
import numbers
from typing import Any

from shoal.errors import ShoalError
from shoal.text import plain


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        value = float(value)
        if not math.isfinite(value):
            raise ShoalError(f"cannot write {value!r} as a TOML number")
        return repr(value)
    if isinstance(value, str):
        return _string(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_value(v)}" for k, v in value.items()) + " }"
    raise ShoalError(f"cannot write a {type(value).__name__} as TOML")


def _string(text: str) -> str:
    """A TOML basic string: JSON's escapes are TOML's, and DEL (raw in JSON) is escaped."""
    return json.dumps(text, ensure_ascii=False).replace("\x7f", "\\u007f")


def _key(key: str) -> str:
    bare = key and all(c.isascii() and (c.isalnum() or c in "-_") for c in key)
    return key if bare else _string(key)


def _table(path: list[str], table: dict[str, Any], out: list[str]) -> None:
    scalars = {k: v for k, v in table.items() if not isinstance(v, dict)}
    tables = {k: v for k, v in table.items() if isinstance(v, dict)}
    if path and (scalars or not tables):
        out.append(f"\n[{'.'.join(_key(p) for p in path)}]")
    for key, value in scalars.items():
        out.append(f"{_key(key)} = {_value(value)}")
    for key, value in tables.items():
        _table([*path, key], value, out)


def dumps(data: dict[str, Any], header: str = "") -> str:
    """TOML text of ``data`` (nested dicts are tables); ``header`` lines become comments.

    Parameters
    ----------
    data : dict
        Strings, booleans, finite numbers, lists and dicts.
    header : str
        Text put first, each line as a ``#`` comment.
    """
    # a comment may hold no control character but tab: they are written as escapes
    out = [f"# {plain(line)}".rstrip() for line in header.splitlines()]
    _table([], data, out)
    return "\n".join(out).lstrip("\n") + "\n"
