"""The double integrator with first-order actuator lag: a vehicle added as one file and one
registry line (issue 11), checked against the ideal fleet, its own numpy path and batches."""

import numpy as np
import pytest

import shoal
from conftest import engine_args, swap
from shoal.scenario.load import packaged_text, parse_scenario
from shoal.sim import Fleet, run
from shoal.sweep.spec import parse_sweep
from shoal.vehicles.lagged_double_integrator import LaggedDoubleIntegrator


class _NumpyLagged(LaggedDoubleIntegrator):
    """The same vehicle without its compiled twin: the generic numpy RK4 steps it."""

    def fast_path(self, n_axes):
        return None


def test_a_vanishing_lag_converges_to_the_ideal_fleet_at_first_order():
    # the lag delays the command by about tau: the gap to the ideal fleet shrinks like tau
    _, _, args = engine_args("paper-sim1", 10.0)
    ideal = run(**args, dt=5e-4, output_dt=0.01).position
    gaps = []
    for tau in (0.02, 0.002):
        lagged = run(
            **swap(args, vehicle=LaggedDoubleIntegrator(tau)), dt=5e-4, output_dt=0.01
        ).position
        gaps.append(float(np.abs(lagged - ideal).max()))
    assert gaps[0] > 1e-3  # the lag is visible at all
    # first order: ten times smaller tau, about ten times smaller gap (RK4's own error at
    # dt = 5e-4 is below 1e-9 here, far under either gap)
    assert 7.0 < gaps[0] / gaps[1] < 13.0, gaps


def test_the_compiled_path_equals_the_numpy_path():
    _, _, args = engine_args("paper-sim2", 20.0)
    fast = run(**swap(args, vehicle=LaggedDoubleIntegrator(0.3)), dt=0.01, output_dt=0.05)
    slow = run(**swap(args, vehicle=_NumpyLagged(0.3)), dt=0.01, output_dt=0.05)
    assert len(fast.states) == 3
    for a, b in zip(fast.states, slow.states, strict=True):
        # the same arithmetic in the same order, but numpy's and numba's sums may round
        # differently in the protocol: a few ulps of the largest value
        assert np.abs(a - b).max() <= 1e-12 * (1.0 + np.abs(b).max())
    assert np.abs(fast.extra["actual_acceleration"][1] - slow.states[2]).max() <= 1e-9


def test_per_run_time_constants_batch_like_separate_runs(rng):
    sc, cert, _ = engine_args("paper-sim1", 8.0)
    taus = [0.05, 0.2, 0.6]
    x0 = sc.initial_position + rng.normal(size=(3, 5, 2))
    v0 = np.broadcast_to(sc.initial_velocity, x0.shape)
    vehicles = [LaggedDoubleIntegrator(t) for t in taus]
    batch = run(
        Fleet(sc.topology, cert.K1, cert.K2, x0, v0, vehicle=vehicles),
        sc.formation,
        duration=8.0,
        dt=0.01,
        output_dt=0.05,
    )
    generic = run(
        Fleet(sc.topology, cert.K1, cert.K2, x0, v0, vehicle=[_NumpyLagged(t) for t in taus]),
        sc.formation,
        duration=8.0,
        dt=0.01,
        output_dt=0.05,
    )
    for b, vehicle in enumerate(vehicles):
        one = run(
            Fleet(sc.topology, cert.K1, cert.K2, x0[b], v0[b], vehicle=vehicle),
            sc.formation,
            duration=8.0,
            dt=0.01,
            output_dt=0.05,
        )
        for part_batch, part_one in zip(batch.states, one.states, strict=True):
            assert np.array_equal(part_batch[:, b], part_one)  # one run's arithmetic alone
    for a, b in zip(batch.states, generic.states, strict=True):
        assert np.abs(a - b).max() <= 1e-12 * (1.0 + np.abs(b).max())
    # the runs differ by their lag
    assert np.abs(batch.position[:, 0] - batch.position[:, 2]).max() > 0.1


def _lagged_text(extra="time_constant = 0.1\n"):
    return packaged_text("paper-sim2") + '\n[vehicle]\nmodel = "lagged-double-integrator"\n' + extra


def test_a_scenario_file_selects_it_and_the_dataset_carries_its_variable():
    sc = parse_scenario(_lagged_text("time_constant = 0.02\n"))
    assert isinstance(sc.vehicle, LaggedDoubleIntegrator) and sc.vehicle.runs == 1
    ds = shoal.simulate(sc)
    assert ds.attrs["vehicle"] == "double integrator with actuator lag tau = 0.02 s"
    a = ds["actual_acceleration"]
    assert a.attrs["units"] == "m s-2" and a.shape == ds["position"].shape
    assert "ideal_position" in ds  # a non-ideal vehicle is compared with the ideal fleet
    # Theorem 2's K2 for sim 2 is high-gain: a 20 ms lag already leaves the fleet 0.78 m
    # off the ideal one at 60 s (0.1 s: 5.2 m and growing; 0.3 s diverges)
    gap = float(np.abs(ds["position"] - ds["ideal_position"]).max())
    assert 0.1 < gap < 2.0


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        ("", "vehicle.time_constant: required key is missing"),
        ("time_constant = -0.1\n", "vehicle.time_constant: input should be greater than 0"),
        ('time_constant = "0.1"\n', "vehicle.time_constant: input should be a valid number"),
        ("time_constant = 0.1\nlimits = 3\n", "vehicle.limits: unknown key"),
        (
            "time_constant = 0.1\n[environment]\ncurrent = { speed = 0.3, direction = 0.0 }\n",
            "environment.current: acts on the hull",
        ),
    ],
)
def test_bad_options_name_their_key(extra, message):
    with pytest.raises(shoal.ScenarioError, match=message):
        parse_scenario(_lagged_text(extra))


def test_a_sweep_varies_the_time_constant_and_checks_each_value(tmp_path):
    base = tmp_path / "lagged.toml"
    base.write_text(_lagged_text())
    good = parse_sweep(
        f'base = "{base}"\nmode = "grid"\n[vary]\n"vehicle.time_constant" = [0.05, 0.1]\n'
    )
    assert [r["vehicle.time_constant"] for r in good.runs] == [0.05, 0.1]
    with pytest.raises(shoal.ScenarioError, match=r"vary.vehicle.time_constant: value 2 \(-1.0\)"):
        parse_sweep(
            f'base = "{base}"\nmode = "grid"\n[vary]\n"vehicle.time_constant" = [0.05, 0.1, -1.0]\n'
        )
    with pytest.raises(shoal.ScenarioError, match=r"unknown key: 'vehicle\.tau'"):
        parse_sweep(f'base = "{base}"\nmode = "grid"\n[vary]\n"vehicle.tau" = [0.05]\n')
