"""The scripts of examples/ run as a user runs them, each in a fresh process (issue 14)."""

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = sorted((Path(__file__).parent.parent / "examples").glob("*.py"))


def test_there_are_the_four_documented_examples():
    names = {p.stem for p in EXAMPLES}
    assert {"fleet_from_python", "custom_formation", "gain_sweep", "plot_saved_result"} <= names


@pytest.mark.parametrize("script", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_an_example_runs_and_says_what_it_found(script, tmp_path):
    proc = subprocess.run(
        [sys.executable, str(script), str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    if script.stem == "fleet_from_python":
        assert (
            "achievable: True" in out
            and len(list((tmp_path / "fleet_from_python").glob("*.png"))) >= 4
        )
        final = float(out.split("final formation error ")[1].split()[0])
        assert final < 1e-6
    elif script.stem == "custom_formation":
        assert "feasible: True" in out and "stable: True" in out
        assert float(out.split("final formation error ")[1].split()[0]) < 1e-4
    elif script.stem == "gain_sweep":
        settle = [float(line.split("t = ")[1].split()[0]) for line in out.splitlines()]
        assert len(settle) == 5 and settle == sorted(
            settle, reverse=True
        )  # faster modes settle sooner
    elif script.stem == "plot_saved_result":
        assert (tmp_path / "plot_saved_result" / "east.png").stat().st_size > 10_000
        assert (tmp_path / "plot_saved_result" / "figures" / "trajectories.png").is_file()
