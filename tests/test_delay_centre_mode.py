"""The consensus (centre) mode of message links on equal in-degrees (issue 21): its delay
crossings count in the margin, the two routes agree where it crosses first, the margin is
the whole system's rightmost-root crossing, simulation decays at 0.95 and grows at 1.05 of it,
and the centre note's roots come from the margins' own root finder."""

import json
import subprocess
import sys

import numpy as np
import pytest

from shoal import graph
from shoal.certify import delay_margin as dm
from shoal.certify.channel import _centre_pushed_right
from shoal.certify.delay_roots import rightmost_roots
from shoal.certify.delay_spectrum import center_modes_with_delay, consensus_system
from shoal.graph import Topology
from test_delay_channel import growth_rate


def _random_equal_in_degree(rng, n):
    """A random digraph on which every agent has the same in-degree d (weights scaled)."""
    d = rng.uniform(0.5, 2.0)
    W = np.zeros((n, n))
    for i in range(n):
        k = rng.integers(1, 3)
        senders = rng.choice([j for j in range(n) if j != i], k, replace=False)
        w = rng.uniform(0.3, 1.0, k)
        W[i, senders] = d * w / w.sum()
    return np.diag(W.sum(1)) - W


def _centre_first_designs(count, seed=0, n=4):
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        L = _random_equal_in_degree(rng, n)
        every = np.linalg.eigvals(L)
        nonzero = every[np.abs(every) > 1e-9]
        if nonzero.size != n - 1:
            continue  # no spanning tree
        k1 = [-rng.uniform(0.05, 1.0), -rng.uniform(0.1, 2.0)]
        k2 = [rng.uniform(0.5, 6.0), rng.uniform(-0.5, 3.0)]
        M0, M1 = dm.message_matrices(k1, k2, L)
        if np.any(np.linalg.eigvals(M0 + M1).real > 0):
            continue  # Theorem 1 fails: not the case under test
        split = dm.delay_margin(k1, k2, L, nonzero, "messages")
        if split.margin is not None and split.crossings[0].mode == 0:
            out.append((L, k1, k2, split))
    return out


def test_the_consensus_mode_crossing_first_is_the_margin_on_both_routes():
    # the whole-system eigenproblem never splits by modes: it holds the centre's mode
    designs = _centre_first_designs(12)
    for L, k1, k2, split in designs:
        whole = sorted(dm._full_crossings(k1, k2, L), key=lambda c: c.delay)
        assert whole[0].delay == pytest.approx(split.margin, rel=1e-8)
        assert split.stable_at(0.99 * split.margin) and not split.stable_at(1.01 * split.margin)


def test_the_margin_is_where_the_whole_systems_rightmost_root_crosses():
    # an independent route: collocation and Newton on the whole 2N-dimensional equation
    for L, k1, k2, split in _centre_first_designs(4, seed=1):
        M0, M1 = dm.message_matrices(k1, k2, L)
        below = rightmost_roots(M0, M1, 0.99 * split.margin)[0].real
        above = rightmost_roots(M0, M1, 1.01 * split.margin)[0].real
        at = rightmost_roots(M0, M1, split.margin)[0]
        assert below < 0 < above
        assert abs(at.real) < 1e-8
        assert abs(at.imag) == pytest.approx(abs(split.crossings[0].frequency), rel=1e-7)


def test_simulation_decays_below_and_grows_above_a_centre_first_margin():
    L, k1, k2, split = _centre_first_designs(1, seed=2)[0]
    topology = Topology.from_adjacency(np.diag(np.diag(L)) - L)
    rates = [
        growth_rate(
            topology,
            np.array(k2),
            f * split.margin,
            "messages",
            duration=400.0,
            k1=np.array(k1),
            whole=True,
        )
        for f in (0.95, 1.05)
    ]
    assert rates[0] < 0 < rates[1], rates


def test_an_oscillating_centre_pushed_into_the_right_half_plane_is_unstable():
    # K1 = [-0.25, 0]: centre modes +-0.5j; whether a delay moves them right or left is
    # the consensus mode's crossing direction at tau = 0, checked against its roots
    L = graph.cycle(5).laplacian().toarray()
    nonzero = graph.cycle(5).nonzero_eigenvalues()
    seen = set()
    # k21 < 0 pushes the centre right at small tau (d tau k21 / 2 to first order)
    for k2 in ([1.3416, 2.7330], [0.3, -0.2], [2.0, 0.1], [-0.1, 2.0], [-0.05, 1.0]):
        split = dm.delay_margin([-0.25, 0.0], k2, L, nonzero, "messages")
        tau = 0.05 if split.margin is None else min(0.05, 0.5 * split.margin) or 0.05
        centre = rightmost_roots(*consensus_system([-0.25, 0.0], k2, 1.0, "zero-order")(tau), tau)
        moves_right = centre[0].real > 0
        seen.add(moves_right)
        if moves_right:
            assert split.margin == 0.0 and not split.stable_at(tau)
        else:
            assert split.margin is None or split.margin > tau
        assert (
            _centre_pushed_right([-0.25, 0.0], k2, graph.cycle(5), "messages", tau, "zero-order")
            == moves_right
        )
    assert seen == {True, False}


def test_the_centre_note_lists_distinct_roots_from_the_margin_root_finder():
    # roots that met on the real axis and parted again are two roots, not one twice
    rng = np.random.default_rng(4)
    for _ in range(20):
        k1 = [-rng.uniform(0.05, 1.0), -rng.uniform(0.1, 2.0)]
        k2 = [rng.uniform(0.5, 6.0), rng.uniform(-0.5, 3.0)]
        d, tau = rng.uniform(0.5, 2.0), rng.uniform(0.1, 4.0)
        modes = center_modes_with_delay(k1, k2, d, tau)
        assert modes.size == 2 and abs(modes[0] - modes[1]) > 1e-8
        M0, M1 = consensus_system(k1, k2, d, "zero-order")(tau)
        for s in modes:  # each is a root of the exact equation
            assert abs(np.linalg.det(s * np.eye(2) - M0 - M1 * np.exp(-s * tau))) < 1e-9 * (
                1 + abs(s) ** 2
            )
        assert modes[0].real == pytest.approx(rightmost_roots(M0, M1, tau)[0].real, abs=1e-12)


def test_design_of_the_issue_example_says_unstable_with_the_crossing_root(tmp_path):
    # 4 agents on a complete graph (in-degree 1.153) whose centre mode crosses first: the
    # whole system has its rightmost pair at +0.0175 +- 1.769j at 3.217 s (collocation)
    scenario = tmp_path / "centre.toml"
    scenario.write_text(
        'name = "centre-first"\ndimension = 2\n'
        '[topology]\nkind = "complete"\nagents = 4\nweight = 0.38433333333333336\n'
        "[formation]\nparameters = { r = 5.0, w = 0.1 }\n"
        'position = ["r*cos(w*t + 2*pi*(i-1)/N)", "r*sin(w*t + 2*pi*(i-1)/N)"]\n'
        'velocity = ["-w*r*sin(w*t + 2*pi*(i-1)/N)", "w*r*cos(w*t + 2*pi*(i-1)/N)"]\n'
        "[gains]\nK1 = [-0.359, -1.019]\nK2 = [4.187, 1.587]\n"
        '[channel]\nkind = "delay"\ndelay = 3.217\ninformation = "messages"\n'
        "[simulation]\nduration = 60.0\ndt = 0.01\noutput_dt = 0.05\n",
        encoding="utf-8",
    )
    proc = subprocess.run(
        [sys.executable, "-m", "shoal.cli", "design", str(scenario), "--json"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
    )
    assert proc.returncode == 1, proc.stderr
    channel = json.loads(proc.stdout)["channel"]
    assert channel["stable"] is False
    assert channel["delay_margin"] == pytest.approx(2.4747396, rel=1e-6)
    assert channel["delay_independent"] is False
    note = " ".join(channel["notes"])
    assert "0.01748" in note and "1.769j" in note, note
