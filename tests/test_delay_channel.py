"""A constant delay on every link (issue 12): the certified delay margin against simulation,
both information models, the paper's graph and random digraphs; zero delay is ideal; bad
channel input is refused with the key."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import shoal
from shoal import graph
from shoal.certify import delay_margin as dm
from shoal.certify.delay_spectrum import (
    center_modes_with_delay,
    delay_systems,
    rightmost_real_part,
)
from shoal.channels.delay import Delay
from shoal.formation import formation_from_expressions
from shoal.sim import Fleet, run

K1 = np.array([-2.0, -1.2])
THEOREM2_K2 = np.array([0.34164079, 0.73301102])  # Theorem 2's K2 for K1 on the 5-cycle
#: Gains whose message links have a finite delay margin on most graphs (Theorem 2's own
#: K2 is delay-independent there: the receiver's own state is current).
STIFF_K2 = np.array([4.0, 0.5])


def growth_rate(
    topology, K2, delay, information, duration=120.0, k1=K1, whole=False, hold="zero-order"
):
    """Slope (1/s) of log |e| between [T - 60, T - 40] and [T - 20, T]: the slowest mode's
    real part once the others have decayed (the formation is at rest: e is the state).

    Without ``whole``, e less its u1~-weighted mean (the formation's shape, which the
    per-mode certificate covers); with it, the whole state (the whole-system one)."""
    n = topology.n_agents
    still = formation_from_expressions(n, ["0", "0"])
    x0 = np.random.default_rng(1).normal(size=(n, 2))
    dt = min(0.05, delay / 4)
    r = run(
        Fleet(topology, k1, K2, x0, np.zeros((n, 2))),
        still,
        duration=duration,
        dt=dt,
        output_dt=0.5,
        channel=Delay(delay, information, hold),
    )
    e = np.concatenate([r.position, r.velocity], axis=-1)
    if not whole:
        e = e - np.einsum("j,tjk->tk", topology.left_null_vector(), e)[:, None, :]
    size = np.log(np.abs(e).max(axis=(1, 2)))
    # a run that diverged is measured over its last 60 s before the divergence
    end = r.times[np.isfinite(size)][-1]
    assert end >= 60.0, end
    late, mid = r.times >= end - 20, (r.times >= end - 60) & (r.times < end - 40)
    late &= np.isfinite(size)
    return (size[late].mean() - size[mid].mean()) / 40.0


def margin_of(topology, K2, information, k1=K1):
    return dm.delay_margin(
        k1, K2, topology.laplacian().toarray(), topology.nonzero_eigenvalues(), information
    )


def assert_margin_matches_simulation(topology, K2, information, k1=K1):
    certified = margin_of(topology, K2, information, k1)
    assert certified is not None and certified.margin is not None
    assert certified.unstable_at_zero == 0  # stable without delay: the margin destabilises
    whole = certified.method == "whole-system"
    below = growth_rate(topology, K2, 0.95 * certified.margin, information, k1=k1, whole=whole)
    above = growth_rate(topology, K2, 1.05 * certified.margin, information, k1=k1, whole=whole)
    # measured: -0.002 to -0.09 below and +0.007 to +0.07 above on these graphs
    assert below < 0 < above, (certified.margin, below, above)
    assert certified.stable_at(0.95 * certified.margin)
    assert not certified.stable_at(1.05 * certified.margin)


def test_the_paper_graph_margins_agree_with_simulation_for_both_models():
    cycle = graph.cycle(5)
    relative = margin_of(cycle, THEOREM2_K2, "relative")
    assert relative.method == "per-mode" and relative.margin == pytest.approx(1.0728282, abs=1e-6)
    assert_margin_matches_simulation(cycle, THEOREM2_K2, "relative")
    assert margin_of(cycle, THEOREM2_K2, "messages").delay_independent
    # Theorem 2's gains tolerate every delay on message links here; these do not
    slow_k1, k2 = np.array([-1.0, -0.5]), np.array([2.0, 1.2])
    assert margin_of(cycle, k2, "messages", slow_k1).margin == pytest.approx(0.349, abs=1e-3)
    assert_margin_matches_simulation(cycle, k2, "messages", slow_k1)


RANDOM_RELATIVE = list(range(10))
#: Seeds whose 7-agent digraphs have a finite message margin with STIFF_K2 (the others are
#: delay-independent, checked below); unequal in-degrees: the whole-system route.
RANDOM_MESSAGES = [2, 3, 5, 8, 9, 10, 11, 13, 15, 16]


@pytest.mark.parametrize("seed", RANDOM_RELATIVE)
def test_relative_margins_on_random_digraphs_agree_with_simulation(seed):
    assert_margin_matches_simulation(
        graph.random(7, 2.0, (0.5, 1.5), seed=seed), THEOREM2_K2, "relative"
    )


@pytest.mark.parametrize("seed", RANDOM_MESSAGES)
def test_message_margins_on_random_digraphs_agree_with_simulation(seed):
    topology = graph.random(7, 2.0, (0.5, 1.5), seed=seed)
    assert margin_of(topology, STIFF_K2, "messages").method == "whole-system"
    assert_margin_matches_simulation(topology, STIFF_K2, "messages")


def first_order_certificate(topology, K2, information, delay=0.1):
    channel = Delay(delay, information, "first-order")
    return channel.certify(K1, K2, topology, topology.nonzero_eigenvalues(), True)


FIRST_ORDER_CASES = (
    [("cycle", info) for info in ("relative", "messages")]
    + [(seed, "relative") for seed in range(10)]
    + [(seed, "messages") for seed in range(10)]
)


@pytest.mark.parametrize(("graph_name", "information"), FIRST_ORDER_CASES)
def test_first_order_hold_margins_agree_with_simulation(graph_name, information):
    # the first-order hold's margin from the roots themselves (collocation refined by
    # Newton's method on the exact equation), at 0.95 and 1.05 of it in simulation
    if graph_name == "cycle":
        topology = graph.cycle(5)
    else:  # messages on unequal in-degrees take the whole-system route: 5 agents
        n = 7 if information == "relative" else 5
        topology = graph.random(n, 2.0, (0.5, 1.5), seed=graph_name)
    cert = first_order_certificate(topology, THEOREM2_K2, information)
    margin = cert.delay_margin
    assert margin is not None and cert.stable
    # the proven small-gain bound lies below the exact margin
    assert cert.extra["age_tolerance"] < margin
    whole = cert.method == "whole-system roots"
    # the verdict at a delay is the sign of the rightmost root there (the margin's scan is
    # not needed for it): the whole certificate on the cycles, the roots alone on the random
    # graphs (two scans fewer per case, about 8 s each on the whole-system route)
    if graph_name == "cycle":
        at = {
            f: first_order_certificate(topology, THEOREM2_K2, information, f * margin).extra[
                "rightmost_real_part"
            ]
            for f in (0.95, 1.05)
        }
        assert at[0.95] < 0 < at[1.05]
    systems, _ = delay_systems(
        K1,
        THEOREM2_K2,
        topology.laplacian().toarray(),
        information,
        "first-order",
        dm.FULL_SYSTEM_AGENTS,
    )
    roots = {f: rightmost_real_part(systems, f * margin) for f in (0.95, 1.05)}
    if graph_name == "cycle":
        assert roots == at  # the certificate's verdict is these roots' sign
    assert roots[0.95] < 0 < roots[1.05]
    # 300 s: near the margin the other modes decay at 0.01 1/s or slower
    below, above = (
        growth_rate(
            topology,
            THEOREM2_K2,
            f * margin,
            information,
            duration=300.0,
            whole=whole,
            hold="first-order",
        )
        for f in (0.95, 1.05)
    )
    assert below < 0 < above, (margin, below, above)
    # and the simulated rates are the rightmost roots' real parts: measured within 5 %
    # on 21 of the 22 cases, 15 % on the slowest (random 8, messages: 0.0077 against 0.0091)
    assert below == pytest.approx(roots[0.95], rel=0.2)
    assert above == pytest.approx(roots[1.05], rel=0.2)


def test_the_root_route_gives_the_closed_form_margins_of_the_zero_order_hold():
    # an independent route to the zero-order hold's margin: the same roots computation
    # as the first-order hold's, against the crossing equations' closed form
    from shoal.certify.delay_spectrum import spectrum_margin

    # 5-agent digraphs, seeds 0-2: finite margins for both models, messages on unequal
    # in-degrees (the whole-system route); 7 agents took 170 s of the suite for the same
    # check (the whole system's collocation grows as its states cubed), 5 take about 18 s
    for seed in (0, 1, 2):
        topology = graph.random(5, 2.0, (0.5, 1.5), seed=seed)
        laplacian = topology.laplacian().toarray()
        for information in ("relative", "messages"):
            exact = margin_of(topology, STIFF_K2, information)
            systems, method = delay_systems(K1, STIFF_K2, laplacian, information, "zero-order", 12)
            assert method == exact.method
            found = spectrum_margin(systems, 0.1)
            # measured: agree to 1e-13 s (both exact up to their root finders)
            assert found.margin == pytest.approx(exact.margin, rel=1e-9)
            assert found.crossing_frequency == pytest.approx(
                abs(exact.crossings[0].frequency), rel=1e-8
            )


def test_newton_from_an_exact_root_keeps_it_and_the_others_go_on():
    # Delta(s) singular at a guess that is a root (M1 = 0: the roots are M0's eigenvalues,
    # -1 and -2): the stacked solve fails, the exact guesses are kept as they are and the
    # third, started off the roots, still converges to -1 on its own
    from shoal.certify.delay_roots import refine_roots

    M0 = np.array([[0.0, 1.0], [-2.0, -3.0]])
    roots = refine_roots(M0, np.zeros((2, 2)), 0.5, np.array([-1.0, -2.0, -0.9 + 0.1j]))
    assert roots[0] == -1.0 and roots[1] == -2.0
    assert abs(roots[2] + 1.0) < 1e-12


def test_the_blocked_scan_finds_what_scanning_every_delay_whole_finds(monkeypatch):
    # the scan carries the roots by Newton's method inside blocks of SCAN_BLOCK delays and
    # computes them whole only at each block's end (and everywhere in a block that is not
    # quiet): on random fleets, gains and holds it returns exactly what a scan of whole
    # computations at every delay returns (SCAN_BLOCK = 1), margins, crossings and scanned
    # ranges alike, fleets unstable at the delay and fleets that never cross included
    from shoal.certify import delay_spectrum

    rng = np.random.default_rng(11)
    found: dict[int, list] = {1: [], delay_spectrum.SCAN_BLOCK: []}
    cases = []
    # 3 agents: per-mode on the cycles, the whole system on the random digraphs; seed 1's
    # fleet crosses no axis in the two ranges scanned, seed 4's is unstable at the delay
    for seed in (0, 1, 2, 4, 5, 6, 8, 9, 10):
        information = ("relative", "messages")[seed % 2]
        topology = graph.random(3, 2.0, (0.5, 1.5), seed=seed) if seed % 2 else graph.cycle(3)
        k1, k2 = -rng.uniform(0.5, 3.0, 2), rng.uniform(0.2, 3.0, 2)
        hold = ("first-order", "zero-order")[(seed // 2) % 2]
        laplacian = topology.laplacian().toarray()
        systems = delay_systems(k1, k2, laplacian, information, hold, 12)[0]
        each = delay_spectrum.evaluation_seconds(systems, delay_spectrum.COLLOCATION_POINTS)
        cases.append((systems, each * (2 * delay_spectrum.SCAN_POINTS + 46)))  # two ranges
    for block in found:
        monkeypatch.setattr(delay_spectrum, "SCAN_BLOCK", block)
        found[block] = [delay_spectrum.spectrum_margin(sys, 0.3, seconds=s) for sys, s in cases]
    assert found[1] == found[delay_spectrum.SCAN_BLOCK]
    margins = [m.margin for m in found[1]]
    assert sum(m is not None for m in margins) == 8 and None in margins, margins
    assert any(m.rightmost > 0 for m in found[1])


def test_a_delay_independent_verdict_holds_at_a_long_delay():
    topology = graph.random(7, 2.0, (0.5, 1.5), seed=0)
    verdict = margin_of(topology, STIFF_K2, "messages")
    assert verdict.delay_independent and verdict.stable_at(3.0)
    assert growth_rate(topology, STIFF_K2, 3.0, "messages", whole=True) < 0


def test_a_delay_can_stabilise_a_design_unstable_without_it():
    # on the 5-cycle these gains fail Theorem 1 (two roots at +0.009 +- 2.44j); the first
    # crossing (0.3453 s) takes them back: unstable below it, stable just above
    cycle = graph.cycle(5)
    verdict = margin_of(cycle, STIFF_K2, "messages")
    assert verdict.unstable_at_zero == 2 and verdict.crossings[0].direction == -1
    assert not verdict.stable_at(0.95 * verdict.margin) and verdict.stable_at(1.05 * verdict.margin)
    assert growth_rate(cycle, STIFF_K2, 0.95 * verdict.margin, "messages") > 0
    assert growth_rate(cycle, STIFF_K2, 1.05 * verdict.margin, "messages") < 0


def test_the_two_routes_agree_where_both_apply():
    # equal in-degrees: the per-mode split, and the whole-system eigenproblem (which never
    # uses the split) must find the same first crossing, the consensus mode included
    rng = np.random.default_rng(3)
    cycle = graph.cycle(5)
    lap = cycle.laplacian().toarray()
    every = np.linalg.eigvals(lap)
    found = 0
    for _ in range(12):
        k1 = [-rng.uniform(0.2, 3.0), -rng.uniform(0.2, 3.0)]
        k2 = [rng.uniform(0.5, 6.0), rng.uniform(-0.5, 3.0)]
        split = dm.delay_margin(k1, k2, lap, every, "messages")
        whole = sorted(dm._full_crossings(k1, k2, lap), key=lambda c: c.delay)
        if split.margin is None:
            assert not whole
            continue
        found += 1
        assert whole[0].delay == pytest.approx(split.margin, rel=1e-8)
        assert whole[0].direction == split.crossings[0].direction
        assert split.unstable_at_zero == int(
            np.sum(np.linalg.eigvals(np.asarray(dm.message_matrices(k1, k2, lap)).sum(0)).real > 0)
        )
    assert found >= 1  # the comparison ran on a finite margin


@pytest.mark.parametrize("information", ["messages", "relative"])
def test_zero_delay_is_the_ideal_channel_exactly(information):
    sc = shoal.load_scenario("paper-sim1")
    cert = shoal.design(sc)
    args = {
        "fleet": sc.fleet(cert.K1, cert.K2),
        "formation": sc.formation,
        "duration": 10.0,
        "dt": 0.01,
        "output_dt": 0.5,
    }
    ideal, zero = run(**args), run(**args, channel=Delay(0.0, information))
    assert np.array_equal(ideal.position, zero.position)
    assert np.array_equal(ideal.control, zero.control)


def test_a_small_delay_converges_to_the_ideal_run():
    sc = shoal.load_scenario("paper-sim1")
    cert = shoal.design(sc)
    args = {
        "fleet": sc.fleet(cert.K1, cert.K2),
        "formation": sc.formation,
        "duration": 10.0,
        "dt": 0.005,
        "output_dt": 0.5,
    }
    ideal = run(**args)
    gaps = [
        np.abs(run(**args, channel=Delay(tau, "relative")).position - ideal.position).max()
        for tau in (0.08, 0.04, 0.02)
    ]
    # first order in tau: each halving about halves the gap (measured ratios near 2)
    assert gaps[0] > gaps[1] > gaps[2] > 0
    assert 1.6 < gaps[0] / gaps[1] < 2.4 and 1.6 < gaps[1] / gaps[2] < 2.4


def scenario_with(tmp_path: Path, channel: str) -> Path:
    text = shoal.scenario.load.packaged_text("paper-sim1").replace(
        "[simulation]", channel + "\n[simulation]"
    )
    path = tmp_path / "s.toml"
    path.write_text(text, encoding="utf-8")
    return path


def cli(*args, cwd):
    return subprocess.run(
        [sys.executable, "-m", "shoal.cli", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=120,
    )


def test_design_certifies_the_channel_and_fails_past_the_margin(tmp_path):
    below = scenario_with(
        tmp_path, '[channel]\nkind = "delay"\ndelay = 1.0\ninformation = "relative"\n'
    )
    proc = cli("design", str(below), "--json", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    channel = json.loads(proc.stdout)["channel"]
    assert channel["stable"] is True and channel["delay_independent"] is False
    assert channel["delay_margin"] == pytest.approx(1.0728282, abs=1e-6)
    above = scenario_with(
        tmp_path, '[channel]\nkind = "delay"\ndelay = 1.2\ninformation = "relative"\n'
    )
    proc = cli("design", str(above), "--json", cwd=tmp_path)
    assert proc.returncode == 1
    out = json.loads(proc.stdout)
    assert out["channel"]["stable"] is False
    assert any("delay margin 1.07283" in line for line in out["failures"])
    ideal = json.loads(cli("design", "paper-sim1", "--json", cwd=tmp_path).stdout)["channel"]
    assert ideal["kind"] == "ideal" and ideal["stable"] is True
    assert ideal["delay_independent"] is True and ideal["delay_margin"] is None


@pytest.mark.parametrize(
    ("table", "key"),
    [
        ('kind = "delay"\ndelay = -1.0', "channel.delay"),
        ('kind = "delay"\ndelay = 0.5\ninformation = "rumour"', "channel.information"),
        ('kind = "delay"\ndelay = 0.5\nhold = "third-order"', "channel.hold"),
        ('kind = "delay"', "channel.delay"),
        ('kind = "delay"\ndelay = 0.02', "simulation.dt"),  # dt = 0.01 > 0.02 / 3
        ('kind = "radio"', "channel.kind"),
        # issue 21: one row per edge; a sound speed no medium has; a slot past any run
        ('kind = "edge-delay"\nedge_delays = [[1, 2, 0.5], [1, 2, 0.7]]', "channel.edge_delays[1]"),
        ('kind = "edge-delay"\nsound_speed = 1e-300', "channel.sound_speed"),
        ('kind = "tdma"\nbit_rate = 1e-300\npacket_bytes = 1000000', "channel.bit_rate"),
        (
            'kind = "tdma"\nslot = 0.5\nquantize = true\npacket_bytes = 20\n'
            "position_span = 1e-300\nvelocity_span = 1.0",
            "channel.position_span",
        ),
    ],
)
def test_bad_channel_input_names_its_key(tmp_path, table, key):
    proc = cli("design", str(scenario_with(tmp_path, "[channel]\n" + table + "\n")), cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {key}"), lines


def test_the_adaptive_integrator_refuses_a_delay():
    sc = shoal.load_scenario("paper-sim1")
    cert = shoal.design(sc)
    with pytest.raises(shoal.errors.ScenarioError, match="adaptive integrator cannot follow"):
        run(
            Fleet(sc.topology, cert.K1, cert.K2, sc.initial_position, sc.initial_velocity),
            sc.formation,
            duration=1.0,
            dt=0.01,
            output_dt=0.5,
            channel=Delay(0.5, "messages"),
            integrator="adaptive",
        )


def test_the_centre_modes_a_message_delay_moves_match_the_simulated_centre():
    # paper Simulation 2: centre modes +-0.5j (an oscillating centre); a 0.3 s message
    # delay moves them to -0.117 +- 0.355j (continuation), and the simulated centre decays
    sc = shoal.load_scenario("paper-sim2")
    cert = shoal.design(sc)
    modes = center_modes_with_delay(cert.K1, cert.K2, 1.0, 0.3)
    assert np.all(modes.real < 0)
    r = run(
        Fleet(sc.topology, cert.K1, cert.K2, sc.initial_position, sc.initial_velocity),
        sc.formation,
        duration=70.0,
        dt=0.02,
        output_dt=0.1,
        channel=Delay(0.3),
    )
    centre = np.linalg.norm(
        (r.position - sc.formation.evaluate(r.times).position).mean(axis=1), axis=1
    )
    peak = [centre[(r.times > t - 10) & (r.times <= t)].max() for t in (30.0, 50.0)]
    rate = np.log(peak[1] / peak[0]) / 20.0
    assert rate == pytest.approx(modes.real.max(), rel=0.15)  # measured -0.105 against -0.117


def test_a_sweep_varies_channel_keys_and_checks_them_against_the_kind(tmp_path):
    from shoal.errors import ScenarioError
    from shoal.sweep.runner import run_chunk
    from shoal.sweep.spec import parse_sweep

    base = scenario_with(
        tmp_path, '[channel]\nkind = "delay"\ndelay = 0.5\ninformation = "relative"\n'
    )
    text = f'base = "{base.name}"\n[vary]\n"channel.delay" = [0.5, 1.2]\n'
    sweep = parse_sweep(text, folder=tmp_path)
    rows = run_chunk(sweep.base_data, list(enumerate(sweep.runs)))
    # 1.2 s passes the relative margin 1.0728 s: Theorems 1-2 over the channel fail there
    assert [r["conditions_met"] for r in rows] == [True, False]
    for bad, named in [
        ('"channel.delay" = [0.5, -1.0]', "vary.channel.delay"),
        ('"channel.slot" = [1.0]', "vary.channel.slot"),  # not a key of the delay kind
    ]:
        with pytest.raises(ScenarioError, match=named.replace(".", r"\.")):
            parse_sweep(f'base = "{base.name}"\n[vary]\n{bad}\n', folder=tmp_path)
