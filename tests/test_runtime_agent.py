"""The per-vehicle runtime: Eq. 14 from held frames, and the fleet of agents equal to the engine.

The agent's command is checked against the protocol written out in numpy and against the
engine's fleet kernel on random graphs; the fleet of agents (in this process, the frames
going through their bytes) against ``simulate`` over ideal links, over a lossy quantised
TDMA channel and with a vehicle lost.
"""

import dataclasses

import numpy as np
import pytest

import shoal
from shoal.graph.events import check_events, topology_links
from shoal.mission.simulation import simulate
from shoal.runtime import Agent, Frame
from shoal.runtime.sea import LocalTransport, SeaFleet
from shoal.scenario.load import packaged_text, parse_scenario
from shoal.sim.protocol import EdgeList, formation_control

KEY = b"the survey's fleet key"


def scenario_text(extra: str = "", duration: float = 24.0, period: float = 0.1) -> str:
    text = packaged_text("paper-sim1").replace("duration = 60.0", f"duration = {duration}")
    return text + f"\n[controller]\nperiod = {period}\n" + extra


TDMA = (
    '\n[channel]\nkind = "tdma"\nslot = 0.2\nquantize = true\npacket_bytes = 16\n'
    "header_bytes = 4\nposition_span = 256.0\nvelocity_span = 16.0\n"
    'loss = "independent"\nloss_probability = 0.2\n'
)


def random_scenario(seed: int, n: int = 8):
    rng = np.random.default_rng(seed)
    w = (rng.random((n, n)) < 0.4) * rng.uniform(0.5, 2.0, (n, n))
    w[np.arange(1, n), np.arange(n - 1)] = 1.0  # a path 1 -> 2 -> ... -> n: a spanning tree
    np.fill_diagonal(w, 0.0)
    rows = "\n".join("  [" + ", ".join(f"{x:.6f}" for x in row) + "]," for row in w)
    text = (
        f'name = "random-{seed}"\ndimension = 2\n[topology]\nkind = "adjacency"\n'
        f"adjacency = [\n{rows}\n]\n[formation]\nparameters = {{ r = 5.0, w = 0.3 }}\n"
        'position = ["r*cos(w*t + 2*pi*(i-1)/N)", "r*sin(w*t + 2*pi*(i-1)/N)"]\n'
        'velocity = ["-w*r*sin(w*t + 2*pi*(i-1)/N)", "w*r*cos(w*t + 2*pi*(i-1)/N)"]\n'
        "[gains]\nK1 = [-2.0, -1.2]\n[simulation]\nduration = 10.0\ndt = 0.01\n"
        "output_dt = 0.1\n[controller]\nperiod = 0.1\n"
    )
    return parse_scenario(text), rng


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_an_agents_command_is_eq14_and_the_fleet_kernels_row(seed):
    sc, rng = random_scenario(seed)
    n, t = sc.n_agents, 3.7
    position, velocity = rng.normal(0, 5, (n, 2)), rng.normal(0, 1, (n, 2))
    agents = [Agent(sc, i + 1, key=KEY) for i in range(n)]
    K1, K2 = agents[0].gains
    m = sc.formation.evaluate(t)
    ex, ev = position - m.position, velocity - m.velocity
    fleet = formation_control(
        ex, ev, None, None, EdgeList.from_topology(sc.topology), K1, K2, m.acceleration
    )
    W = sc.topology.weights.toarray()
    for i, agent in enumerate(agents):
        for j in agent.neighbours:  # decoded frames: exact values, no quantisation
            agent.receive(Frame(j, t, tuple(position[j - 1]), tuple(velocity[j - 1])), t)
        u = agent.step(t, (position[i], velocity[i]))
        # Eq. 14 written out in numpy
        by_hand = K1[0] * ex[i] + K1[1] * ev[i] + m.acceleration[i]
        for j in range(n):
            by_hand = by_hand + W[i, j] * (K2[0] * (ex[j] - ex[i]) + K2[1] * (ev[j] - ev[i]))
        np.testing.assert_allclose(u, by_hand, rtol=0, atol=1e-12)
        assert np.array_equal(u, fleet[i])  # the same compiled function, the same sums


def test_a_silent_neighbour_leaves_the_sum_and_bad_frames_change_nothing():
    sc = parse_scenario(scenario_text())  # vehicle 2 hears vehicle 1 only (the 5-cycle)
    agent = Agent(sc, 2, key=KEY, silence=0.5)
    assert agent.neighbours == (1,)
    p, v = np.array([1.0, 2.0]), np.array([0.1, -0.2])
    first = Frame(1, 0.0, (3.0, -1.0), (0.2, 0.0)).encode(KEY, agent.codec)
    assert agent.receive(first, 0.0) is not None
    with_neighbour = agent.step(0.4, (p, v))
    alone = agent.step(0.6, (p, v))  # 0.6 s after its frame: past the silence
    K1, _ = agent.gains
    m = sc.formation.evaluate(0.6)
    expected = K1[0] * (p - m.position[1]) + K1[1] * (v - m.velocity[1]) + m.acceleration[1]
    np.testing.assert_allclose(alone, expected, rtol=0, atol=1e-12)
    assert not np.allclose(with_neighbour, alone)
    # a replay, another key's frame, garbage and a vehicle it does not hear: all refused
    other = Frame(1, 0.7, (0.0, 0.0), (0.0, 0.0)).encode(b"another fleet", agent.codec)
    stranger = Frame(4, 0.7, (0.0, 0.0), (0.0, 0.0)).encode(KEY, agent.codec)
    for data in (first, other, b"\x00" * 32):
        assert agent.receive(data, 0.7) is None
    assert agent.receive(stranger, 0.7) is None
    assert (agent.guard.rejected, agent.ignored) == (3, 1)
    assert np.array_equal(agent.step(0.6, (p, v)), alone)


def test_an_agent_refuses_what_the_runtime_does_not_run():
    with pytest.raises(shoal.ArgumentError, match=r"1\.\.5"):
        Agent(parse_scenario(scenario_text()), 6)
    delay = scenario_text('\n[channel]\nkind = "delay"\ndelay = 0.2\n')
    with pytest.raises(shoal.ScenarioError, match="channel"):
        Agent(parse_scenario(delay), 1)
    with pytest.raises(shoal.ArgumentError, match="no state"):
        Agent(parse_scenario(scenario_text()), 1).broadcast(0.0)
    with pytest.raises(shoal.ArgumentError, match="silence"):
        Agent(parse_scenario(scenario_text()), 1, silence=-1.0)
    big = (
        'name = "big"\ndimension = 2\n[topology]\nkind = "cycle"\nagents = 256\n'
        '[formation]\nposition = ["i", "0"]\nvelocity = ["0", "0"]\n[gains]\n'
        "K1 = [-2.0, -1.2]\n[simulation]\nduration = 1.0\ndt = 0.1\noutput_dt = 0.1\n"
    )
    with pytest.raises(shoal.ScenarioError, match="one byte"):
        Agent(parse_scenario(big), 1)


def fleet_run(sc, kills=None, events_from=None):
    agents = [Agent(sc, i + 1, key=KEY) for i in range(sc.n_agents)]
    sea = SeaFleet(sc, LocalTransport(agents), kills or {})
    run_sc = sc if events_from is None else dataclasses.replace(sc, events=events_from.events)
    return simulate(run_sc, remote=sea), sea


@pytest.mark.parametrize("channel", ["", TDMA], ids=["ideal", "tdma-quantised-lossy"])
def test_the_fleet_of_agents_equals_simulate(channel):
    sc = parse_scenario(scenario_text(channel))
    ref = simulate(sc)
    got, sea = fleet_run(sc)
    # ideal: the frames' 31-bit fields over +-64 m (quanta 6e-8 m) are the only difference;
    # TDMA: the frames carry the channel's own quantiser, so the runs agree to rounding
    tolerance = 1e-6 if not channel else 1e-12
    assert np.max(np.abs(got.position.values - ref.position.values)) < tolerance
    assert np.max(np.abs(got.control.values - ref.control.values)) < 10 * tolerance
    if channel:  # each sender has one receiver in the cycle: a fifth of the frames lost
        assert 0.7 < sea.frames_delivered / sea.frames_sent < 0.9


def test_a_killed_agent_is_a_lose_event():
    sc = parse_scenario(scenario_text())
    lost = dataclasses.replace(
        sc,
        events=check_events(
            [(20.0, "lose", 3, "keep-slots")], topology_links(sc.topology), 5, 24.0
        ),
    )
    ref = simulate(lost)
    got, sea = fleet_run(sc, kills={2: 20.0}, events_from=lost)
    a, b = got.position.values, ref.position.values
    assert np.array_equal(np.isnan(a), np.isnan(b)) and np.isnan(a[-1, 2]).all()
    assert np.nanmax(np.abs(a - b)) < 1e-6
    assert sea.alive == [True, True, False, True, True]


SWITCHING = (
    "\n[switching]\ngraphs = [[[5, 1], [1, 2], [2, 3], [3, 4], [4, 5]], "
    "[[1, 2], [2, 3], [3, 4], [4, 5]]]\ndwell_time = 3.0\n"
)
EVENTS = (
    "\n[[events]]\ntime = 5.05\ncut = [1, 2]\n[[events]]\ntime = 12.0\nrestore = [1, 2]\n"
    "[[events]]\ntime = 15.0\nlose = 4\n"
)


@pytest.mark.parametrize(
    ("extra", "tolerance"),
    [
        (SWITCHING, 1e-6),  # the frames' quanta (measured 7.4e-9 m)
        (EVENTS, 1e-6),  # measured 6.1e-9 m
        (TDMA + EVENTS.split("[[events]]\ntime = 15.0")[0], 1e-12),  # the channel's fields
    ],
    ids=["switching", "cut-restore-lose", "tdma-cut-restore"],
)
def test_the_fleet_of_agents_follows_the_files_events(extra, tolerance):
    # each agent takes its links' weights from the graph in force at the tick (the
    # engine's schedule): the fleet of agents equals simulate through every change
    sc = parse_scenario(scenario_text(extra))
    ref = simulate(sc)
    got, _ = fleet_run(sc)
    a, b = got.position.values, ref.position.values
    assert np.array_equal(np.isnan(a), np.isnan(b))
    assert np.nanmax(np.abs(a - b)) < tolerance
    agent = Agent(sc, 2, key=KEY)  # vehicle 2 hears 1 only: its link cut, then restored
    before, during = agent.weights_at(5.0), agent.weights_at(6.0)
    assert before.tolist() == [1.0] and during.tolist() == (
        [1.0] if "switching" in extra else [0.0]
    )
