"""Per-edge and propagation delays (issue 12): one delay on every edge is the uniform
channel, a delay on one edge of a chain matches an independent solution of the delay
equation, propagation delays follow the distance, the proven age bound certifies them,
and bad input names its key."""

import json
import subprocess
import sys

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

import shoal
from shoal import graph
from shoal.certify.theory import center_matrix
from shoal.channels.delay import Delay
from shoal.channels.edge_delay import EdgeDelay
from shoal.formation import formation_from_expressions
from shoal.sim import Fleet, run

K1 = np.array([-2.0, -1.2])
K2 = np.array([0.34164079, 0.73301102])


@pytest.mark.parametrize("information", ["messages", "relative"])
def test_one_delay_on_every_edge_is_the_uniform_channel(information):
    topology = graph.random(6, 2.0, (0.5, 1.5), seed=2)
    still = formation_from_expressions(6, ["sin(0.2*t + i)", "cos(0.1*t)"])
    x0 = np.random.default_rng(3).normal(size=(6, 2))
    fleet = Fleet(topology, K1, K2, x0, np.zeros((6, 2)))
    args = {"fleet": fleet, "formation": still, "duration": 20.0, "dt": 0.05, "output_dt": 0.5}
    uniform = run(**args, channel=Delay(0.4, information))
    edges = topology.edges
    listed = tuple((int(j), int(i), 0.4) for i, j in zip(edges[0], edges[1], strict=True))
    per_edge = run(**args, channel=EdgeDelay(0.0, listed, None, information))
    # the same cubic on the same step ends, summed in another order
    assert np.abs(per_edge.position - uniform.position).max() < 1e-12
    assert np.abs(per_edge.control - uniform.control).max() < 1e-11


def chain_reference(tau, x0, v0, duration, times, gap=None, first_order=False):
    """Agent 2 hears agent 1 (a root) tau (or tau + gap(t) / c) late: the leader's error is
    exp(A t) e1(0) in closed form, so the follower's ODE has a known forcing; solved by
    scipy to 1e-11 (an independent route: no history, no interpolation)."""
    A = center_matrix(K1)
    G = np.array([[0.0, 0.0], K2])
    e1_0 = np.array([x0[0], v0[0]])

    def leader(t):
        return scipy.linalg.expm(A * max(t, 0.0)) @ e1_0

    def rhs(t, e2):
        delay = tau if gap is None else gap(t, e2)
        held = leader(t - delay)
        if first_order:  # the sent position extrapolated with the sent velocity
            held = np.array([held[0] + delay * held[1], held[1]])
        return A @ e2 - G @ e2 + G @ held

    sol = scipy.integrate.solve_ivp(
        rhs, (0.0, duration), [x0[1], v0[1]], t_eval=times, rtol=1e-11, atol=1e-12, method="DOP853"
    )
    return sol.y[0]


def test_a_delay_on_one_edge_of_a_chain_matches_the_delay_equation():
    chain = graph.Topology.from_edges([[1, 2]])  # agent 2 hears agent 1
    still = formation_from_expressions(2, ["0"])
    x0, v0 = np.array([[1.0], [-0.5]]), np.array([[0.3], [0.0]])
    channel = EdgeDelay(0.0, ((0, 1, 0.7),))
    r = run(
        Fleet(chain, K1, K2, x0, v0), still, duration=15.0, dt=0.01, output_dt=0.1, channel=channel
    )
    reference = chain_reference(0.7, x0[:, 0], v0[:, 0], 15.0, r.times)
    # RK4 at dt = 0.01 with a fourth-order history: measured 4e-10
    assert np.abs(r.position[:, 1, 0] - reference).max() < 1e-8


def test_a_first_order_hold_over_a_delay_matches_the_delay_equation():
    chain = graph.Topology.from_edges([[1, 2]])
    still = formation_from_expressions(2, ["0"])
    x0, v0 = np.array([[1.0], [-0.5]]), np.array([[0.3], [0.0]])
    channel = Delay(0.7, "messages", "first-order")
    r = run(
        Fleet(chain, K1, K2, x0, v0), still, duration=15.0, dt=0.01, output_dt=0.1, channel=channel
    )
    reference = chain_reference(0.7, x0[:, 0], v0[:, 0], 15.0, r.times, first_order=True)
    assert np.abs(r.position[:, 1, 0] - reference).max() < 1e-8
    zero = chain_reference(0.7, x0[:, 0], v0[:, 0], 15.0, r.times)
    assert np.abs(r.position[:, 1, 0] - zero).max() > 1e-3  # the hold changes the run


def test_propagation_delays_follow_the_distance():
    # agent 1 sits 300 m from agent 2's slot in the formation: 0.2 s of flight at 1500 m/s
    chain = graph.Topology.from_edges([[1, 2]])
    form = formation_from_expressions(2, ["300*(i - 1)"])
    x0, v0 = np.array([[1.0], [299.5]]), np.array([[0.3], [0.0]])
    channel = EdgeDelay(0.05, (), 1500.0)
    r = run(
        Fleet(chain, K1, K2, x0, v0), form, duration=15.0, dt=0.01, output_dt=0.1, channel=channel
    )

    def delay(t, e2):  # the follower's own position is 300 + e2; the leader's e1(t)
        return 0.05 + abs(300.0 + e2[0] - leader_position(t)) / 1500.0

    A = center_matrix(K1)

    def leader_position(t):
        return (scipy.linalg.expm(A * t) @ np.array([1.0, 0.3]))[0]

    reference = chain_reference(
        None,
        np.array([1.0, -0.5]),
        np.array([0.3, 0.0]),
        15.0,
        r.times,
        gap=lambda t, e2: delay(t, e2),
    )
    follower_error = r.position[:, 1, 0] - 300.0
    # the engine measures the distance at the last step end (quasi-static): the flight
    # time is off by up to dt v / c = 0.01 * 0.3 / 1500 = 2e-6 s; measured 1.8e-6 m
    assert np.abs(follower_error - reference).max() < 5e-6
    # and the delay matters: against no flight time at all the run differs by far more
    no_flight = run(
        Fleet(chain, K1, K2, x0, v0),
        form,
        duration=15.0,
        dt=0.01,
        output_dt=0.1,
        channel=EdgeDelay(0.05),
    )
    assert np.abs(no_flight.position - r.position).max() > 1e-4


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


def test_design_proves_edge_and_propagation_delays_below_the_age_bound(tmp_path):
    table = 'kind = "edge-delay"\ndelay = 0.1\nedge_delays = [[1, 2, 0.5], [5, 1, 0.3]]'
    proc = cli("design", str(scenario_with(tmp_path, table)), "--json", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    channel = json.loads(proc.stdout)["channel"]
    assert channel["method"] == "age bound" and channel["stable"] is True
    assert channel["longest_constant_delay"] == 0.5
    assert channel["age_tolerance"] == pytest.approx(0.8185, abs=1e-3)
    table = 'kind = "edge-delay"\ndelay = 0.1\nsound_speed = 1500.0'
    proc = cli("design", str(scenario_with(tmp_path, table)), "--json", cwd=tmp_path)
    channel = json.loads(proc.stdout)["channel"]
    # every spacing below 1500 (h* - 0.1) m is proven; the trajectory's spacing is the run's
    assert channel["largest_proven_spacing"] == pytest.approx(1500 * (0.8185 - 0.1), rel=1e-3)
    assert channel["stable"] is None
    proc = cli("simulate", str(scenario_with(tmp_path, table)), "-o", "out", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr


def test_design_proves_a_first_order_hold_over_a_delay(tmp_path):
    table = 'kind = "delay"\ndelay = 0.5\nhold = "first-order"'
    proc = cli("design", str(scenario_with(tmp_path, table)), "--json", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    channel = json.loads(proc.stdout)["channel"]
    assert channel["method"] == "per-mode roots" and channel["stable"] is True
    assert channel["age_tolerance"] == pytest.approx(0.8144, abs=1e-3)  # below: 0.5 s proven
    # the exact margin from the roots (tests/test_delay_channel.py checks such margins
    # against simulation) lies above the proven bound
    assert channel["delay_margin"] == pytest.approx(3.5014, abs=1e-3)
    assert channel["delay_independent"] is False and channel["rightmost_real_part"] < 0
    # and the simulation at 0.95 of the bound converges on the paper's fleet
    sc = shoal.load_scenario("paper-sim1")
    cert = shoal.design(sc)
    r = run(
        Fleet(sc.topology, cert.K1, cert.K2, sc.initial_position, sc.initial_velocity),
        sc.formation,
        duration=60.0,
        dt=0.01,
        output_dt=0.5,
        channel=Delay(0.95 * channel["age_tolerance"], hold="first-order"),
    )
    f = sc.formation.evaluate(r.times)
    shape = r.position - f.position
    shape = shape - shape.mean(axis=1, keepdims=True)
    assert np.abs(shape[-1]).max() < 1e-3 * np.abs(shape[0]).max()


@pytest.mark.parametrize(
    ("table", "key"),
    [
        ('kind = "edge-delay"\nedge_delays = [[1, 3, 0.5]]', "channel.edge_delays[0]"),  # no edge
        ('kind = "edge-delay"\nedge_delays = [[1, 2, -0.5]]', "channel.edge_delays[0]"),
        ('kind = "edge-delay"\nedge_delays = [[1, 2]]', "channel.edge_delays[0]"),
        ('kind = "edge-delay"\nedge_delays = [[1.5, 2, 0.5]]', "channel.edge_delays[0]"),
        ('kind = "edge-delay"\nsound_speed = 0.0', "channel.sound_speed"),
        ('kind = "delay"', "channel.delay"),
        # one constant delay is its own kind: per-edge keys point to "edge-delay"
        ('kind = "delay"\ndelay = 0.1\nedge_delays = [[1, 2, 0.5]]', "channel.edge_delays"),
        ('kind = "delay"\ndelay = 0.1\nsound_speed = 1500.0', "channel.sound_speed"),
        ('kind = "edge-delay"\ndelay = 0.1', "channel.edge_delays"),
        ('kind = "edge-delay"\nsound_speed = 1500.0\nhold = "first-order"', "channel.hold"),
    ],
)
def test_bad_edge_delay_input_names_its_key(tmp_path, table, key):
    with pytest.raises(shoal.ScenarioError) as caught:
        shoal.design(shoal.load_scenario(scenario_with(tmp_path, table)))
    assert str(caught.value).startswith(key), str(caught.value)
