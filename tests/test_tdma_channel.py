"""Time-slotted links (TDMA, issue 12): the round's monodromy against simulation (the
convergence rate it predicts and the first slot at which stability is lost), both
information models, the paper's graph and random digraphs; short slots tend to ideal links;
bad channel input names its key."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

import shoal
from shoal import graph
from shoal.certify.tdma import tdma_verdict
from shoal.certify.tdma_monodromy import round_monodromy
from shoal.channels.tdma import Tdma
from shoal.formation import formation_from_expressions
from shoal.sim import Fleet, run

K1 = np.array([-2.0, -1.2])
K2 = np.array([0.34164079, 0.73301102])  # Theorem 2's K2 for K1 on the 5-cycle


def simulated_rate(topology, slot, information, duration=120.0):
    """Slope (1/s) of log max |e| over the run's second half, sampled once per round."""
    n = topology.n_agents
    still = formation_from_expressions(n, ["0", "0"])
    x0 = np.random.default_rng(1).normal(size=(n, 2))
    channel = Tdma(slot, tuple(range(n)), information)
    r = run(
        Fleet(topology, K1, K2, x0, np.zeros((n, 2))),
        still,
        duration=duration,
        dt=min(0.05, slot / 2),
        output_dt=slot * n,
        channel=channel,
    )
    size = np.log(np.abs(np.concatenate([r.position, r.velocity], -1)).max(axis=(1, 2)))
    half = size.size // 2
    return np.polyfit(r.times[half:], size[half:], 1)[0]


def verdict(topology, slot, information):
    return tdma_verdict(
        K1, K2, topology.laplacian().toarray(), slot, list(range(topology.n_agents)), information
    )


GRAPHS = [("cycle", lambda: graph.cycle(5))] + [
    (f"random {s}", lambda s=s: graph.random(6, 2.0, (0.5, 1.5), seed=s)) for s in range(10)
]


@pytest.mark.parametrize("information", ["messages", "relative"])
@pytest.mark.parametrize(("name", "build"), GRAPHS, ids=[g[0] for g in GRAPHS])
def test_the_monodromy_predicts_the_simulated_convergence_rate(name, build, information):
    topology = build()
    certified = verdict(topology, 0.5, information)
    assert certified.spectral_radius < 1.0
    simulated = simulated_rate(topology, 0.5, information)
    # measured: within 0.006 1/s of -ln(rho) / round on these graphs (rates 0.02 to 0.6)
    assert simulated == pytest.approx(-certified.convergence_rate, abs=0.01), (
        simulated,
        certified.convergence_rate,
    )


def growth_rate(topology, slot, information, duration=80.0, k2=K2, hold="zero-order"):
    n = topology.n_agents
    still = formation_from_expressions(n, ["0", "0"])
    x0 = np.random.default_rng(1).normal(size=(n, 2))
    steps = int(np.ceil(slot / 0.05))  # steps per slot: the output (once a slot) is a multiple
    r = run(
        Fleet(topology, K1, k2, x0, np.zeros((n, 2))),
        still,
        duration=duration,
        dt=slot / steps,
        output_dt=slot,
        channel=Tdma(slot, tuple(range(n)), information, hold),
    )
    if r.partial:  # passed the divergence bound (1e12) early: growing fast
        return np.inf
    size = np.log(np.abs(np.concatenate([r.position, r.velocity], -1)).max(axis=(1, 2)))
    late, mid = r.times >= duration - 20, (r.times >= duration - 60) & (r.times < duration - 40)
    return (size[late].mean() - size[mid].mean()) / 40.0


# Where the round has a margin (scanned at 0.01 s on each graph): relative information at
# 3 K2 (zero-order hold) and at K2 (first-order hold) on all eleven graphs; messages only
# with a first-order hold at 3 K2 on the 5-cycle (at K2, and with a zero-order hold, every
# slot scanned is stable on all of them).
MARGIN_CASES = (
    [("relative", "zero-order", 3.0, name, build) for name, build in GRAPHS]
    + [("relative", "first-order", 1.0, name, build) for name, build in GRAPHS]
    + [("messages", "first-order", 3.0, GRAPHS[0][0], GRAPHS[0][1])]
)


@pytest.mark.parametrize(
    ("information", "hold", "scale", "name", "build"),
    MARGIN_CASES,
    ids=[f"{c[0]}-{c[1]}-{c[2]:g}K2-{c[3]}" for c in MARGIN_CASES],
)
def test_the_first_unstable_slot_agrees_with_simulation(information, hold, scale, name, build):
    topology = build()
    k2 = scale * K2
    first = tdma_verdict(
        K1,
        k2,
        topology.laplacian().toarray(),
        0.01,
        list(range(topology.n_agents)),
        information,
        hold,
    ).longest_stable_slot
    assert first is not None and 0.02 < first < 1.0
    below = growth_rate(topology, 0.95 * first, information, k2=k2, hold=hold)
    above = growth_rate(topology, 1.05 * first, information, k2=k2, hold=hold)
    assert below < 0 < above, (first, below, above)


def test_messages_over_slots_on_the_paper_graph_hold_for_every_slot_scanned():
    # Theorem 2's gains: each vehicle's own loop is stable and the held values only feed
    # it, so longer rounds only slow the coupling (rho = 0.22 at 0.5 s, 0.0097 at 5 s)
    result = verdict(graph.cycle(5), 0.5, "messages")
    assert result.scanned and result.longest_stable_slot is None and result.every_slot_stable
    assert result.spectral_radius == pytest.approx(0.2243, abs=1e-4)


def test_the_monodromy_of_a_short_slot_is_the_ideal_flow_over_a_round():
    # as the slot shrinks, what is held is what is current: the round's map of e tends to
    # exp((I (x) A - L (x) G) N T_s), at first order in T_s
    cycle = graph.cycle(5)
    lap = cycle.laplacian().toarray()
    import scipy.linalg

    G = np.array([[0.0, 0.0], K2])
    ideal = np.kron(np.eye(5), shoal.certify.theory.center_matrix(K1)) - np.kron(lap, G)
    gaps = []
    for slot in (0.02, 0.01, 0.005):
        m = round_monodromy(K1, K2, lap, slot, range(5))[:10, :10]
        gaps.append(np.abs(m - scipy.linalg.expm(ideal * 5 * slot)).max())
    assert gaps[0] > gaps[1] > gaps[2]
    assert 1.6 < gaps[0] / gaps[1] < 2.5 and 1.6 < gaps[1] / gaps[2] < 2.5


def test_a_short_slot_converges_to_the_ideal_run():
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
        np.abs(run(**args, channel=Tdma(slot, tuple(range(5)))).position - ideal.position).max()
        for slot in (0.04, 0.02, 0.01)
    ]
    assert gaps[0] > gaps[1] > gaps[2] > 0
    assert 1.5 < gaps[0] / gaps[1] < 2.5 and 1.5 < gaps[1] / gaps[2] < 2.5


def cli(*args, cwd):
    return subprocess.run(
        [sys.executable, "-m", "shoal.cli", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=120,
    )


def scenario_with(tmp_path, table):
    text = shoal.scenario.load.packaged_text("paper-sim1").replace(
        "[simulation]", "[channel]\n" + table + "\n\n[simulation]"
    )
    path = tmp_path / "s.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_design_reports_the_round_and_its_convergence(tmp_path):
    table = 'kind = "tdma"\npacket_bytes = 32\nbit_rate = 80.0\nguard = 0.3'  # 3.5 s slots
    proc = cli("design", str(scenario_with(tmp_path, table)), "--json", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    channel = json.loads(proc.stdout)["channel"]
    assert channel["kind"] == "tdma" and channel["stable"] is True
    assert channel["slot"] == pytest.approx(3.5) and channel["round"] == pytest.approx(17.5)
    want = verdict(graph.cycle(5), 3.5, "messages")
    # another process, another LAPACK path: the eigenvalues agree to rounding, not bits
    assert channel["spectral_radius"] == pytest.approx(want.spectral_radius, rel=1e-9)
    assert channel["time_to_hundredth"] == pytest.approx(want.time_to_hundredth, rel=1e-9)
    assert channel["every_slot_stable"] is True


def test_an_unstable_round_fails_design_with_its_growth(tmp_path):
    # relative links on this digraph lose stability past a 0.18 s slot (see above): at
    # 0.2 s slots shoal design must say so and exit 1
    topology = graph.random(6, 2.0, (0.5, 1.5), seed=0)
    receivers, senders, weights = topology.edges
    rows = ", ".join(
        f"[{s + 1}, {r + 1}, {float(w)!r}]"
        for r, s, w in zip(receivers, senders, weights, strict=True)
    )
    text = f"""name = "slots"
dimension = 2
[topology]
kind = "edges"
agents = 6
edges = [{rows}]
[formation]
position = ["0", "0"]
velocity = ["0", "0"]
[gains]
K1 = [-2.0, -1.2]
K2 = [{float(K2[0])!r}, {float(K2[1])!r}]
[initial.random]
seed = 1
[channel]
kind = "tdma"
slot = 0.2
information = "relative"
"""
    path = tmp_path / "slots.toml"
    path.write_text(text, encoding="utf-8")
    assert not verdict(topology, 0.2, "relative").spectral_radius < 1.0
    proc = cli("design", str(path), "--json", cwd=tmp_path)
    assert proc.returncode == 1, proc.stderr
    out = json.loads(proc.stdout)
    assert out["channel"]["stable"] is False and out["stability"]["stable"] is True
    assert any("the round's map grows errors by" in line for line in out["failures"])


@pytest.mark.parametrize(
    ("table", "key"),
    [
        ('kind = "tdma"', "channel.slot"),
        ('kind = "tdma"\nslot = 1.0\nbit_rate = 80.0', "channel.slot"),
        ('kind = "tdma"\nslot = -1.0', "channel.slot"),
        ('kind = "tdma"\nslot = 1.0\norder = [1, 2, 3, 4, 4]', "channel.order"),
        ('kind = "tdma"\nslot = 1.0\norder = [1, 2, 3]', "channel.order"),
        ('kind = "tdma"\nslot = 1.0\ninformation = "gossip"', "channel.information"),
    ],
)
def test_bad_tdma_input_names_its_key(tmp_path, table, key):
    proc = cli("design", str(scenario_with(tmp_path, table)), cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {key}"), lines


MARGINAL_K1 = np.array([-0.25, 0.0])  # the paper's Simulations 2 and 3: centre modes +-0.5j


@pytest.mark.parametrize(
    "build",
    [lambda: graph.cycle(5), lambda: graph.random(6, 2.0, (0.5, 1.5), seed=4)],
    ids=["cycle", "random 4"],
)
def test_the_slots_damp_a_moving_centre_as_the_centre_pair_predicts(build):
    # With centre modes on the imaginary axis the slots move the centre pair of the
    # monodromy off the unit circle. The simulation, sampled once per round after the
    # shape's transient, must be Re(b_i mu^k) for that very mu (a wrong mu leaves a large
    # residual), and the fitted b_i must have the eigenvector's distortion.
    topology = build()
    n = topology.n_agents
    k2 = shoal.certify.theory.theorem2_gain(
        MARGINAL_K1, topology.lambda2_real_part().lower_bound
    ).K2
    lap = topology.laplacian().toarray()
    xi = topology.left_null_vector()
    slot = 2.0
    v = tdma_verdict(MARGINAL_K1, k2, lap, slot, list(range(n)), "messages", left_vector=xi)
    assert v.stable and v.ideal_centre_rate == pytest.approx(0.0, abs=1e-12)
    assert -0.2 < v.centre_rate < -0.005  # the centre's oscillation decays over the slots
    mu_all = np.linalg.eigvals(round_monodromy(MARGINAL_K1, k2, lap, slot, range(n)))
    # the slower centre eigenvalue: the one whose modulus the verdict reports
    mu = mu_all[np.argmin(np.abs(np.abs(mu_all) - v.spectrum.centre_factor))]
    assert math.log(abs(mu)) / (n * slot) == pytest.approx(v.centre_rate, rel=1e-9)
    still = formation_from_expressions(n, ["0", "0"])
    x0 = np.random.default_rng(1).normal(size=(n, 2)) + np.array([3.0, 0.0])
    # a whole number of rounds: one sample per round (the run also saves its last instant)
    duration = n * slot * round(250.0 / (n * slot))
    r = run(
        Fleet(topology, MARGINAL_K1, k2, x0, np.zeros((n, 2))),
        still,
        duration=duration,
        dt=0.05,
        output_dt=n * slot,
        channel=Tdma(slot, tuple(range(n))),
    )
    late = r.times >= 150.0
    power = mu ** np.arange(r.times.size)[late]
    real = abs(mu.imag) < 1e-9  # on random digraphs the slots split the pair on the real axis
    basis = power.real[:, None] if real else np.stack([power.real, -power.imag], axis=1)
    fitted = np.linalg.lstsq(basis, r.position[late, :, 0], rcond=None)[0]  # (1 or 2, agent)
    residual = np.abs(basis @ fitted - r.position[late, :, 0]).max()
    b = fitted[0] + (0.0 if real else 1j * fitted[1])
    centre = xi @ b
    assert residual < 1e-5 * abs(centre)
    distortion = np.sqrt(np.mean(np.abs(b - centre) ** 2)) / abs(centre)
    assert distortion == pytest.approx(v.spectrum.centre_distortion, rel=1e-4)


def test_relative_links_leave_the_centre_alone_and_can_fail_at_long_rounds():
    cycle = graph.cycle(5)
    k2 = shoal.certify.theory.theorem2_gain(MARGINAL_K1, cycle.lambda2_real_part().lower_bound).K2
    v = tdma_verdict(
        MARGINAL_K1,
        k2,
        cycle.laplacian().toarray(),
        2.0,
        range(5),
        "relative",
        left_vector=cycle.left_null_vector(),
    )
    # the centre's mode has no held term under relative information: it stays put
    assert v.centre_rate == pytest.approx(0.0, abs=1e-9)
    assert v.spectrum.centre_distortion < 1e-8
    assert not v.stable and v.convergence_rate < -0.5  # a 10 s round is far too long
    still = formation_from_expressions(5, ["0", "0"])
    x0 = np.random.default_rng(1).normal(size=(5, 2))
    r = run(
        Fleet(cycle, MARGINAL_K1, k2, x0, np.zeros((5, 2))),
        still,
        duration=60.0,
        dt=0.05,
        output_dt=1.0,
        channel=Tdma(2.0, tuple(range(5)), "relative"),
    )
    assert r.partial or np.abs(r.position[-1]).max() > 1e3
