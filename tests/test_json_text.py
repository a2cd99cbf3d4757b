"""Strict JSON (issue 21: ``shoal design --json`` printed NaN and Infinity tokens)."""

import json
import math

import numpy as np
import pytest

from shoal.json_text import json_ready, json_text


def _strict(text):
    def refuse(token):
        raise ValueError(f"not JSON: {token}")

    return json.loads(text, parse_constant=refuse)


def test_non_finite_numbers_become_null_and_numpy_values_plain():
    data = {
        "margin": math.inf,
        "rate": np.float64(np.nan),
        "roots": np.array([1.5, -np.inf]),
        "count": np.int64(3),
        "nested": ({"x": -math.inf},),
        7: "key made a string",
    }
    out = _strict(json_text(data))
    assert out == {
        "margin": None,
        "rate": None,
        "roots": [1.5, None],
        "count": 3,
        "nested": [{"x": None}],
        "7": "key made a string",
    }
    assert json_ready([np.float32(0.25)]) == [0.25]


def test_a_value_json_cannot_hold_is_refused_not_written():
    with pytest.raises(TypeError):
        json_text({"what": object()})
