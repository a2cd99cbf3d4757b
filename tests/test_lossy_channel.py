"""Lossy TDMA links (issue 12): the loss processes against their theory, the proven age
tolerance against the exact margins it must stay below, the Monte Carlo estimate against
batched simulations, the first-order hold's monodromy against simulation, the outputs
(information age, packets, live graph) and bad input."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest
import xarray as xr

import shoal
from shoal import graph
from shoal.certify.age_tolerance import age_loop, age_tolerance, hinf_norm, losses_tolerated
from shoal.certify.delay_margin import delay_margin
from shoal.certify.loss_estimate import Z95, estimate_loss, wilson
from shoal.certify.tdma import tdma_verdict
from shoal.channels.packet_loss import LossModel, Quantizer, RangeModel, thorp_absorption, uniform
from shoal.channels.tdma import Tdma
from shoal.formation import formation_from_expressions
from shoal.sim import Fleet, run

K1 = np.array([-2.0, -1.2])
K2 = np.array([0.34164079, 0.73301102])  # Theorem 2's K2 for K1 on the 5-cycle
GRAPHS = [("cycle", lambda: graph.cycle(5))] + [
    (f"random {s}", lambda s=s: graph.random(6, 2.0, (0.5, 1.5), seed=s)) for s in range(10)
]


def draws(loss, packets, edges=50):
    """Which of ``packets`` broadcasts reach each of ``edges`` receivers: (packets, edges)."""
    burst = np.zeros(edges, dtype=bool)
    out = [loss.received(np.zeros(()), np.arange(edges), k, burst, None) for k in range(packets)]
    return np.array(out)


# ------------------------------------------------------------------ the loss processes
def test_independent_losses_have_their_probability():
    got = draws(LossModel("independent", 0.2, seed=4), 2000)
    lost = 1.0 - got.mean()
    # 100,000 Bernoulli(0.2) draws: standard error 0.0013; 4 of them
    assert lost == pytest.approx(0.2, abs=0.0052)
    # independent in time: a loss is followed by a loss with probability p, not more
    after_loss = got[1:][~got[:-1]]
    assert 1.0 - after_loss.mean() == pytest.approx(0.2, abs=0.012)


def test_gilbert_elliott_losses_have_their_rate_and_burst_length():
    loss = LossModel("gilbert-elliott", burst_start=0.05, burst_end=0.25, seed=9)
    got = draws(loss, 4000)
    assert loss.mean_loss == pytest.approx(0.05 / 0.30)
    # correlated draws: 200,000 with bursts of ~4: allow 0.01 (about 5 standard errors)
    assert 1.0 - got.mean() == pytest.approx(loss.mean_loss, abs=0.01)
    # with loss 1 in a burst and 0 outside, runs of losses are bursts: geometric, mean 1/0.25
    runs = []
    for column in (~got).T:
        edges = np.flatnonzero(np.diff(np.concatenate([[0], column.astype(int), [0]])))
        runs += list(edges[1::2] - edges[::2])
    assert np.mean(runs) == pytest.approx(4.0, rel=0.06)


def test_the_draws_do_not_depend_on_the_batch():
    run_index = np.arange(7)[:, None]
    wide = uniform(3, 2, run_index, np.arange(5), 11)
    narrow = uniform(3, 2, np.arange(3)[:, None], np.arange(5), 11)
    assert np.array_equal(wide[:3], narrow)
    assert wide.min() >= 0.0 and wide.max() < 1.0
    assert not np.array_equal(wide, uniform(4, 2, run_index, np.arange(5), 11))


def test_range_models():
    assert thorp_absorption(10.0) == pytest.approx(1.19, abs=0.01)  # dB/km at 10 kHz (Thorp)
    cutoff = RangeModel(500.0)
    assert list(cutoff.success(np.array([10.0, 499.0, 501.0]))) == [1.0, 1.0, 0.0]
    linear = RangeModel(500.0, "linear")
    assert linear.success(np.array([250.0]))[0] == pytest.approx(0.5)
    sonar = RangeModel(5000.0, "transmission-loss", 150.0, 80.0, 25.0, 1.5, 10.0, 2.0)
    d = np.linspace(10.0, 4000.0, 200)
    p = sonar.success(d)
    assert np.all(np.diff(p) <= 0) and p[0] > 0.99 and p[-1] < 0.01
    # at the 50 % distance the SNR is the threshold
    half = d[np.argmin(np.abs(p - 0.5))]
    snr = 150.0 - 15.0 * math.log10(half) - thorp_absorption(25.0) * half / 1000.0 - 80.0
    assert snr == pytest.approx(10.0, abs=0.4)


def test_the_quantiser_fits_the_payload_and_rounds_within_half_a_step():
    q = Quantizer.for_packet(32, 4, 2, 1000.0, 5.0)
    assert q.bits == 56  # 28 bytes over 4 values
    coarse = Quantizer.for_packet(8, 4, 2, 1000.0, 5.0)
    assert coarse.bits == 8 and coarse.step(1000.0) == pytest.approx(2000.0 / 256)
    v = np.random.default_rng(0).uniform(-990, 990, 1000)
    assert np.abs(coarse.apply(v, 1000.0) - v).max() <= coarse.step(1000.0) / 2 + 1e-9
    assert coarse.apply(np.array([5000.0]), 1000.0)[0] == 1000.0  # clipped to the span
    # 596 bytes of payload over 4 values: 1192-bit fields, as fine as a double (2^-51 span)
    huge = Quantizer.for_packet(600, 4, 2, 1000.0, 5.0)
    assert huge.bits == 1192 and huge.step(1000.0) == 2000.0 * 2.0**-52
    # half a quantum plus the product q * round(v / q)'s rounding (one ulp of 990)
    assert np.abs(huge.apply(v, 1000.0) - v).max() <= huge.step(1000.0) / 2 + 2.0**-43


# ------------------------------------------------------------- the proven age tolerance
def test_the_hinf_norm_bounds_a_frequency_sweep_from_above():
    M, B, C = age_loop(
        K1, K2, graph.random(6, 2.0, (0.5, 1.5), seed=2).laplacian().toarray(), "relative"
    )
    norm = hinf_norm(M, B, C @ M, C @ B)
    sweep = max(
        np.linalg.norm(C @ M @ np.linalg.solve(1j * w * np.eye(M.shape[0]) - M, B) + C @ B, 2)
        for w in np.logspace(-3, 3, 3000)
    )
    assert sweep <= norm <= sweep * (1 + 1e-4)


@pytest.mark.parametrize(("name", "build"), GRAPHS, ids=[g[0] for g in GRAPHS])
def test_the_age_tolerance_stays_below_every_exact_margin(name, build):
    # a constant delay and a lossless TDMA round are ages the bound covers: it must lie
    # below the exact delay margin and below the first unstable round
    topology = build()
    lap = topology.laplacian().toarray()
    nonzero = np.linalg.eigvals(lap)
    nonzero = nonzero[np.abs(nonzero) > 1e-9]
    for hold in ("zero-order", "first-order"):
        for information in ("messages", "relative"):
            bound = age_tolerance(K1, K2, lap, information, hold)
            assert bound is not None and 0.1 < bound < 2.0
            if hold == "zero-order":
                margin = delay_margin(K1, K2, topology.laplacian(), nonzero, information, True)
                if margin.margin is not None:
                    assert bound < margin.margin
            first = tdma_verdict(
                K1, K2, lap, 0.01, list(range(topology.n_agents)), information, hold
            ).longest_stable_slot
            if first is not None:
                assert bound <= topology.n_agents * first


def test_the_loss_runs_a_tolerance_covers():
    assert losses_tolerated(2.5, 1.0) == 1  # two rounds of age: one loss in a row
    assert losses_tolerated(3.0, 1.0) == 2
    assert losses_tolerated(0.9, 1.0) is None
    assert losses_tolerated(None, 1.0) is None


def random_ages_run(topology, information, hold, oldest, seed=0):
    """A simulation in which every edge holds information of a random age up to ``oldest``:
    TDMA slots of oldest / (2N) with half of the packets lost, at most one in a row."""
    n = topology.n_agents
    still = formation_from_expressions(n, ["0", "0"])
    x0 = np.random.default_rng(seed).normal(size=(n, 2))
    channel = Tdma(
        oldest / (2 * n),
        tuple(range(n)),
        information,
        hold,
        LossModel("gilbert-elliott", burst_start=0.7, burst_end=1.0, seed=seed),
    )
    r = run(
        Fleet(topology, K1, K2, x0, np.zeros((n, 2))),
        still,
        duration=80.0,
        dt=oldest / (2 * n) / 4,
        output_dt=oldest,
        channel=channel,
    )
    return r


@pytest.mark.parametrize("information", ["messages", "relative"])
def test_information_younger_than_the_tolerance_keeps_the_fleet_converging(information):
    # ages up to 0.95 h* (rounds of h*/2, one loss in a row at most): the bound says stable
    topology = graph.random(6, 2.0, (0.5, 1.5), seed=3)
    bound = age_tolerance(K1, K2, topology.laplacian().toarray(), information)
    r = random_ages_run(topology, information, "zero-order", 0.95 * bound)
    age = r.extra["information_age"][1]
    assert age.max() <= 0.95 * bound + 1e-9
    size = np.abs(r.position).max(axis=(1, 2))
    assert size[-1] < 1e-3 * size[0]


# ------------------------------------------------------------- the Monte Carlo estimate
def test_the_estimate_without_losses_is_the_monodromy_rate():
    lap = graph.cycle(5).laplacian().toarray()
    exact = tdma_verdict(K1, K2, lap, 0.5, list(range(5)))
    estimate = estimate_loss(
        K1, K2, lap, 0.5, list(range(5)), "messages", "zero-order", LossModel(), runs=50, rounds=60
    )
    assert estimate.rate == pytest.approx(exact.convergence_rate, rel=2e-3)
    assert estimate.converging == 1.0


@pytest.mark.parametrize(
    ("information", "hold", "build", "slot"),
    [
        ("messages", "zero-order", lambda: graph.cycle(5), 0.5),
        ("relative", "zero-order", lambda: graph.random(6, 2.0, (0.5, 1.5), seed=0), 0.15),
        ("relative", "first-order", lambda: graph.cycle(5), 0.2),
    ],
)
def test_the_estimate_agrees_with_batched_simulations(information, hold, build, slot):
    topology = build()
    n = topology.n_agents
    loss = LossModel("independent", 0.3, seed=7)
    estimate = estimate_loss(
        K1, K2, topology.laplacian().toarray(), slot, list(range(n)), information, hold, loss
    )
    runs = 40
    still = formation_from_expressions(n, ["0", "0"])
    x0 = np.random.default_rng(1).normal(size=(runs, n, 2))
    channel = Tdma(slot, tuple(range(n)), information, hold, loss)
    r = run(
        Fleet(topology, K1, K2, x0, np.zeros((runs, n, 2))),
        still,
        duration=150.0,
        dt=slot / math.ceil(slot / 0.05),
        output_dt=slot * n,
        channel=channel,
    )
    size = np.log(np.abs(np.concatenate([r.position, r.velocity], -1)).max(axis=(2, 3)))
    late = r.times.size // 3
    rates = np.array([-np.polyfit(r.times[late:], size[late:, b], 1)[0] for b in range(runs)])
    # measured: within 2.1 combined standard errors (0.004-0.006 1/s) on these three
    spread = math.hypot(
        (estimate.rate_interval[1] - estimate.rate) / 1.96, rates.std(ddof=1) / math.sqrt(runs)
    )
    assert rates.mean() == pytest.approx(estimate.rate, abs=4 * spread + 0.005)


def test_range_losses_enter_the_estimate_at_the_formation_s_spacing():
    # a pentagon of radius 10 m held still: every link is 11.76 m long, and a linear range
    # model to 30 m loses 39.2 % of the packets there
    topology, n, slot = graph.cycle(5), 5, 0.5
    form = formation_from_expressions(n, ["10*cos(2*pi*i/N)", "10*sin(2*pi*i/N)"])
    model = RangeModel(30.0, "linear")
    loss = LossModel("none", seed=7, range_model=model)
    lap = topology.laplacian().toarray()
    args = (K1, K2, lap, slot, list(range(n)), "messages", "zero-order")
    with_range = estimate_loss(*args, loss, formation=form)
    # the same losses drawn as independent ones: an independent route to the same figure
    q = 1.0 - model.success(np.array([20.0 * math.sin(math.pi / 5)]))[0]
    independent = estimate_loss(*args, LossModel("independent", q, seed=3))
    spread = math.hypot(*((e.rate_interval[1] - e.rate) / Z95 for e in (with_range, independent)))
    # measured: 0.3956 and 0.3919 1/s (0.6 combined standard errors)
    assert with_range.rate == pytest.approx(independent.rate, abs=4 * spread)
    # without the formation the range limit is left out: a faster, lossless rate
    assert estimate_loss(*args, loss).rate > with_range.rate + 0.1
    # and 40 batched runs of the engine, whose losses follow the actual distances,
    # converge at the estimated rate (measured 0.405 +- 0.011 against 0.396; 60 s keeps
    # the 10 m formation's errors above rounding)
    runs = 40
    start = form.evaluate(np.array([0.0])).position[0]
    x0 = start + 0.5 * np.random.default_rng(1).normal(size=(runs, n, 2))
    r = run(
        Fleet(topology, K1, K2, x0, np.zeros((runs, n, 2))),
        form,
        duration=60.0,
        dt=0.05,
        output_dt=slot * n,
        channel=Tdma(slot, tuple(range(n)), loss=loss),
    )
    error = r.position - form.evaluate(r.times).position[:, None]
    size = np.log(np.abs(np.concatenate([error, r.velocity], -1)).max(axis=(2, 3)))
    late = r.times.size // 3
    rates = np.array([-np.polyfit(r.times[late:], size[late:, b], 1)[0] for b in range(runs)])
    spread = math.hypot(spread, rates.std(ddof=1) / math.sqrt(runs))
    assert rates.mean() == pytest.approx(with_range.rate, abs=4 * spread + 0.005)


def test_the_wilson_interval():
    low, high = wilson(1.0, 200)
    assert high == 1.0 and low == pytest.approx(0.9812, abs=1e-4)
    low, high = wilson(0.5, 100)
    assert low == pytest.approx(0.4038, abs=1e-3) and high == pytest.approx(0.5962, abs=1e-3)


# ------------------------------------------------------------------ the first-order hold
def simulated_rate(topology, slot, information, hold, duration=120.0):
    n = topology.n_agents
    still = formation_from_expressions(n, ["0", "0"])
    x0 = np.random.default_rng(1).normal(size=(n, 2))
    channel = Tdma(slot, tuple(range(n)), information, hold)
    r = run(
        Fleet(topology, K1, K2, x0, np.zeros((n, 2))),
        still,
        duration=duration,
        dt=slot / math.ceil(slot / 0.05),
        output_dt=slot * n,
        channel=channel,
    )
    size = np.log(np.abs(np.concatenate([r.position, r.velocity], -1)).max(axis=(1, 2)))
    half = size.size // 2
    return np.polyfit(r.times[half:], size[half:], 1)[0]


@pytest.mark.parametrize("information", ["messages", "relative"])
@pytest.mark.parametrize("seed", [0, 1])
def test_the_first_order_hold_monodromy_predicts_the_simulated_rate(information, seed):
    topology = graph.random(6, 2.0, (0.5, 1.5), seed=seed)
    slot = 0.1
    certified = tdma_verdict(
        K1, K2, topology.laplacian().toarray(), slot, list(range(6)), information, "first-order"
    )
    simulated = simulated_rate(topology, slot, information, "first-order")
    assert simulated == pytest.approx(-certified.convergence_rate, abs=0.01)
    zero = tdma_verdict(K1, K2, topology.laplacian().toarray(), slot, list(range(6)), information)
    # the hold matters: for the rate on message links; on relative ones the rate is the
    # centre's (0.6 1/s either way) and the hold moves the first unstable slot
    if information == "messages":
        assert abs(zero.convergence_rate - certified.convergence_rate) > 0.01
    else:
        assert abs(zero.longest_stable_slot - certified.longest_stable_slot) > 0.01


def test_a_first_order_hold_extrapolates_the_held_position():
    topology = graph.cycle(3)
    x0, v0 = np.array([[0.0], [1.0], [2.0]]), np.array([[0.0], [0.5], [0.0]])
    channel = Tdma(10.0, (0, 1, 2), "messages", "first-order")
    history = channel.history(x0, v0, shoal.sim.protocol.EdgeList.from_topology(topology))
    edges = shoal.sim.protocol.EdgeList.from_topology(topology)
    hx, hv = channel.heard(x0, v0, edges, 4.0, history)
    # nothing received yet: each receiver extrapolates the initial packet by 4 s
    assert np.allclose(hx[:, 0], x0[edges.senders, 0] + 4.0 * v0[edges.senders, 0])
    assert np.allclose(hv[:, 0], v0[edges.senders, 0])


# -------------------------------------------------------------------------- the outputs
def test_a_lossy_run_counts_its_packets_and_ages():
    topology = graph.cycle(5)
    still = formation_from_expressions(5, ["0", "0"])
    x0 = np.random.default_rng(1).normal(size=(5, 2))
    channel = Tdma(0.5, tuple(range(5)), loss=LossModel("independent", 0.25, seed=2))
    r = run(
        Fleet(topology, K1, K2, x0, np.zeros((5, 2))),
        still,
        duration=100.0,
        dt=0.05,
        output_dt=0.05,
        channel=channel,
    )
    received = r.extra["packets_received"][1][-1]
    lost = r.extra["packets_lost"][1][-1]
    # every slot start in (0, 100] is one packet to one receiver (the 5-cycle: one edge each)
    assert received.sum() + lost.sum() == 200
    assert lost.sum() / 200 == pytest.approx(0.25, abs=0.12)
    age = r.extra["information_age"][1]
    # ages grow at 1 s/s and drop to zero at every packet received; a lost packet lets
    # an edge's age pass the round (2.5 s)
    assert np.all(age >= -1e-12) and age.max() >= 5.0 - 1e-9
    gaps = np.diff(age, axis=0)
    assert np.allclose(gaps[gaps > 0], 0.05)
    # the channel's run 0 of a batch of 3 is the single run, bit for bit
    batch = run(
        Fleet(topology, K1, K2, np.stack([x0, 2 * x0, x0]), np.zeros((3, 5, 2))),
        still,
        duration=100.0,
        dt=0.05,
        output_dt=0.05,
        channel=channel,
    )
    assert np.array_equal(batch.position[:, 0], r.position)
    assert np.array_equal(batch.extra["packets_lost"][1][:, 0], r.extra["packets_lost"][1])
    assert not np.array_equal(batch.extra["packets_lost"][1][:, 2], r.extra["packets_lost"][1])


def test_a_range_limit_switches_the_live_graph():
    # two agents hear each other; the formation pulls them 40 m apart, past a 30 m range
    topology = graph.Topology.from_edges([[1, 2], [2, 1]])
    apart = formation_from_expressions(2, ["20*(2*i - 3)*min(t/20, 1)"])
    channel = Tdma(0.5, (0, 1), loss=LossModel(range_model=RangeModel(30.0)))
    r = run(
        Fleet(topology, K1, K2, np.zeros((2, 1)), np.zeros((2, 1))),
        apart,
        duration=40.0,
        dt=0.05,
        output_dt=0.5,
        channel=channel,
    )
    tree = r.extra["live_spanning_tree"][1]
    in_range = r.extra["link_in_range"][1]
    gap = np.abs(r.position[:, 1, 0] - r.position[:, 0, 0])
    assert np.array_equal(in_range[:, 0].astype(bool), gap <= 30.0)
    assert tree[0] == 1 and tree[-1] == 0
    assert r.extra["packets_lost"][1][-1].sum() > 0


def cli(*args, cwd):
    return subprocess.run(
        [sys.executable, "-m", "shoal.cli", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=180,
    )


def scenario_with(tmp_path, table, duration="60.0"):
    text = shoal.scenario.load.packaged_text("paper-sim1").replace(
        "[simulation]", "[channel]\n" + table + "\n\n[simulation]"
    )
    text = text.replace("duration = 60.0", f"duration = {duration}")
    path = tmp_path / "s.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_design_and_simulate_a_lossy_fleet(tmp_path):
    table = (
        'kind = "tdma"\nslot = 2.0\nloss = "independent"\nloss_probability = 0.1\nmax_range = 40.0'
    )
    path = scenario_with(tmp_path, table, "30.0")
    proc = cli("design", str(path), "--json", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    channel = json.loads(proc.stdout)["channel"]
    assert channel["stable"] is True and channel["stable_is_estimate"] is True
    assert channel["loss_estimate"]["label"].startswith("Monte Carlo estimate")
    low, high = channel["loss_estimate"]["convergence_rate_95"]
    assert 0 < low < high < channel["convergence_rate"]  # losses slow the lossless rate
    assert channel["age_tolerance"] == pytest.approx(0.8185, abs=1e-3)
    assert channel["losses_in_a_row_tolerated"] is None  # a 10 s round is older than that
    proc = cli("simulate", str(path), "-o", "out", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())["metrics"]["channel"]
    with xr.open_dataset(tmp_path / "out" / "result.nc") as ds:
        assert ds["information_age"].dims == ("time", "edge")
        assert list(ds["edge_receiver"].values) == [1, 2, 3, 4, 5]
        assert list(ds["edge_sender"].values) == [5, 1, 2, 3, 4]
        lost = int(ds["packets_lost"].values[-1].sum())
        assert summary["packets_lost"] == lost
        assert summary["max_information_age"] == pytest.approx(float(ds.information_age.max()))
    assert summary["spanning_tree_fraction"] == 1.0
    assert (tmp_path / "out" / "figures" / "links.png").stat().st_size > 10_000


@pytest.mark.parametrize(
    ("table", "key"),
    [
        (
            'kind = "tdma"\nslot = 1.0\nloss = "independent"\nloss_probability = 1.5',
            "channel.loss_probability",
        ),
        ('kind = "tdma"\nslot = 1.0\nloss = "independent"', "channel.loss_probability"),
        ('kind = "tdma"\nslot = 1.0\nloss_probability = 0.1', "channel.loss_probability"),
        (
            'kind = "tdma"\nslot = 1.0\nloss = "gilbert-elliott"\nburst_start = 0.1',
            "channel.burst_end",
        ),
        ('kind = "tdma"\nslot = 1.0\nloss = "bursty"', "channel.loss"),
        ('kind = "tdma"\nslot = 1.0\nmax_range = -5.0', "channel.max_range"),
        ('kind = "tdma"\nslot = 1.0\nrange_model = "linear"', "channel.range_model"),
        (
            'kind = "tdma"\nslot = 1.0\nmax_range = 100.0\nsource_level = 170.0',
            "channel.source_level",
        ),
        ('kind = "tdma"\nslot = 1.0\nquantize = true', "channel.packet_bytes"),
        (
            'kind = "tdma"\nslot = 1.0\nquantize = true\npacket_bytes = 4\nposition_span = 1000.0\n'
            "velocity_span = 5.0",
            "channel.packet_bytes",
        ),
        ('kind = "tdma"\nslot = 1.0\nhold = "third-order"', "channel.hold"),
        ('kind = "tdma"\nslot = 1.0\nseed = -1', "channel.seed"),
        ('kind = "tdma"\nslot = 1.0\npacket_bytes = 32', "channel.packet_bytes"),
    ],
)
def test_bad_loss_input_names_its_key(tmp_path, table, key):
    # in-process: the one-line message starts with the key (the CLI's exit 2 just below)
    with pytest.raises(shoal.ScenarioError) as caught:
        shoal.load_scenario(scenario_with(tmp_path, table))
    assert str(caught.value).startswith(key), str(caught.value)
    assert "\n" not in str(caught.value)


def test_bad_loss_input_on_the_command_line_exits_2(tmp_path):
    table = 'kind = "tdma"\nslot = 1.0\nloss = "independent"\nloss_probability = 1.5'
    proc = cli("design", str(scenario_with(tmp_path, table)), cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.startswith("error: channel.loss_probability"), proc.stderr
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


def test_the_adaptive_integrator_refuses_tdma():
    topology = graph.cycle(5)
    still = formation_from_expressions(5, ["0", "0"])
    with pytest.raises(shoal.ScenarioError, match="adaptive"):
        run(
            Fleet(topology, K1, K2, np.ones((5, 2)), np.zeros((5, 2))),
            still,
            duration=10.0,
            dt=0.05,
            output_dt=0.5,
            channel=Tdma(0.5, tuple(range(5))),
            integrator="adaptive",
        )


@pytest.mark.parametrize(
    ("table", "why"),
    [
        (
            'kind = "tdma"\nslot = 0.5\nloss = "independent"\nloss_probability = 1.0',
            "every packet lost",
        ),
        (
            'kind = "tdma"\nslot = 0.5\nloss = "gilbert-elliott"\nburst_start = 1.0\n'
            "burst_end = 0.0",
            "every packet lost",
        ),  # stuck in a burst that loses all
        ('kind = "tdma"\nslot = 0.5\nmax_range = 1e-9', "every link out of range"),
    ],
)
def test_links_that_carry_nothing_fail_the_design(tmp_path, table, why):
    # issue 21: no packet ever arrives, so no formation forms, whatever the lossless map says
    proc = cli("design", str(scenario_with(tmp_path, table)), "--json", cwd=tmp_path)
    assert proc.returncode == 1, proc.stderr
    out = json.loads(proc.stdout)
    assert out["channel"]["stable"] is False
    assert any(f"the links carry nothing ({why})" in line for line in out["failures"]), out
