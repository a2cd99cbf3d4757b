"""A safety filter that knows the others from TDMA packets (``sensing = "messages"``).

The robust row against the true one at states drawn inside and on the edge of the
uncertainty set; the compiled loop's estimates against the numpy path's log; the paper's
runs over TDMA kept apart; stale packets without the margin collide where the margin keeps
the pair apart; and the design's refusals where no age bound holds."""

import json
import subprocess
import sys

import numpy as np
import pytest

import shoal
from shoal.certify.barrier import pair_row, robust_pair_row
from shoal.channels.packet_loss import LossKind, LossModel
from shoal.channels.tdma import Tdma
from shoal.errors import ScenarioError
from shoal.formation.building import formation_from_expressions
from shoal.graph.families import cycle
from shoal.output.metrics import formation_verdict
from shoal.output.safety_summary import closest_per_time, safety_summary
from shoal.scenario.load import packaged_text
from shoal.sim import Fleet, run
from shoal.sim.safety import Safety
from shoal.sim.safety_filter import filter_commands


def _settings(distance, limit, gain):
    return Safety(distance, limit, 50.0, gain, True, "messages").settings()


def _direction(rng, radius):
    direction = rng.normal(size=2)
    return radius * direction / np.linalg.norm(direction)


def _on_sphere(rng, radius):
    # on the set's edge half the time, inside it otherwise
    return _direction(rng, radius) * rng.choice([1.0, rng.uniform()])


def test_the_robust_row_implies_the_true_row_for_every_state_it_covers():
    # a command that keeps the row written from the estimate keeps the row of the true state,
    # for truths drawn within (P, V) of the estimate, half of them on the set's edge; the
    # slack left is never below -1e-9 (the rows' rounding is 1e-13 at these magnitudes)
    rng = np.random.default_rng(5)
    checked = tight = 0
    for _ in range(20000):
        distance, limit, gain = rng.uniform(0.2, 2.0), rng.uniform(0.3, 3.0), rng.uniform(0.1, 3)
        settings = _settings(distance, limit, gain)
        bound = np.sqrt(2.0) * limit
        age = rng.uniform(0.0, 1.0)
        spread_p, spread_v = 0.5 * bound * age * age, bound * age
        dp = _direction(rng, distance + rng.uniform(0.0, 6.0) + 1.01 * spread_p)
        dv = rng.normal(0.0, 2.0, 2)
        mi, mj = rng.normal(0.0, 0.3 * limit, 2), rng.normal(0.0, 0.3 * limit, 2)
        reach = bound + np.linalg.norm(mi)
        ax, ay, c = robust_pair_row(*dp, *dv, *mi, *mj, settings, spread_p, spread_v, reach)
        true_p = dp + _on_sphere(rng, spread_p)
        true_v = dv + _on_sphere(rng, spread_v)
        if np.linalg.norm(true_p) <= distance:
            continue
        tx, ty, tc = pair_row(*true_p, *true_v, *mi, *mj, distance, 2 * limit, gain, 0.5, limit)
        for _ in range(8):  # commands in the box that keep the robust row
            u = rng.uniform(-limit, limit, 2)
            if ax * u[0] + ay * u[1] > c:
                u = u - (ax * u[0] + ay * u[1] - c) * np.array([ax, ay])
                if np.abs(u).max() > limit:
                    continue
            checked += 1
            slack = tc - (tx * u[0] + ty * u[1])
            tight += slack < 0.05 * limit
            assert slack >= -1e-9
    # measured: 120590 commands, 230 of them within 5 % of the limit of the true row's edge
    assert checked > 50000 and tight > 100


def test_without_uncertainty_the_robust_row_is_the_row_itself():
    rng = np.random.default_rng(8)
    for _ in range(2000):
        distance, limit, gain = rng.uniform(0.2, 2.0), rng.uniform(0.3, 3.0), rng.uniform(0.1, 3)
        dp = _direction(rng, distance + rng.uniform(0.01, 6.0))
        dv, mi, mj = rng.normal(0, 2, 2), rng.normal(0, 0.5, 2), rng.normal(0, 0.5, 2)
        robust = robust_pair_row(*dp, *dv, *mi, *mj, _settings(distance, limit, gain), 0, 0, 3)
        plain = pair_row(*dp, *dv, *mi, *mj, distance, 2 * limit, gain, 0.5, limit)
        np.testing.assert_allclose(robust, plain, rtol=1e-12, atol=1e-12 * abs(plain[2]))


def _packed(n=8, seed=11):
    rng = np.random.default_rng(seed)
    p = rng.uniform(-2.5, 2.5, (n, 2))
    v = rng.normal(0, 0.5, (n, 2))
    fleet = Fleet(cycle(n), np.array([-0.5, -1.0]), np.array([1.0, 1.5]), p, v)
    form = formation_from_expressions(n, ["4*cos(2*pi*(i-1)/N)", "4*sin(2*pi*(i-1)/N)"])
    return fleet, form


def test_compiled_packets_agree_with_the_numpy_paths_log(monkeypatch):
    # the compiled loop extrapolates the held packets in place; the numpy path rebuilds every
    # estimate from the run's log of packets: the same fleet to 1e-9 m, the same counts
    from shoal.sim import rk4

    fleet, form = _packed()
    safety = Safety(0.4, 1.5, 6.0, limit_command=True, sensing="messages")
    channel = Tdma(0.02, tuple(range(8)))
    compiled = run(
        fleet, form, channel=channel, duration=6.0, dt=0.01, output_dt=0.1, safety=safety
    )
    monkeypatch.setattr(rk4, "fast_paths", lambda loop, n_axes: None)
    numpy_path = run(
        fleet, form, channel=channel, duration=6.0, dt=0.01, output_dt=0.1, safety=safety
    )
    assert compiled.extra["safety_active"][1].any()
    np.testing.assert_allclose(compiled.position, numpy_path.position, atol=1e-9)
    assert compiled.safety_counts.tolist() == numpy_path.safety_counts.tolist()
    least, _ = closest_per_time(compiled.position)
    assert least.min() >= 0.4  # measured 0.627 m from a 0.703 m start


def test_messages_over_ideal_links_is_sensing_by_range():
    fleet, form = _packed()
    by_range = run(
        fleet, form, duration=4.0, dt=0.01, output_dt=0.1, safety=Safety(0.4, 1.5, 6.0, 1.0, True)
    )
    packets = run(
        fleet,
        form,
        duration=4.0,
        dt=0.01,
        output_dt=0.1,
        safety=Safety(0.4, 1.5, 6.0, 1.0, True, "messages"),
    )
    assert np.array_equal(by_range.position, packets.position)


def _two_closing(robust, age_slot, steps=1500, dt=0.002):
    # two vehicles driven head-on at 1.5 m/s each by their nominal commands, each knowing the
    # other only from a packet sent every age_slot s (a two-slot TDMA); Euler steps of 2 ms
    limit, distance = 1.0, 0.5
    settings = Safety(distance, limit, 50.0, 1.0, True, "messages").settings()
    p = np.array([[[-3.0, 0.0], [3.0, 0.0]]])
    v = np.array([[[1.5, 0.0], [-1.5, 0.0]]])
    packet_p, packet_v, sent = p.copy(), v.copy(), np.zeros(2)
    least = np.inf
    for k in range(steps):
        t = k * dt
        for j in range(2):
            if t >= sent[j] + 2 * age_slot - 1e-12:
                packet_p[0, j], packet_v[0, j], sent[j] = p[0, j], v[0, j], t
        age = t - sent
        seen_p = packet_p + age[None, :, None] * packet_v
        if not robust:  # the last packets taken as the current states
            seen_p, age = packet_p.copy(), np.zeros(2)
        nominal = 0.2 * (np.array([[[3.0, 0.0], [-3.0, 0.0]]]) - v)
        u, _ = filter_commands(
            p, v, np.zeros_like(p), nominal, settings, (seen_p, packet_v.copy(), age[None])
        )
        p, v = p + dt * v, v + dt * u
        least = min(least, float(np.linalg.norm(p[0, 0] - p[0, 1])))
    return least


def test_stale_packets_need_the_margin_the_robust_rows_keep():
    # packets 1.2 s old read as current states bring the pair to 0.017 m (measured); the
    # robust rows at the packets' true ages keep it 1.9 m apart (0.80 m at 0.2 s packets)
    assert _two_closing(robust=False, age_slot=0.6) < 0.25
    for slot in (0.1, 0.6):
        assert _two_closing(robust=True, age_slot=slot) >= 0.5


def _paper_over_tdma(tmp_path, name, extra=""):
    text = packaged_text(name) + (
        '\n[channel]\nkind = "tdma"\nslot = 0.02\n' + extra + "\n[safety]\ndistance = 0.25\n"
        'acceleration_limit = 2.0\nlimit_command = true\nsensing = "messages"\n'
    )
    path = tmp_path / f"{name}-tdma-safe.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("name", ["paper-sim2", "paper-sim3"])
def test_paper_runs_over_tdma_keep_the_distance_from_packets(tmp_path, name):
    sc = shoal.load_scenario(_paper_over_tdma(tmp_path, name))
    cert = shoal.design(sc)
    block = cert.safety.as_json()
    assert cert.ok and cert.safety.guaranteed
    assert block["sensing"] == "messages" and block["information_age"] == pytest.approx(0.1)
    assert block["position_uncertainty"] == pytest.approx(0.5 * 2 * np.sqrt(2) * 0.01)
    ds = shoal.simulate(sc, certificate=cert)
    least, _ = closest_per_time(ds["position"].values)
    assert least.min() >= 0.25 * (1 - 1e-6)
    verdict = formation_verdict(ds)
    assert verdict["held"]
    summary = safety_summary(ds, verdict["held"])
    assert summary["violations"] == 0 and summary["uncovered_steps"] == 0


def test_losses_leave_no_age_bound_and_the_design_says_so(tmp_path):
    path = _paper_over_tdma(
        tmp_path, "paper-sim2", 'loss = "independent"\nloss_probability = 0.1\n'
    )
    cert = shoal.design(shoal.load_scenario(path))
    assert not cert.safety.guaranteed and cert.safety.packets.age is None
    assert any("independent losses" in r for r in cert.safety.refusals)
    done = subprocess.run(
        [sys.executable, "-m", "shoal.cli", "design", str(path), "--json"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 1
    block = json.loads(done.stdout)["safety"]
    assert block["guaranteed"] is False and block["information_age"] is None
    simulated = subprocess.run(
        [sys.executable, "-m", "shoal.cli", "simulate", str(path), "-o", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert simulated.returncode == 2 and "Traceback" not in simulated.stderr
    assert "safety.sensing" in simulated.stderr and len(simulated.stderr.strip().splitlines()) == 1


def test_messages_needs_a_bound_on_the_neighbours_acceleration():
    with pytest.raises(ScenarioError, match="limit_command"):
        Safety(0.4, 1.5, 6.0, sensing="messages")
    fleet, form = _packed()
    lossy = Tdma(0.02, tuple(range(8)), loss=LossModel(LossKind.INDEPENDENT, 0.1))
    with pytest.raises(ScenarioError, match="no bound holds"):
        run(
            fleet,
            form,
            channel=lossy,
            duration=1.0,
            dt=0.01,
            output_dt=0.1,
            safety=Safety(0.4, 1.5, 6.0, 1.0, True, "messages"),
        )


def test_quantised_packets_grow_the_margin_by_their_rounding(tmp_path):
    # the packets carry the channel's rounded fields; P and V grow by their rounding (half a
    # quantum an axis, in quadrature; P also by the velocity's over the age), the design
    # gives the guarantee, and the run keeps the distance with every pair covered
    path = _paper_over_tdma(
        tmp_path,
        "paper-sim2",
        "quantize = true\npacket_bytes = 16\nposition_span = 64.0\nvelocity_span = 8.0\n",
    )
    sc = shoal.load_scenario(path)
    cert = shoal.design(sc)
    block = cert.safety.as_json()
    assert cert.ok and cert.safety.guaranteed
    bits = 8 * (16 - 4) // 4  # a 16-byte packet less its 4-byte header, four fields
    p_error = np.hypot(*[0.5 * 128.0 / 2.0**bits] * 2)
    v_error = np.hypot(*[0.5 * 16.0 / 2.0**bits] * 2)
    age, bound = 0.1, 2.0 * np.sqrt(2.0)
    want_p = p_error + v_error * age + 0.5 * bound * age**2
    assert block["position_uncertainty"] == pytest.approx(want_p, rel=1e-9)
    assert block["velocity_uncertainty"] == pytest.approx(v_error + bound * age, rel=1e-9)
    ds = shoal.simulate(sc, certificate=cert)
    least, _ = closest_per_time(ds["position"].values)
    assert least.min() >= 0.25 * (1 - 1e-6)
    assert ds.attrs["safety_uncovered_steps"] == 0


def test_a_neighbour_truly_within_range_keeps_its_row_though_its_estimate_is_beyond():
    # vehicle 2's packet is 0.5 s old: its estimate is 2 m beyond the 10 m range while the
    # truth may be up to P = sqrt(2) a tau^2 / 2 = 0.35 m nearer. A neighbour at R + P/2
    # (estimate), closing as fast as the range allows, must still bind vehicle 1's command;
    # one past R + P is left out (a pair truly beyond R is safe by the speed bound)
    safety = Safety(0.5, 1.0, 10.0, 1.0, True, "messages")
    tau = 0.5
    spread = 0.5 * safety.acceleration_bound * tau**2
    closing = np.sqrt(2 * safety.braking * (10.0 - 0.5))  # h = 0 at the range's edge

    def moved(gap):
        position = np.array([[[0.0, 0.0], [gap, 0.0]]])
        velocity = np.array([[[0.0, 0.0], [-closing, 0.0]]])
        seen = (position, velocity, np.array([[0.0, tau]]))
        nominal = np.zeros((1, 2, 2))
        u, status = filter_commands(
            position, velocity, np.zeros((1, 2, 2)), nominal, safety.settings(), seen
        )
        return u[0, 0], status[0, 0]

    u, status = moved(10.0 + 0.5 * spread)
    assert status & 1 and u[0] < -0.1  # MOVED: vehicle 1 brakes away from the closing one
    u, status = moved(10.0 + 1.01 * spread)
    assert status == 0 and np.array_equal(u, [0.0, 0.0])
