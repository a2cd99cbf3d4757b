"""JSON that every reader accepts: numpy values made plain, NaN and infinities as null.

Python's ``json`` writes ``NaN`` and ``Infinity`` tokens, which are not JSON (RFC 8259):
``jq``, JavaScript and most other readers refuse the whole document. Every JSON document
shoal writes for a person or a program goes through :func:`json_ready` and is dumped with
``allow_nan=False``, so a token like that is a bug found at once, not a file nobody reads.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np


def json_ready(value: Any) -> Any:
    """``value`` with numpy scalars and arrays made plain and non-finite floats as None.

    Parameters
    ----------
    value : Any
        Dicts, lists, tuples, numbers, strings, numpy values, nested.
    """
    if isinstance(value, dict):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_ready(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_ready(value.tolist())
    if isinstance(value, np.generic):
        return json_ready(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def json_text(value: Any, indent: int | None = 2) -> str:
    """``value`` as strict JSON text (:func:`json_ready`, then ``allow_nan=False``).

    Parameters
    ----------
    value : Any
        What to write.
    indent : int or None
        As for :func:`json.dumps`.
    """
    return json.dumps(json_ready(value), indent=indent, allow_nan=False)
