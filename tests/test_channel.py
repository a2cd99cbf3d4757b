"""The channel value decides what each receiver holds of each sender (issue 11): a channel
defined outside shoal runs through both the compiled loop and the numpy path, and the
ideal channel is the default."""

import numpy as np
import pytest
from numba import njit

import shoal
from conftest import engine_args, swap
from shoal.certify.links import DelayLinks
from shoal.channels.base import Channel, ChannelFastPath
from shoal.channels.ideal import IDEAL
from shoal.sim import run
from shoal.vehicles import DoubleIntegrator


@njit(cache=True, nogil=True, inline="always")
def _scaled_heard(ex, ev, state, t):
    """Receivers hold the senders' errors scaled by state[0] (a lossy gain, for the test)."""
    return ex * state[0], ev * state[0]


class _Scaled(Channel):
    """Receivers hold ``gain`` times each sender's current errors."""

    kind = "scaled"

    def __init__(self, gain, knots=()):
        self.gain = gain
        self._knots = np.asarray(knots, dtype=float)

    @classmethod
    def from_scenario(cls, options, context):
        return cls(options["gain"])

    def links(self, topology):
        return DelayLinks(self.kind, self.describe())

    def heard(self, ex, ev, edges, t=0.0, history=None):
        # per edge: what each receiver holds of its sender
        return self.gain * edges.held(ex), self.gain * edges.held(ev)

    def describe(self):
        return f"scaled by {self.gain}"

    def knots(self, duration):
        return self._knots

    def fast_path(self):
        return ChannelFastPath("scaled_test", _scaled_heard, np.array([self.gain]))


class _NumpyScaled(_Scaled):
    def fast_path(self):
        return None


class _NumpyIntegrator(DoubleIntegrator):
    def fast_path(self, n_axes):
        return None


def test_a_channel_decides_what_is_held_on_both_paths():
    _, _, args = engine_args("paper-sim1", 20.0)
    ideal = run(**args, dt=0.01, output_dt=0.05)
    assert np.array_equal(
        run(**args, dt=0.01, output_dt=0.05, channel=IDEAL).position, ideal.position
    )
    # gain 1 holds exactly the senders' errors: the ideal channel's arithmetic
    one = run(**args, dt=0.01, output_dt=0.05, channel=_Scaled(1.0))
    assert np.array_equal(one.position, ideal.position)
    half = run(**args, dt=0.01, output_dt=0.05, channel=_Scaled(0.5))
    numpy_half = run(**args, dt=0.01, output_dt=0.05, channel=_NumpyScaled(0.5))
    numpy_both = run(
        **swap(args, vehicle=_NumpyIntegrator()), dt=0.01, output_dt=0.05, channel=_NumpyScaled(0.5)
    )
    assert np.abs(half.position - numpy_half.position).max() <= 1e-9
    assert np.abs(half.position - numpy_both.position).max() <= 1e-9
    # holding half of every neighbour's error changes the fleet (measured 0.086 m at the
    # peak of the transient): the channel is read
    assert np.abs(half.position - ideal.position).max() > 0.02
    # the protocol's command, recomputed from the states, also goes through the channel
    assert np.abs(half.control - numpy_both.control).max() <= 1e-8


def test_a_channel_adds_its_own_times_to_the_step_grid():
    # a knot off the dt grid splits one step in two: RK4 then differs by its local error
    # (about h^5 of the fast modes), far above rounding and far below the solution scale
    _, _, args = engine_args("paper-sim1", 2.0)
    plain = run(**args, dt=0.01, output_dt=0.05, channel=_Scaled(1.0))
    split = run(**args, dt=0.01, output_dt=0.05, channel=_Scaled(1.0, knots=[0.5034]))
    gap = np.abs(plain.position - split.position).max()
    assert 1e-14 < gap < 1e-6, gap


def test_a_scenario_names_its_channel_and_bad_tables_name_their_key():
    import pytest

    import shoal
    from shoal.scenario.load import packaged_text, parse_scenario

    text = packaged_text("paper-sim2")
    assert parse_scenario(text).channel is IDEAL  # the default
    sc = parse_scenario(text + '\n[channel]\nkind = "ideal"\n')
    assert sc.channel is IDEAL
    with pytest.raises(shoal.ScenarioError, match=r"channel\.kind: unknown kind 'acoustic'"):
        parse_scenario(text + '\n[channel]\nkind = "acoustic"\n')
    with pytest.raises(shoal.ScenarioError, match=r"channel\.delay: unknown key"):
        parse_scenario(text + '\n[channel]\nkind = "ideal"\ndelay = 1.0\n')
    ds = shoal.simulate(sc)
    assert ds.attrs["channel"] == "ideal (instant, lossless, continuous)"


def test_the_engine_refuses_a_channel_or_vehicle_that_is_not_one():
    # the contracts are types: a look-alike is named, not probed
    _, _, args = engine_args("paper-sim1", 1.0)

    class LookAlike:
        def heard(self, ex, ev, edges, t=0.0, history=None):
            return None, None

    for key, arguments in (
        ("channel", {**args, "channel": LookAlike()}),
        ("vehicle", swap(args, vehicle=LookAlike())),
        ("fleet", {**args, "fleet": LookAlike()}),
    ):
        with pytest.raises(shoal.ScenarioError) as caught:
            run(**arguments, dt=0.01, output_dt=0.05)
        assert caught.value.where == key and "LookAlike" in caught.value.what
