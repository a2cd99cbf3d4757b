"""``shoal sitl``: the fleet as processes over UDP equals ``shoal simulate``, kills and fuzz too.

Every run here is the real command line in a subprocess, with one process per vehicle and
the sea talking over UDP on 127.0.0.1; the results are read back from result.nc.
"""

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest

from shoal.mission.simulation import simulate
from shoal.output.io import read_result
from shoal.runtime import Agent
from shoal.runtime.sea import LocalTransport, SeaFleet
from shoal.scenario.load import load_scenario, packaged_text

SHOAL = [sys.executable, "-m", "shoal.cli"]


def cli(*args):
    return subprocess.run([*SHOAL, *map(str, args)], capture_output=True, text=True, timeout=600)


def scenario_file(folder, name, extra="", duration=22.0):
    text = packaged_text("paper-sim1").replace("duration = 60.0", f"duration = {duration}")
    path = folder / f"{name}.toml"
    path.write_text(text + "\n[controller]\nperiod = 0.1\n" + extra)
    return path


def sitl_and_simulate(folder, fleet):
    """Both commands on ``fleet``, into folder/sitl and folder/simulate; both must succeed."""
    for name in ("simulate", "sitl"):
        done = cli(name, fleet, "-o", folder / name, "-q")
        assert done.returncode == 0, done.stderr


def positions(folder):
    with read_result(folder / "result.nc") as ds:
        return ds.position.values.copy()


def test_sitl_equals_simulate_over_ideal_links(tmp_path):
    fleet = scenario_file(tmp_path, "fleet")
    sitl_and_simulate(tmp_path, fleet)
    ref, got = positions(tmp_path / "simulate"), positions(tmp_path / "sitl")
    # the frames' 31-bit fields over +-64 m (quanta 6e-8 m) are the only difference
    assert np.max(np.abs(got - ref)) < 1e-6
    record = json.loads((tmp_path / "sitl" / "summary.json").read_text())["sitl"]
    assert record["frames_sent"] == record["frames_delivered"] == 5 * 220  # one a tick
    again = cli("sitl", fleet, "-o", tmp_path / "sitl", "-q")  # never over a user's files
    assert again.returncode == 2 and "--force" in again.stderr


def test_sitl_over_quantised_lossy_tdma_equals_simulate(tmp_path):
    tdma = (
        '\n[channel]\nkind = "tdma"\nslot = 0.2\nquantize = true\npacket_bytes = 16\n'
        "header_bytes = 4\nposition_span = 256.0\nvelocity_span = 16.0\n"
        'loss = "independent"\nloss_probability = 0.2\n'
    )
    fleet = scenario_file(tmp_path, "tdma", tdma, duration=12.0)
    sitl_and_simulate(tmp_path, fleet)
    # the frame carries the channel's 24-bit fields and reaches whom the channel's draws
    # say: the two runs do the same arithmetic (1e-9 m for the order of the float sums)
    got, ref = positions(tmp_path / "sitl"), positions(tmp_path / "simulate")
    assert np.max(np.abs(got - ref)) < 1e-9


def test_a_killed_process_is_a_lose_event_and_fuzz_changes_nothing(tmp_path):
    fleet = scenario_file(tmp_path, "fleet")
    lost = scenario_file(tmp_path, "lost", "\n[[events]]\ntime = 20.0\nlose = 3\n")
    killed = cli("sitl", fleet, "-o", tmp_path / "sitl", "--kill", "3@20", "--fuzz", 50, "-q")
    assert killed.returncode == 0, killed.stderr
    assert cli("simulate", lost, "-o", tmp_path / "simulate", "-q").returncode == 0
    got, ref = positions(tmp_path / "sitl"), positions(tmp_path / "simulate")
    assert np.array_equal(np.isnan(got), np.isnan(ref)) and np.isnan(got[-1, 2]).all()
    assert np.nanmax(np.abs(got - ref)) < 1e-6
    # the same fleet of agents in this process, without UDP and without fuzz: to the bit
    sc, lose = load_scenario(fleet), load_scenario(lost)
    agents = [Agent(sc, i + 1) for i in range(5)]
    sea = SeaFleet(sc, LocalTransport(agents), {2: 20.0})
    here = simulate(dataclasses.replace(sc, events=lose.events), remote=sea)
    assert np.array_equal(here.position.values, got, equal_nan=True)
    fuzz = json.loads((tmp_path / "sitl" / "summary.json").read_text())["sitl"]["fuzz"]
    # 50 a second before each tick to 21.9 s, to 6 ports until the kill, then 5
    sent_before = 6 * int(50 * 19.9 + 1e-9)
    assert fuzz["sent"] == sent_before + 5 * (int(50 * 21.9 + 1e-9) - int(50 * 19.9 + 1e-9))
    assert fuzz["refused_by_vehicles"] + fuzz["refused_by_sea"] == fuzz["sent"]


@pytest.mark.parametrize(
    ("period", "args", "where"),
    [
        (None, [], "controller.period"),
        ("0.0125", [], "controller.period"),  # not a whole millisecond
        ("0.1", ["--kill", "9@5"], "--kill"),
        ("0.1", ["--kill", "3@30"], "--kill"),  # after the run
        ("0.1", ["--kill", "three"], "--kill"),
        ("0.1", ["--fuzz", "5000"], "--fuzz"),
    ],
)
def test_sitl_refuses_bad_input_in_one_line(tmp_path, period, args, where):
    text = packaged_text("paper-sim1").replace("duration = 60.0", "duration = 24.0")
    if period is not None:
        text += f"\n[controller]\nperiod = {period}\n"
    path = tmp_path / "fleet.toml"
    path.write_text(text)
    done = cli("sitl", path, "-o", tmp_path / "out", *args)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and where in lines[0] and "Traceback" not in done.stderr
    assert not (tmp_path / "out").exists()


SAFE_TDMA = (
    '\n[channel]\nkind = "tdma"\nslot = 0.02\n[safety]\ndistance = 0.25\n'
    'acceleration_limit = 2.0\nlimit_command = true\nsensing = "messages"\n'
)


def test_sitl_with_each_vehicles_filter_equals_simulate(tmp_path):
    # every vehicle filters its own command from the frames it heard; the frames' 31-bit
    # fields and the vehicles' margin for their rounding are the only difference, which a
    # filtered loop can amplify to about 1e-4 m (tests/test_runtime_safety.py): the two
    # runs agree to 1e-4 m (measured 7.2e-9 m: paper-sim1's pairs stay 7.7 m apart) and in
    # every count
    fleet = scenario_file(tmp_path, "safe", SAFE_TDMA, duration=12.0)
    codes = {name: cli(name, fleet, "-o", tmp_path / name, "-q") for name in ("simulate", "sitl")}
    assert codes["sitl"].returncode == codes["simulate"].returncode, codes["sitl"].stderr
    assert np.max(np.abs(positions(tmp_path / "sitl") - positions(tmp_path / "simulate"))) < 1e-4
    got, ref = (
        json.loads((tmp_path / name / "summary.json").read_text())["safety"]
        for name in ("sitl", "simulate")
    )
    assert got["violations"] == ref["violations"] == 0
    for key in ("active_fraction", "infeasible_steps", "uncovered_steps", "clear_time"):
        assert got[key] == ref[key], key
    assert got["min_distance"] == pytest.approx(ref["min_distance"], abs=1e-4)
    killed = cli("sitl", fleet, "-o", tmp_path / "killed", "--kill", "3@5")
    assert killed.returncode == 2 and "--kill" in killed.stderr.strip().splitlines()[0]
    lossy = scenario_file(
        tmp_path,
        "lossy",
        SAFE_TDMA.replace(
            "slot = 0.02\n", 'slot = 0.02\nloss = "independent"\nloss_probability = 0.1\n'
        ),
        12.0,
    )
    refused = cli("sitl", lossy, "-o", tmp_path / "lossy")
    lines = refused.stderr.strip().splitlines()
    assert refused.returncode == 2 and len(lines) == 1 and "safety.sensing" in lines[0]
    assert not (tmp_path / "lossy").exists()  # refused before any process started


def test_sitl_follows_the_files_switching_schedule(tmp_path):
    # every vehicle's process takes its links' weights from the graph in force at the tick
    switching = (
        "\n[switching]\ngraphs = [[[5, 1], [1, 2], [2, 3], [3, 4], [4, 5]], "
        "[[1, 2], [2, 3], [3, 4], [4, 5]]]\ndwell_time = 3.0\n"
    )
    fleet = scenario_file(tmp_path, "switching", switching, duration=12.0)
    sitl_and_simulate(tmp_path, fleet)
    # the frames' 31-bit fields are the only difference (measured 7.4e-9 m in process)
    assert np.max(np.abs(positions(tmp_path / "sitl") - positions(tmp_path / "simulate"))) < 1e-6
    killed = cli("sitl", fleet, "-o", tmp_path / "killed", "--kill", "3@5")
    lines = killed.stderr.strip().splitlines()
    assert killed.returncode == 2 and len(lines) == 1 and "--kill" in lines[0]
