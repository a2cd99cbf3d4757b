"""The safety filter on the vehicle: the engine's filter, from frames, one vehicle at a time.

A vehicle's :class:`FrameFilter` against the engine's fleet filter over the same packets
(random fleets, to the bit); the fleet of agents with their filters against ``simulate``;
what the runtime refuses; frames of vehicles the graph does not hear, kept for the filter;
the sea's answer carrying the protocol's command and the filter's bits.
"""

import numpy as np
import pytest

from shoal.errors import FrameError, ScenarioError
from shoal.mission.simulation import simulate
from shoal.output.safety_summary import closest_per_time
from shoal.runtime import Agent, Frame
from shoal.runtime.agent_safety import FrameFilter
from shoal.runtime.sea import LocalTransport, SeaFleet
from shoal.runtime.wire import Answer, answer_payload, parse_answer
from shoal.scenario.load import packaged_text, parse_scenario
from shoal.sim.safety import Safety
from shoal.sim.safety_agent import INFEASIBLE, MOVED
from shoal.sim.safety_filter import filter_commands

KEY = b"the survey's fleet key"
SAFETY = (
    '\n[safety]\ndistance = 0.25\nacceleration_limit = 2.0\nlimit_command = true\nsensing = "{}"\n'
)


def safe_scenario(name="paper-sim3", channel='kind = "tdma"\nslot = 0.02\n', sensing="messages"):
    text = packaged_text(name).replace("duration = 60.0", "duration = 20.0")
    text += "\n[controller]\nperiod = 0.1\n" + (f"[channel]\n{channel}" if channel else "")
    return parse_scenario(text + SAFETY.format(sensing))


def test_a_vehicles_filter_is_the_engines_to_the_bit():
    # random packed fleets, packets of random ages and errors: each vehicle's filter from
    # its frames gives the engine's fleet filter's command to the bit, and its status bits
    rng = np.random.default_rng(0)
    moved = squeezed = 0
    for _ in range(200):
        n = int(rng.integers(3, 12))
        s = Safety(0.5, 1.0, rng.uniform(2.0, 8.0), 1.0, True, "messages")
        p, v = rng.uniform(-3, 3, (1, n, 2)), rng.normal(0, 1, (1, n, 2))
        packet_p = p + rng.normal(0, 0.05, p.shape)
        packet_v = v + rng.normal(0, 0.05, v.shape)
        sent, t = rng.uniform(0, 0.3, n), 0.35
        age = (t - sent)[None]
        seen = (packet_p + age[..., None] * packet_v, packet_v, age)
        u0, accel = rng.normal(0, 1, (1, n, 2)), rng.normal(0, 0.2, (1, n, 2))
        want, bits = filter_commands(p, v, accel, u0, s.settings(), seen)
        for i in range(n):
            own = FrameFilter(s, i, n)
            for j in range(n):
                own.take(j, sent[j], packet_p[0, j], packet_v[0, j])
            got, status = own.filtered(t, p[0, i], v[0, i], u0[0, i], accel[0])
            assert np.array_equal(got, want[0, i]) and status == bits[0, i]
            moved += bool(status & MOVED)
            squeezed += bool(status & INFEASIBLE)
    assert moved > 500 and squeezed > 100  # measured 1069 and 329: the QP and its fallback


def test_the_fleet_of_agents_with_their_filters_equals_simulate():
    # paper-sim3 over TDMA (20 ms slots), each vehicle filtering from the frames it heard,
    # against the engine's filter with the same margin for the frames' rounding (which
    # alone moves the run by 7.3e-5 m). The frames' 31-bit fields (2.4e-7 m over +-256 m)
    # are then the only difference, and the filtered loop amplifies such a change: a
    # 1.2e-7 m change of the start moves simulate itself by up to 8e-5 m over 20 s
    # (measured on paper-sim2), so 1e-4 m (measured here 1.1e-5 m); the filter acts at the
    # same samples and both keep the distance
    import dataclasses

    import shoal

    sc = safe_scenario()
    agents = [Agent(sc, i + 1, key=KEY) for i in range(sc.n_agents)]
    cert = shoal.design(sc)
    margin = dataclasses.replace(cert.safety, safety=agents[0].filter.safety)
    ref = simulate(sc, certificate=dataclasses.replace(cert, safety=margin))
    sea = SeaFleet(sc, LocalTransport(agents))
    got = simulate(sc, remote=sea)
    assert np.max(np.abs(got.position.values - ref.position.values)) < 1e-4
    assert np.array_equal(got.safety_active.values, ref.safety_active.values)
    assert ref.safety_active.values.mean() > 0.5  # the filter acts: measured 0.96
    for ds in (got, ref):
        assert closest_per_time(ds.position.values)[0].min() >= 0.25
    assert sea.frames_delivered == (sc.n_agents - 1) * sea.frames_sent  # every vehicle's


@pytest.mark.parametrize(
    "channel, sensing, why",
    [
        ('kind = "tdma"\nslot = 0.02\n', "range", "fleet-wide second pass"),
        ("", "messages", "ideal links"),
        (
            'kind = "tdma"\nslot = 0.02\nloss = "independent"\nloss_probability = 0.1\n',
            "messages",
            "losses",
        ),
        (
            'kind = "tdma"\nslot = 0.02\n\n[[events]]\ntime = 10.0\ncut = [1, 2]\n',
            "messages",
            "with \\[\\[events\\]\\]",
        ),
    ],
    ids=["by-range", "ideal-links", "lossy", "events"],
)
def test_the_runtime_refuses_a_filter_its_frames_cannot_bound(channel, sensing, why):
    with pytest.raises(ScenarioError, match=why) as refused:
        Agent(safe_scenario(channel=channel, sensing=sensing), 1)
    assert str(refused.value).startswith("safety.sensing")


def test_frames_of_vehicles_the_graph_does_not_hear_reach_the_filter():
    sc = safe_scenario("paper-sim1")  # the 5-cycle: vehicle 2 hears vehicle 1 only
    agent = Agent(sc, 2, key=KEY)
    assert agent.neighbours == (1,) and agent.filter is not None
    frame = Frame(4, 1.5, (3.0, -1.0), (0.2, 0.0)).encode(KEY, agent.codec)
    assert agent.receive(frame, 1.5) is not None and agent.ignored == 0
    assert agent.filter.sent[3] == 1.5 and 2 not in agent.held
    np.testing.assert_allclose(agent.filter.position[0, 3], [3.0, -1.0], atol=1e-6)
    assert agent.receive(frame, 1.6) is None  # a replay: refused by the guard
    assert agent.guard.rejected == 1


def test_an_answer_carries_the_protocols_command_and_the_filters_bits():
    sent = Answer(b"\x01\x02", np.array([0.5, -1.0]), 7, np.array([2.0, 3.0]), MOVED | INFEASIBLE)
    got = parse_answer(answer_payload(sent))
    assert got.frame == sent.frame and got.refused == 7 and got.status == 3
    assert np.array_equal(got.command, sent.command)
    assert np.array_equal(got.nominal, sent.nominal)
    for cut in (1, 9, 17):
        with pytest.raises(FrameError):
            parse_answer(answer_payload(sent)[:-cut])


def test_ideal_links_built_in_python_are_ideal_links_to_the_runtime():
    # a scenario given Ideal() of its own (not the module's IDEAL) is refused alike: the
    # runtime asks what the links are, not which object they are
    import dataclasses

    from shoal.channels.ideal import Ideal

    sc = dataclasses.replace(safe_scenario(channel=""), channel=Ideal())
    with pytest.raises(ScenarioError, match="ideal links") as refused:
        Agent(sc, 1)
    assert str(refused.value).startswith("safety.sensing")  # not "channel": they are frames
    plain = dataclasses.replace(sc, safety=None)
    agent = Agent(plain, 1)
    assert agent.silence == pytest.approx(0.5 * plain.controller_period)  # as over IDEAL


def test_a_vehicles_filter_covers_the_frames_rounding():
    # the engine's packets are the states; a frame's are rounded to its codec's quanta, so
    # the agent's robust rows grow by frame_error: every decoded field is within it of the
    # value sent (10^4 random planar states across the codec's spans, near the edges too)
    from shoal.sim.safety_packets import frame_error

    agent = Agent(safe_scenario(), 2, key=KEY)
    safety, codec = agent.filter.safety, agent.codec
    p_bound = frame_error(codec, codec.position_span)
    v_bound = frame_error(codec, codec.velocity_span)
    assert safety.packet_position_error == p_bound and safety.packet_velocity_error == v_bound
    assert 1e-9 < p_bound < 1e-6 and agent.filter._settings[-2:].tolist() == [p_bound, v_bound]
    rng = np.random.default_rng(3)
    worst_p = worst_v = 0.0
    for _ in range(10_000):
        p = rng.uniform(-1, 1, 2) * codec.position_span * rng.choice([1e-3, 0.5, 0.999999])
        v = rng.uniform(-1, 1, 2) * codec.velocity_span * rng.choice([1e-3, 0.5, 0.999999])
        frame = Frame(2, 1.5, tuple(p), tuple(v))
        back = Frame.decode(frame.encode(KEY, codec), KEY, codec)
        worst_p = max(worst_p, float(np.hypot(*(np.array(back.position) - p))))
        worst_v = max(worst_v, float(np.hypot(*(np.array(back.velocity) - v))))
    assert worst_p <= p_bound and worst_v <= v_bound
    assert worst_p > 0.5 * p_bound  # the bound is the rounding's, not far above it


def test_over_quantised_tdma_the_agents_are_the_engine():
    # the channel's own fields round the packets for the engine's filter and the frames for
    # the agents' alike (one codec), and both grow their rows by the same rounding: the
    # fleet of agents equals simulate to rounding (measured 1.4e-14 m), not only to 1e-4 m
    from shoal.sim.safety_packets import frame_error

    channel = (
        'kind = "tdma"\nslot = 0.02\nquantize = true\npacket_bytes = 16\n'
        "position_span = 64.0\nvelocity_span = 8.0\n"
    )
    sc = safe_scenario(channel=channel)
    codec = sc.channel.quantizer
    agents = [Agent(sc, i + 1, key=KEY) for i in range(sc.n_agents)]
    assert agents[0].codec == codec  # the frames carry the channel's 24-bit fields
    assert agents[0].filter.safety.packet_position_error == frame_error(codec, 64.0)
    ref = simulate(sc)
    got = simulate(sc, remote=SeaFleet(sc, LocalTransport(agents)))
    assert np.max(np.abs(got.position.values - ref.position.values)) < 1e-9
    assert np.array_equal(got.safety_active.values, ref.safety_active.values)
    assert ref.safety_active.values.mean() > 0.5 and ref.attrs["safety_uncovered_steps"] == 0
    assert closest_per_time(ref.position.values)[0].min() >= 0.25
