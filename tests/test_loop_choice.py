"""Serial or parallel compiled blocks chosen by measured time (a busy machine's barriers).

The choice is checked on given times (no clock in the test), and the fleet it runs is the
same to the bit whichever loop ran which block: a 20,000-agent ring with the chooser
mixing both loops equals the run on one thread in a process of its own.
"""

import os
import subprocess
import sys

import numpy as np

from shoal.sim import loop_choice
from shoal.sim.loop_choice import PARALLEL_MARGIN, REPROBE_BLOCKS, LoopChoice


def drive(choice, seconds_per_step, blocks):
    """Run ``blocks`` blocks with the given per-step times; the loops that ran, in order."""
    ran = []
    for _ in range(blocks):
        parallel, cap, probe = choice.next_block()
        steps = min(cap or 256, 256)
        choice.finished(parallel, seconds_per_step[parallel] * steps, steps, probe)
        ran.append((parallel, probe))
    return ran


def test_probes_warm_then_time_both_loops_and_the_faster_runs():
    choice = LoopChoice(True, busy=lambda: 0, cores=2)
    ran = drive(choice, {True: 1e-3, False: 4e-3}, 5)
    # untimed warm-ups of each, then one timed probe of each, then full blocks
    assert ran[:4] == [(True, True), (False, True)] * 2
    assert ran[4] == (True, False) and choice.current is True
    loaded = LoopChoice(
        True, busy=lambda: 0, cores=2
    )  # a descheduled thread makes every parallel stage wait
    drive(loaded, {True: 9e-3, False: 4e-3}, 5)
    assert loaded.current is False
    # the parallel loop must win by PARALLEL_MARGIN: a near tie goes to the serial one
    close = LoopChoice(True, busy=lambda: 0, cores=2)
    drive(close, {True: 4e-3 / (0.99 * PARALLEL_MARGIN), False: 4e-3}, 5)
    assert close.current is False


def test_blocks_last_about_their_seconds_by_the_loop_s_figure():
    choice = LoopChoice(True, busy=lambda: 0, cores=2)
    drive(choice, {True: 1e-4, False: 4e-4}, 4)
    parallel, steps, probe = choice.next_block()
    assert parallel and not probe and steps == 1000  # BLOCK_SECONDS 0.1 at 1e-4 s a step


def test_a_loop_that_slows_down_hands_over_at_the_next_block():
    choice = LoopChoice(True, busy=lambda: 0, cores=2)
    drive(choice, {True: 1e-3, False: 4e-3}, 5)
    assert choice.current is True
    # the machine gets busy: the parallel block takes 8 ms a step, the serial probe said 4
    ran = drive(choice, {True: 8e-3, False: 4e-3}, 2)
    assert ran[0] == (True, False) and ran[1] == (False, False)
    # the loop not in use is probed again every REPROBE_BLOCKS full blocks
    ran = drive(choice, {True: 1e-3, False: 4e-3}, 3 * REPROBE_BLOCKS)
    assert (True, True) in ran and choice.current is True


def test_cores_taken_by_others_run_no_parallel_block_not_even_a_probe():
    """Beside two busy processes on two cores, 8 parallel steps took 0.4-1.2 s."""
    others = [2]
    choice = LoopChoice(True, busy=lambda: others[0], cores=2)
    ran = drive(choice, {True: 1e-3, False: 4e-3}, 12)
    assert not any(parallel for parallel, _ in ran)
    others[0] = 0  # the neighbours end: the parallel loop is probed and wins again
    ran = drive(choice, {True: 1e-3, False: 4e-3}, 3 * REPROBE_BLOCKS)
    full_blocks = [parallel for parallel, probe in ran if not probe]
    assert (True, True) in ran and full_blocks[-1] is True


def test_a_small_fleet_never_probes():
    choice = LoopChoice(False, busy=lambda: 0, cores=2)
    assert drive(choice, {True: 1e-3, False: 4e-3}, 6) == [(False, False)] * 6


RUN = """
import sys, numpy as np, shoal
from shoal.scenario.load import build_scenario
n = 20000
sc = build_scenario({"name": "ring", "topology": {"kind": "cycle", "agents": n},
    "formation": {"parameters": {"r": 50.0},
                  "position": [f"r*cos(2*pi*i/{n})", f"r*sin(2*pi*i/{n})"]},
    "gains": {"K1": [-2.0, -1.2], "K2": [1.0, 1.5]},
    "initial": {"random": {"seed": 1, "scale": 10.0}},
    "simulation": {"duration": 12.0, "dt": 0.01, "output_dt": 0.5}})
np.save(sys.argv[1], shoal.simulate(sc)["position"].values)
"""


def test_the_fleet_is_the_same_to_the_bit_whichever_loop_runs_each_block(tmp_path):
    # alternate the loops block by block (REPROBE_BLOCKS = 1: every other block a probe)
    script = tmp_path / "run.py"
    script.write_text(RUN)
    mixed = (
        "import shoal.sim.loop_choice as c; c.REPROBE_BLOCKS = 1\n"
        "import runpy, sys; sys.argv = sys.argv[1:]; runpy.run_path(sys.argv[0], run_name='__main__')"
    )
    env_one = {**os.environ, "NUMBA_NUM_THREADS": "1"}
    subprocess.run(
        [sys.executable, "-c", mixed, str(script), str(tmp_path / "mixed.npy")],
        check=True,
        timeout=600,
    )
    subprocess.run(
        [sys.executable, str(script), str(tmp_path / "one.npy")],
        check=True,
        timeout=600,
        env=env_one,
    )
    mixed_run, one_thread = np.load(tmp_path / "mixed.npy"), np.load(tmp_path / "one.npy")
    assert mixed_run.shape == one_thread.shape == (25, 20000, 2)
    assert np.isfinite(one_thread).all()
    assert np.array_equal(mixed_run, one_thread)
    assert loop_choice.REPROBE_BLOCKS == REPROBE_BLOCKS  # the module here was not changed
