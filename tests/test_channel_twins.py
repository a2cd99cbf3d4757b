"""The delay's and the TDMA's compiled twins step the fleet as their numpy twins do (issue 12).

Each channel runs twice: on the compiled RK4 loop (the double integrator's and the
channel's twins) and on the numpy RK4 (a vehicle without a twin). The arithmetic is the
same in the same order, so the states agree to rounding; the packets (which the numpy
history takes in both) agree exactly.
"""

from dataclasses import replace

import numpy as np
import pytest

import shoal
from shoal.channels.delay import Delay
from shoal.channels.packet_loss import LossModel, RangeModel
from shoal.channels.tdma import Tdma
from shoal.formation import formation_from_expressions
from shoal.sim import Fleet, run
from shoal.sim import rk4 as rk4_module
from shoal.vehicles import DoubleIntegrator

N = 6


class _NumpyIntegrator(DoubleIntegrator):
    """The double integrator without its compiled twin: the numpy RK4 steps it."""

    def fast_path(self, n_axes):
        return None


def _fleet(batch):
    topology = shoal.graph.random(N, 2.0, (0.5, 1.5), seed=4)
    form = formation_from_expressions(N, ["10*cos(0.1*t + 2*pi*i/N)", "10*sin(0.1*t + 2*pi*i/N)"])
    rng = np.random.default_rng(7)
    x0 = rng.normal(scale=5.0, size=(*batch, N, 2))
    runs = int(np.prod(batch, dtype=int))
    k2 = rng.uniform(0.3, 0.8, size=(runs, 2)) if runs > 1 else np.array([0.5, 0.9])
    return topology, form, np.array([-2.0, -1.2]), k2, x0, np.zeros_like(x0)


CHANNELS = [
    Delay(0.6, "messages"),
    Delay(0.6, "relative"),
    Delay(0.6, "messages", "first-order"),
    Delay(0.45, "relative", "first-order"),
    Tdma(0.5, tuple(range(N))),
    Tdma(0.5, tuple(reversed(range(N))), "relative"),
    Tdma(0.37, tuple(range(N)), "messages", "first-order", LossModel("independent", 0.3)),
    Tdma(
        0.5,
        tuple(range(N)),
        "relative",
        "first-order",
        LossModel(
            "gilbert-elliott",
            burst_start=0.1,
            burst_end=0.3,
            loss_in_burst=0.9,
            loss_outside_burst=0.05,
            range_model=RangeModel(12.0, "linear"),
        ),
    ),
]


@pytest.mark.parametrize("batch", [(), (3, 2)], ids=["one run", "a 3x2 batch"])
@pytest.mark.parametrize("channel", CHANNELS, ids=lambda c: c.describe())
def test_the_compiled_twin_steps_as_the_numpy_path(channel, batch, monkeypatch):
    topology, form, k1, k2, x0, v0 = _fleet(batch)
    compiled_calls = []
    generate = rk4_module.compiled_loop

    def counting(*kinds):
        compiled_calls.append(kinds[4])  # the channel's kind
        return generate(*kinds)

    monkeypatch.setattr(rk4_module, "compiled_loop", counting)
    fast = run(
        Fleet(topology, k1, k2, x0, v0),
        form,
        duration=20.0,
        dt=0.01,
        output_dt=0.05,
        channel=channel,
    )
    assert compiled_calls == [channel.kind]  # the compiled loop ran, for this channel
    slow = run(
        Fleet(topology, k1, k2, x0, v0, vehicle=_NumpyIntegrator()),
        form,
        duration=20.0,
        dt=0.01,
        output_dt=0.05,
        channel=channel,
    )
    assert compiled_calls == [channel.kind]  # and the numpy path did not call it
    # measured: 0 for one run, 1e-11 for a batch with per-run gains (errors reach 15 m)
    assert np.abs(fast.position - slow.position).max() <= 1e-10
    assert np.abs(fast.control - slow.control).max() <= 1e-9
    # the channel has moved the fleet away from the ideal run (the test reads the channel)
    ideal = run(Fleet(topology, k1, k2, x0, v0), form, duration=20.0, dt=0.01, output_dt=0.05)
    assert np.abs(fast.position - ideal.position).max() > 1e-3
    assert fast.extra.keys() == slow.extra.keys()
    for name, (dims, values, _) in fast.extra.items():  # ages, packets, live links
        assert dims == slow.extra[name][0]
        assert np.array_equal(values, slow.extra[name][1]), name


def test_a_slot_shorter_than_the_step_grid_takes_every_packet():
    # slots of 0.013 s (every packet a block of its own, off the 0.01 s grid)
    topology, form, k1, k2, x0, v0 = _fleet(())
    channel = Tdma(0.013, tuple(range(N)), loss=LossModel("independent", 0.2))
    fast = run(
        Fleet(topology, k1, k2, x0, v0),
        form,
        duration=3.0,
        dt=0.01,
        output_dt=0.05,
        channel=channel,
    )
    slow = run(
        Fleet(topology, k1, k2, x0, v0, vehicle=_NumpyIntegrator()),
        form,
        duration=3.0,
        dt=0.01,
        output_dt=0.05,
        channel=channel,
    )
    assert np.abs(fast.position - slow.position).max() <= 1e-12
    received = fast.extra["packets_received"][1][-1]
    lost = fast.extra["packets_lost"][1][-1]
    # every slot start in (0, 3] s is a packet: 230 slots, each sender's edges once
    per_sender = np.bincount(
        np.array([(k % N) for k in range(1, int(3.0 / 0.013 + 1e-9) + 1)]), minlength=N
    )
    edges = fast.edge_pairs - 1
    assert np.array_equal(received + lost, per_sender[edges[:, 1]])
    assert np.array_equal(received, slow.extra["packets_received"][1][-1])


@pytest.mark.parametrize("kind", ["tabular", "one per run"])
def test_packets_take_the_formation_the_compiled_block_ended_with(kind):
    # at a slot start the history takes the fleet with the formation values of the block's
    # last stage: a tabulated formation (not separable), and a batch of runs each with its
    # own formation (values per run)
    topology = shoal.graph.random(N, 2.0, (0.5, 1.5), seed=4)
    if kind == "tabular":
        form = formation_from_expressions(N, ["10*cos(0.1*t*(i+1))", "10*sin(0.1*t*(i+1))"])
    else:
        form = [
            formation_from_expressions(
                N, [f"{r}*cos(0.1*t + 2*pi*i/N)", f"{r}*sin(0.1*t + 2*pi*i/N)"]
            )
            for r in (5.0, 8.0, 11.0)
        ]
    x0 = np.random.default_rng(0).normal(scale=5.0, size=(3, N, 2))
    channel = Tdma(
        0.37,
        tuple(range(N)),
        "relative",
        "first-order",
        LossModel("independent", 0.2, range_model=RangeModel(14.0, "linear")),
    )
    fleet = Fleet(topology, [-2.0, -1.2], [0.5, 0.9], x0, np.zeros_like(x0))
    steps = {"duration": 20.0, "dt": 0.01, "output_dt": 0.05}
    fast = run(fleet, form, **steps, channel=channel)
    slow = run(replace(fleet, vehicle=_NumpyIntegrator()), form, **steps, channel=channel)
    # measured: 0 (tabular) and 1.4e-14 m (the separable form's sums in another order)
    assert np.abs(fast.position - slow.position).max() <= 1e-10
    for name, (_, values, _) in fast.extra.items():
        assert np.array_equal(values, slow.extra[name][1]), name
