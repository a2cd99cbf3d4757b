"""Gains for a channel (issue 12): the search against brute force and simulation, the
longest round some gain tolerates, and the CLI."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

import shoal
from shoal import graph
from shoal.certify.gain_search import search_gains
from shoal.certify.gain_search_steps import GRID
from shoal.certify.tdma import round_spectrum, tdma_verdict, verdict_of
from shoal.channels.delay import Delay
from shoal.channels.tdma import Tdma
from shoal.formation import formation_from_expressions
from shoal.sim import Fleet, run

MARGINAL_K1 = np.array([-0.25, 0.0])  # the paper's Simulations 2 and 3


def cycle_case():
    cycle = graph.cycle(5)
    k2 = shoal.certify.theory.theorem2_gain(MARGINAL_K1, cycle.lambda2_real_part().lower_bound).K2
    return cycle, k2


def shape_rate(topology, k2, slot, information, duration=120.0):
    """Decay rate (1/s) of the agents' disagreement in a simulation, sampled per round."""
    n = topology.n_agents
    still = formation_from_expressions(n, ["0", "0"])
    x0 = np.random.default_rng(2).normal(size=(n, 2))
    r = run(
        Fleet(topology, MARGINAL_K1, k2, x0, np.zeros((n, 2))),
        still,
        duration=duration,
        dt=slot / math.ceil(slot / 0.05),
        output_dt=n * slot,
        channel=Tdma(slot, tuple(range(n)), information),
    )
    if r.partial:
        return -np.inf
    xi = topology.left_null_vector()
    x = r.position
    gap = x - np.einsum("j,tjk->tk", xi, x)[:, None, :]
    size = np.log(np.abs(gap).max(axis=(1, 2)))
    half = size.size // 2
    return -np.polyfit(r.times[half:], size[half:], 1)[0]


def late_gap(topology, k2, slot, information="messages"):
    """The agents' largest disagreement from their own centre over 40-60 s (m)."""
    n = topology.n_agents
    still = formation_from_expressions(n, ["0", "0"])
    x0 = np.random.default_rng(2).normal(size=(n, 2)) + np.array([3.0, 0.0])
    r = run(
        Fleet(topology, MARGINAL_K1, k2, x0, np.zeros((n, 2))),
        still,
        duration=60.0,
        dt=0.01,
        output_dt=0.5,
        channel=Tdma(slot, tuple(range(n)), information),
    )
    xi = topology.left_null_vector()
    centre = np.einsum("j,tjk->tk", xi, r.position)
    late = r.times >= 40.0
    return np.abs(r.position[late] - centre[late, None, :]).max()


def test_the_search_beats_the_design_and_every_grid_point_on_message_links():
    cycle, k2 = cycle_case()
    channel = Tdma(2.0, tuple(range(5)))
    lap = cycle.laplacian().toarray()
    found = search_gains(MARGINAL_K1, k2, lap, cycle.nonzero_eigenvalues(), channel.links(cycle))
    assert found.K2 is not None and found.rate > found.start_rate > 0
    assert shoal.certify.theory.stability(MARGINAL_K1, found.K2, cycle.nonzero_eigenvalues()).stable
    assert np.all(10 * k2 * (1 + 1e-9) >= found.K2) and np.all(0.01 * k2 * (1 - 1e-9) <= found.K2)
    # brute force over a coarser grid of its own: nothing beats the search
    for a in GRID[::4]:
        for b in GRID[::4]:
            v = tdma_verdict(MARGINAL_K1, k2 * [a, b], lap, 2.0, range(5))
            if (
                v.stable
                and shoal.certify.theory.stability(
                    MARGINAL_K1, k2 * [a, b], cycle.nonzero_eigenvalues()
                ).stable
            ):
                assert v.convergence_rate <= found.rate + 1e-9
    # in simulation the found gain's shape error (which decays with the centre: the
    # distortion the slots leave while it moves) is smaller late in the run
    found_gap, design_gap = late_gap(cycle, found.K2, 2.0), late_gap(cycle, k2, 2.0)
    assert found_gap < 0.5 * design_gap


def test_the_longest_round_some_gain_tolerates_agrees_with_simulation():
    # relative links with a moving centre: no gain in the range converges at 0.5 s slots
    cycle, k2 = cycle_case()
    lap = cycle.laplacian().toarray()
    found = search_gains(
        MARGINAL_K1,
        k2,
        lap,
        cycle.nonzero_eigenvalues(),
        Tdma(0.5, tuple(range(5)), "relative").links(cycle),
    )
    assert found.K2 is None and found.rate is None
    longest = found.longest_stable_round
    assert longest is not None and 1.0 < longest < 2.5

    # at 0.95 of it the best grid gain converges in simulation; at 1.05 no grid gain is
    # certified and the best one (by its shape radius) diverges
    def best(slot):
        rated = []
        for a in GRID:
            for b in GRID:
                gain = k2 * [a, b]
                if shoal.certify.theory.stability(
                    MARGINAL_K1, gain, cycle.nonzero_eigenvalues()
                ).stable:
                    spectrum = round_spectrum(MARGINAL_K1, gain, lap, slot, range(5), "relative")
                    stable = verdict_of(spectrum, 5 * slot, 0.0)
                    rated.append((spectrum.shape_radius, stable, gain))
        return min(rated, key=lambda r: r[0])

    _, stable, gain = best(0.95 * longest / 5)
    assert stable and shape_rate(cycle, gain, 0.95 * longest / 5, "relative") > 0
    _, stable, gain = best(1.05 * longest / 5)
    assert not stable and shape_rate(cycle, gain, 1.05 * longest / 5, "relative") < 0


def cli(*args, cwd):
    return subprocess.run(
        [sys.executable, "-m", "shoal.cli", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=180,
    )


def test_design_search_gains_on_the_command_line(tmp_path):
    text = shoal.scenario.load.packaged_text("paper-sim1").replace(
        "[simulation]",
        '[channel]\nkind = "tdma"\nslot = 4.0\ninformation = "relative"\n\n[simulation]',
    )
    path = tmp_path / "s.toml"
    path.write_text(text, encoding="utf-8")
    proc = cli("design", str(path), "--json", "--search-gains", cwd=tmp_path)
    assert proc.returncode in (0, 1), proc.stderr
    data = json.loads(proc.stdout)
    found = data["gain_search"]
    assert found["start_K2"] == pytest.approx(data["gains"]["K2"], rel=1e-12)
    assert found["start_convergence_rate"] == pytest.approx(
        data["channel"]["convergence_rate"], rel=1e-9
    )
    assert found["convergence_rate"] >= found["start_convergence_rate"]
    plain = cli("design", str(path), "--search-gains", cwd=tmp_path)
    assert "gains for the channel: K2 = " in plain.stdout
    # the search is for TDMA links and one constant delay: an ideal channel is refused,
    # naming the key
    proc = cli("design", "paper-sim1", "--search-gains", cwd=tmp_path)
    assert proc.returncode == 2 and proc.stderr.startswith("error: channel.kind")
    # over a delay no gain of the grid tolerates 3 s on relative links with a moving
    # centre (paper-sim2): the longest delay some gain tolerates is reported instead
    text = shoal.scenario.load.packaged_text("paper-sim2").replace(
        "[simulation]",
        '[channel]\nkind = "delay"\ndelay = 3.0\ninformation = "relative"\n\n[simulation]',
    )
    path.write_text(text, encoding="utf-8")
    proc = cli("design", str(path), "--json", "--search-gains", cwd=tmp_path)
    assert proc.returncode == 1, proc.stderr  # unstable over the delay
    found = json.loads(proc.stdout)["gain_search"]
    assert found["K2"] is None and 0.1 < found["longest_stable_delay"] < 3.0
    assert found["objective"].endswith("(roots)")
    plain = cli("design", str(path), "--search-gains", cwd=tmp_path)
    assert "the longest delay some K2 tolerates is" in plain.stdout


def delay_shape_rate(topology, k2, channel, duration=200.0):
    """Decay rate (1/s) of the agents' disagreement over a delay, fitted on the second half."""
    n = topology.n_agents
    still = formation_from_expressions(n, ["0", "0"])
    x0 = np.random.default_rng(2).normal(size=(n, 2))
    r = run(
        Fleet(topology, MARGINAL_K1, k2, x0, np.zeros((n, 2))),
        still,
        duration=duration,
        dt=min(0.05, channel.delay / 4),
        output_dt=0.5,
        channel=channel,
    )
    if r.partial:
        return -np.inf
    x = np.concatenate([r.position, r.velocity], axis=-1)
    gap = x - np.einsum("j,tjk->tk", topology.left_null_vector(), x)[:, None, :]
    size = np.log(np.abs(gap).max(axis=(1, 2)))
    half = size.size // 2
    return -np.polyfit(r.times[half:], size[half:], 1)[0]


@pytest.mark.parametrize(
    "channel",
    [Delay(0.5, "relative"), Delay(1.0, "messages", "first-order")],
    ids=lambda c: c.describe(),
)
def test_the_delay_search_finds_gains_that_converge_at_their_certified_rate(channel):
    # a moving centre (modes +-0.5j): Theorem 2's K2 diverges over these delays
    cycle, k2 = cycle_case()
    lap = cycle.laplacian().toarray()
    found = search_gains(MARGINAL_K1, k2, lap, cycle.nonzero_eigenvalues(), channel.links(cycle))
    assert found.start_rate < 0 < found.rate and found.K2 is not None
    assert "roots" in found.objective
    # brute force on a coarser grid of its own: nothing beats the search
    from shoal.certify.delay_spectrum import delay_systems, rightmost_real_part

    for a in GRID[::3]:
        for b in GRID[::3]:
            gain = k2 * [a, b]
            if shoal.certify.theory.stability(
                MARGINAL_K1, gain, cycle.nonzero_eigenvalues()
            ).stable:
                systems, _ = delay_systems(
                    MARGINAL_K1, gain, lap, channel.information, channel.hold, 12
                )
                assert -rightmost_real_part(systems, channel.delay) <= found.rate + 1e-9
    # in simulation: the design diverges, the found gain's shape decays at the certified
    # rate (measured: 0.074340 against 0.074344, and 0.039106 against 0.039106 1/s)
    assert delay_shape_rate(cycle, k2, channel) < 0
    assert delay_shape_rate(cycle, found.K2, channel) == pytest.approx(found.rate, rel=1e-3)


def test_the_longest_delay_some_gain_tolerates_agrees_with_simulation():
    cycle, k2 = cycle_case()
    lap = cycle.laplacian().toarray()
    found = search_gains(
        MARGINAL_K1, k2, lap, cycle.nonzero_eigenvalues(), Delay(3.0, "relative").links(cycle)
    )
    assert found.K2 is None and found.rate is None and found.longest_stable_round is None
    longest = found.longest_stable_delay
    assert longest is not None and 0.5 < longest < 3.0
    from shoal.certify.delay_spectrum import delay_systems, rightmost_real_part

    def best(delay):
        rated = []
        for a in GRID:
            for b in GRID:
                gain = k2 * [a, b]
                if shoal.certify.theory.stability(
                    MARGINAL_K1, gain, cycle.nonzero_eigenvalues()
                ).stable:
                    systems, _ = delay_systems(MARGINAL_K1, gain, lap, "relative", "zero-order", 12)
                    rated.append((rightmost_real_part(systems, delay), gain))
        return min(rated, key=lambda r: r[0])

    # at 0.95 of it the best grid gain converges in simulation; at 1.05 none is certified
    # and the best one diverges
    rightmost, gain = best(0.95 * longest)
    assert rightmost < 0 and delay_shape_rate(cycle, gain, Delay(0.95 * longest, "relative")) > 0
    rightmost, gain = best(1.05 * longest)
    assert rightmost > 0 and delay_shape_rate(cycle, gain, Delay(1.05 * longest, "relative")) < 0


def test_the_centre_decay_search_keeps_the_centre_frequency_and_converges_in_simulation():
    # relative links at 0.5 s slots with the paper's moving centre (+-0.5j): no K2 converges
    # (the test above); letting the centre decay at up to 0.3 1/s, some K1 and K2 do
    from shoal.certify.gain_search import search_center_and_gains

    cycle, k2 = cycle_case()
    lap = cycle.laplacian().toarray()
    channel = Tdma(0.5, tuple(range(5)), "relative")
    found = search_center_and_gains(
        MARGINAL_K1, k2, lap, cycle.nonzero_eigenvalues(), channel.links(cycle), (0.0, 0.3)
    )
    assert found.start_rate < 0 < found.rate and found.K1 is not None
    modes = shoal.certify.theory.center_modes(found.K1)
    assert np.allclose(np.sort(modes.imag), [-0.5, 0.5], atol=1e-9)  # the frequency is kept
    assert np.allclose(modes.real, -found.center_decay, atol=1e-9)
    assert 0.0 <= found.center_decay <= 0.3
    # every decay of a coarser grid of its own, with its own K2 search, does no better
    for sigma in (0.1, 0.2):
        k1 = shoal.certify.theory.k1_from_modes([-sigma + 0.5j, -sigma - 0.5j])
        other = search_gains(k1, k2, lap, cycle.nonzero_eigenvalues(), channel.links(cycle))
        assert other.rate is None or other.rate <= found.rate + 1e-9
    # in simulation the agents' disagreement decays at the certified rate, the slower of
    # the shape's and the centre's (measured 0.308 against 0.300 1/s)
    n = 5
    still = formation_from_expressions(n, ["0", "0"])
    x0 = np.random.default_rng(2).normal(size=(n, 2))
    r = run(
        Fleet(cycle, found.K1, found.K2, x0, np.zeros((n, 2))),
        still,
        duration=60.0,
        dt=0.05,
        output_dt=2.5,
        channel=channel,
    )
    gap = r.position - np.einsum("j,tjk->tk", cycle.left_null_vector(), r.position)[:, None, :]
    size = np.log(np.abs(gap).max(axis=(1, 2)))
    half = size.size // 2
    assert -np.polyfit(r.times[half:], size[half:], 1)[0] == pytest.approx(found.rate, rel=0.1)


def test_the_centre_decay_option_is_checked_on_the_command_line(tmp_path):
    proc = cli("design", "paper-sim1", "--center-decay", "0.1", "0.5", cwd=tmp_path)
    assert proc.returncode == 2 and proc.stderr.startswith("error: --center-decay")
    text = shoal.scenario.load.packaged_text("paper-sim2").replace(
        "[simulation]",
        '[channel]\nkind = "tdma"\nslot = 0.5\ninformation = "relative"\n\n[simulation]',
    )
    path = tmp_path / "s.toml"
    path.write_text(text, encoding="utf-8")
    proc = cli("design", str(path), "--search-gains", "--center-decay", "0.5", "0.1", cwd=tmp_path)
    assert proc.returncode == 2 and proc.stderr.startswith("error: --center-decay")
    proc = cli(
        "design",
        str(path),
        "--json",
        "--search-gains",
        "--center-decay",
        "0.2",
        "0.2",
        cwd=tmp_path,
    )
    assert proc.returncode in (0, 1), proc.stderr
    found = json.loads(proc.stdout)["gain_search"]
    assert found["center_decay"] == pytest.approx(0.2) and len(found["K1"]) == 2
    assert found["convergence_rate"] > 0
