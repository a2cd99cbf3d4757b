"""The memory of a run is counted before it runs (issue 21: a delay channel's history grew
as steps x N to 4.9 GB for 100 agents over 15,000 s, and a longer run died after its work)."""

import resource
import subprocess
import sys

import pytest

import shoal
from shoal.mission import run_memory
from shoal.scenario.load import parse_scenario

FLEET = """name = "hundred"
dimension = 2
[topology]
kind = "cycle"
agents = 100
[formation]
parameters = {{ r = 20.0, w = 0.05 }}
position = ["r*cos(w*t + 2*pi*(i-1)/N)", "r*sin(w*t + 2*pi*(i-1)/N)"]
[gains]
K1 = [-0.25, 0.0]
K2 = [0.5, 1.0]
[initial]
random = {{ seed = 1, scale = 5.0 }}
[channel]
kind = "delay"
delay = 0.3
[simulation]
duration = {duration}
dt = 0.01
output_dt = 100.0
"""


def test_the_delay_history_is_counted_per_step_agent_and_axis():
    sc = parse_scenario(FLEET.format(duration=15000.0))
    parts = run_memory.run_bytes(sc, 0)
    # 1.5e6 steps x 100 agents x 2 axes x 16 bytes: the 4.9 GB the issue measured
    assert parts["delay history"] == 16 * (1_500_000 + 1) * 100 * 2
    ideal = parse_scenario(
        FLEET.format(duration=15000.0).split("[channel]")[0]
        + "[simulation]\nduration = 15000.0\ndt = 0.01\noutput_dt = 100.0\n"
    )
    assert "delay history" not in run_memory.run_bytes(ideal, 0)


def test_a_run_past_the_memory_allowed_is_refused_with_the_figures(monkeypatch):
    sc = parse_scenario(FLEET.format(duration=15000.0))
    monkeypatch.setattr(run_memory, "memory_allowed", lambda: 2 * 2**30)
    with pytest.raises(shoal.ScenarioError) as caught:
        shoal.simulate(sc)
    text = str(caught.value)
    assert text.startswith("simulation.duration") and "delay history 4.47 GiB" in text, text
    monkeypatch.setattr(run_memory, "memory_allowed", lambda: 8 * 2**30)
    run_memory.check_run_memory(sc, 0)  # 4.47 GiB fit in 70 % of 8 GiB: no refusal


def test_the_resource_limit_bounds_the_run_on_the_command_line(tmp_path):
    # a real `ulimit -v` of 3 GiB: refused at once (exit 2), not "out of memory" after work
    path = tmp_path / "hundred.toml"
    path.write_text(FLEET.format(duration=15000.0), encoding="utf-8")

    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (3 * 2**30, resource.RLIM_INFINITY))

    proc = subprocess.run(
        [sys.executable, "-m", "shoal.cli", "simulate", str(path), "-o", "out"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=300,
        preexec_fn=limit,
    )
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert lines[-1].startswith("error: simulation.duration: the run needs about 4.47 GiB")
    assert not (tmp_path / "out").exists()
