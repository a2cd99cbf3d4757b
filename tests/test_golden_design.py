"""Every packaged scenario's ``shoal design --json`` equals the one before the layout work
(issue 22: "nothing else changes"). The golden files were written by the tree at commit
bc81379, before any module moved; a refactor that changes a number, a verdict or a note
fails here. Floats are compared to 1e-9 relative (1e-12 absolute): moving code must not
change any formula, while a reordered sum may move the last bits. The one block added since,
``resilience`` (issue 24), is checked on its own (tests/test_resilience_design.py) and left
out here; every other key must be exactly the golden file's.
"""

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from shoal.scenario.load import packaged_names

GOLDEN = Path(__file__).parent / "golden" / "design"


def same(got, want, where="$"):
    """Raise AssertionError naming the first place where ``got`` and ``want`` differ."""
    if isinstance(want, dict):
        assert isinstance(got, dict) and got.keys() == want.keys(), f"{where}: keys differ"
        for key in want:
            same(got[key], want[key], f"{where}.{key}")
    elif isinstance(want, list):
        assert isinstance(got, list) and len(got) == len(want), f"{where}: lengths differ"
        for k, (g, w) in enumerate(zip(got, want, strict=True)):
            same(g, w, f"{where}[{k}]")
    elif isinstance(want, float) and not isinstance(want, bool):
        assert isinstance(got, (int, float)), f"{where}: {got!r} is not a number"
        assert math.isclose(got, want, rel_tol=1e-9, abs_tol=1e-12), f"{where}: {got} != {want}"
    else:
        assert got == want, f"{where}: {got!r} != {want!r}"


def test_every_packaged_scenario_has_a_golden_file():
    assert sorted(p.stem for p in GOLDEN.glob("*.json")) == sorted(packaged_names())


@pytest.mark.parametrize("name", sorted(packaged_names()))
def test_the_design_of_a_packaged_scenario_is_unchanged(name):
    proc = subprocess.run(
        [sys.executable, "-m", "shoal.cli", "design", name, "--json"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode in (0, 1), proc.stderr
    got = json.loads(proc.stdout)
    assert "resilience" in got  # every design judges its single losses
    del got["resilience"]
    same(got, json.loads((GOLDEN / f"{name}.json").read_text()))
