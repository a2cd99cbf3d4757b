"""The event-triggered channel: packets only when a vehicle's own error has drifted.

The engine's runs are checked against a simulation written here from the definition (a
loop over steps, the events decided at step ends, the protocol from the Laplacian), and the
packets against the rules they must obey.
"""

import itertools
import json
import subprocess
import sys

import numpy as np
import pytest

import shoal
from conftest import engine_args
from shoal.channels.event_triggered import EventTriggered
from shoal.sim import run


def reference_run(sc, cert, channel, duration, dt):
    """Double integrators under the protocol over event-triggered broadcasts, from scratch.

    RK4 with the held packets constant over a step (they change at step ends only), the
    first-order hold's extrapolation evaluated at each stage time; steps land on the
    formation's breakpoints, as an integrator must.
    """
    topo, form = sc.topology, sc.formation
    L = topo.laplacian().toarray()
    degree = np.diag(L).copy()
    W = np.diag(degree) - L  # w_ij: i hears j
    k1, k2 = np.asarray(cert.K1), np.asarray(cert.K2)
    x, v = np.array(sc.initial_position, float), np.array(sc.initial_velocity, float)

    def formation_at(t, switch):
        # each step evaluates the formation with the switch values of its midpoint
        f = form.evaluate(np.array([t]), np.array([switch]))
        return f.position[0], f.velocity[0], f.acceleration[0]

    mx, mv, _ = formation_at(0.0, 0.0)
    sent_x, sent_v, sent_t = x - mx, v - mv, np.zeros(len(x))
    count = np.ones(len(x), dtype=int)

    def accel(t, x, v, switch):
        mx, mv, ma = formation_at(t, switch)
        ex, ev = x - mx, v - mv
        hx = sent_x + ((t - sent_t)[:, None] * sent_v if channel.hold == "first-order" else 0.0)
        hv = sent_v
        coupling_x = degree[:, None] * ex - W @ hx
        coupling_v = degree[:, None] * ev - W @ hv
        return k1[0] * ex + k1[1] * ev - k2[0] * coupling_x - k2[1] * coupling_v + ma

    # steps of dt, split at the formation's breakpoints (where its pieces switch)
    grid = np.arange(round(duration / dt) + 1) * dt
    knots = np.union1d(grid, form.breakpoints(0.0, duration))
    positions, counts = [x.copy()], [count.copy()]
    for a, b in itertools.pairwise(knots):
        h, mid = b - a, 0.5 * (a + b)
        a1 = accel(a, x, v, mid)
        x2, v2 = x + 0.5 * h * v, v + 0.5 * h * a1
        a2 = accel(mid, x2, v2, mid)
        x3, v3 = x + 0.5 * h * v2, v + 0.5 * h * a2
        a3 = accel(mid, x3, v3, mid)
        x4, v4 = x + h * v3, v + h * a3
        a4 = accel(b, x4, v4, mid)
        x = x + h / 6 * (v + 2 * v2 + 2 * v3 + v4)
        v = v + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        mx, mv, _ = formation_at(b, mid)
        ex, ev = x - mx, v - mv
        due = np.linalg.norm(ex - sent_x, axis=1) >= channel.threshold
        due &= b - sent_t >= channel.min_interval * (1 - 1e-12)
        sent_x = np.where(due[:, None], ex, sent_x)
        sent_v = np.where(due[:, None], ev, sent_v)
        sent_t = np.where(due, b, sent_t)
        count = count + due
        if np.min(np.abs(grid - b)) < 1e-9:  # an output time
            positions.append(x.copy())
            counts.append(count.copy())
    return np.array(positions), np.array(counts)


@pytest.mark.parametrize(
    ("threshold", "min_interval", "hold"),
    [(0.05, 0.0, "zero-order"), (0.2, 1.5, "zero-order"), (0.1, 0.5, "first-order")],
)
def test_the_engine_flies_the_definition(threshold, min_interval, hold):
    sc, cert, args = engine_args("paper-sim1", 20.0)
    channel = EventTriggered(threshold, min_interval, hold)
    r = run(**args, dt=0.01, output_dt=0.01, channel=channel)
    position, counts = reference_run(sc, cert, channel, 20.0, 0.01)
    scale = np.abs(position).max()
    # the same arithmetic in nearly the same order: equal to rounding, 1e-10 of the scale
    # allowing for the sums' order over 2,000 steps (measured 0.0 in all three cases, with
    # 123, 19 and 45 packets)
    assert np.abs(r.position - position).max() <= 1e-10 * scale
    assert np.array_equal(r.extra["packets_sent"][1], counts)


def test_packets_obey_the_threshold_and_the_interval():
    _, _, args = engine_args("paper-sim1", 30.0)
    sent = {}
    for threshold in (0.02, 0.1, 0.5):
        r = run(**args, dt=0.01, output_dt=0.01, channel=EventTriggered(threshold, 0.3))
        packets = r.extra["packets_sent"][1]
        assert packets[0].tolist() == [1] * 5  # everybody's first packet at t = 0
        steps = np.diff(packets, axis=0)
        assert steps.max() <= 1  # one packet per vehicle per step end at most
        for agent in range(5):
            times = r.times[1:][steps[:, agent] == 1]
            assert np.diff(times).min(initial=np.inf) >= 0.3 - 1e-9  # min_interval held
        sent[threshold] = int(packets[-1].sum())
    # a larger threshold never sends more (measured 79, 44 and 14 packets in 30 s, where
    # sending at every step end would be 15,005)
    assert sent[0.02] > sent[0.1] > sent[0.5] >= 5
    assert sent[0.02] < 15_005 // 100


def test_a_threshold_too_large_to_trigger_holds_the_first_packets():
    _, _, args = engine_args("paper-sim1", 10.0)
    r = run(**args, dt=0.01, output_dt=0.1, channel=EventTriggered(1e6))
    assert r.extra["packets_sent"][1].max() == 1
    # and a vanishing threshold with no interval is sampling at dt, near the ideal fleet
    # (measured 2.1 mm over 10 s, O(dt)), while the first packets held forever are not
    # (measured 0.54 m)
    ideal = run(**args, dt=0.01, output_dt=0.1)
    fine = run(**args, dt=0.01, output_dt=0.1, channel=EventTriggered(1e-12))
    assert np.abs(fine.position - ideal.position).max() < 0.01
    assert np.abs(r.position - ideal.position).max() > 0.25


def cli(*args, cwd):
    return subprocess.run(
        [sys.executable, "-m", "shoal.cli", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=180,
    )


def scenario_with(tmp_path, table):
    text = shoal.scenario.load.packaged_text("paper-sim1").replace(
        "[simulation]", "[channel]\n" + table + "\n\n[simulation]"
    )
    path = tmp_path / "s.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_design_says_not_certified_and_simulate_records_the_packets(tmp_path):
    path = scenario_with(tmp_path, 'kind = "event-triggered"\nthreshold = 0.1\nmin_interval = 0.5')
    proc = cli("design", str(path), "--json", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    channel = json.loads(proc.stdout)["channel"]
    assert channel["kind"] == "event-triggered" and channel["stable"] is None
    assert channel["method"] == "not certified" and "0.1 m" in channel["notes"][0]
    proc = cli("simulate", str(path), "-o", "out", cwd=tmp_path)
    assert proc.returncode in (0, 1), proc.stderr
    result = shoal.read_result(tmp_path / "out" / "result.nc")
    packets = result["packets_sent"].values
    assert packets.shape == (result.sizes["time"], 5) and packets[0].tolist() == [1] * 5
    assert packets[-1].sum() > 5


@pytest.mark.parametrize(
    ("table", "key"),
    [
        ('kind = "event-triggered"', "channel.threshold"),
        ('kind = "event-triggered"\nthreshold = 0.0', "channel.threshold"),
        ('kind = "event-triggered"\nthreshold = 0.1\nmin_interval = -1.0', "channel.min_interval"),
        (
            'kind = "event-triggered"\nthreshold = 0.1\ninformation = "relative"',
            "channel.information",
        ),
        ('kind = "event-triggered"\nthreshold = 0.1\nslot = 2.0', "channel.slot"),
    ],
)
def test_bad_input_names_its_key(tmp_path, table, key):
    with pytest.raises(shoal.ScenarioError) as caught:
        shoal.load_scenario(scenario_with(tmp_path, table))
    assert str(caught.value).startswith(key), str(caught.value)


def test_the_adaptive_integrator_is_refused():
    _, _, args = engine_args("paper-sim1", 5.0)
    with pytest.raises(shoal.ScenarioError) as caught:
        run(**args, dt=0.01, output_dt=0.1, channel=EventTriggered(0.1), integrator="adaptive")
    assert caught.value.where == "integrator"
