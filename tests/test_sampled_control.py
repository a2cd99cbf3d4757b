"""Sampled-data control: the zero-order-hold certificate per mode, the whole system, the run."""

import json
import subprocess
import sys

import numpy as np
import pytest

import shoal
from shoal.certify.sampled import largest_radius, longest_period, mode_maps
from shoal.certify.theory import subsystem_max_real_part
from shoal.graph import families
from shoal.scenario.load import packaged_text, parse_scenario
from shoal.sim.engine import run

SHOAL = [sys.executable, "-m", "shoal.cli"]


def whole_map(K1, K2, laplacian, period):
    """The whole fleet's map over one tick (per axis): states (agent, [x, v])."""
    n = laplacian.shape[0]
    step = np.kron(np.eye(n), np.array([[1.0, period], [0.0, 1.0]]))
    hold = np.kron(np.eye(n), np.array([[period**2 / 2.0], [period]]))
    gain = np.kron(np.eye(n), np.asarray(K1)[None, :]) - np.kron(laplacian, np.asarray(K2)[None, :])
    return step + hold @ gain


@pytest.mark.parametrize("seed", range(12))
def test_the_modes_maps_are_the_whole_systems_roots(seed):
    # eig of the whole N-vehicle map = union of eig Phi(lambda) over every eigenvalue of L
    # (lambda = 0 included: the centre's own)
    rng = np.random.default_rng(seed)
    topology = families.random(int(rng.integers(3, 9)), 2.0, (0.5, 2.0), seed=seed)
    K1, K2 = np.array([-rng.uniform(0.1, 1), -rng.uniform(0, 1)]), rng.uniform(0.1, 2, 2)
    period = float(rng.uniform(0.01, 1.5))
    roots = list(np.linalg.eigvals(whole_map(K1, K2, topology.laplacian().toarray(), period)))
    lam = np.concatenate([[0.0], topology.nonzero_eigenvalues()])
    expected = np.linalg.eigvals(mode_maps(K1, K2, lam, period)).ravel()
    for z in expected:
        k = int(np.argmin(np.abs(np.array(roots) - z)))
        assert abs(roots.pop(k) - z) < 1e-7
    assert roots == []


@pytest.mark.parametrize("name", ["paper-sim1", "paper-sim2", "paper-sim3"])
def test_the_longest_period_is_where_a_mode_reaches_the_unit_circle(name):
    sc = shoal.load_scenario(name)
    cert = shoal.design(sc)
    lam = sc.topology.nonzero_eigenvalues()
    longest = longest_period(cert.K1, cert.K2, lam)
    assert longest is not None and longest > 0
    assert largest_radius(cert.K1, cert.K2, lam, longest) == pytest.approx(1.0, abs=1e-9)
    assert largest_radius(cert.K1, cert.K2, lam, 0.999 * longest) < 1.0
    assert largest_radius(cert.K1, cert.K2, lam, 1.001 * longest) > 1.0
    # the continuous-time limit: ln(rho) / P -> the largest real part of Theorem 1's modes
    rate = float(subsystem_max_real_part(cert.K1, cert.K2, lam).max())
    small = 1e-4
    assert np.log(largest_radius(cert.K1, cert.K2, lam, small)) / small == pytest.approx(
        rate, rel=1e-3
    )


@pytest.mark.parametrize("share", [0.95, 1.05])
def test_the_engine_holds_the_command_exactly_as_the_map_says(share):
    # a static formation: the sampled fleet is exactly linear, and RK4 integrates a held
    # command (a quadratic in time) exactly, so the engine's state at every tick is the
    # map's to rounding; below the longest period it decays, above it grows
    sc = shoal.load_scenario("paper-sim1")
    cert = shoal.design(sc)
    longest = longest_period(cert.K1, cert.K2, sc.topology.nonzero_eigenvalues())
    period = round(share * longest, 2)
    formation = shoal.formation_from_expressions(5, ["0", "0"])
    rng = np.random.default_rng(4)
    p0, v0 = rng.uniform(-5, 5, (5, 2)), rng.uniform(-1, 1, (5, 2))
    ticks = 60
    result = run(
        shoal.sim.Fleet(sc.topology, cert.K1, cert.K2, p0, v0),
        formation,
        duration=ticks * period,
        dt=0.01,
        output_dt=period,
        controller_period=period,
    )
    step = whole_map(cert.K1, cert.K2, sc.topology.laplacian().toarray(), period)
    state = np.stack([p0, v0], axis=1).reshape(10, 2)  # (agent, [x, v]) per axis
    for k in range(1, ticks + 1):
        state = step @ state
        got = np.stack([result.position[k], result.velocity[k]], axis=1).reshape(10, 2)
        assert np.abs(got - state).max() <= 1e-9 * max(1.0, np.abs(state).max())
    spread = result.position - result.position.mean(axis=1, keepdims=True)
    grows = np.abs(spread[-1]).max() / np.abs(spread[0]).max()
    assert (grows < 0.5) if share < 1 else (grows > 2.0)


def test_the_command_is_held_between_ticks():
    sc = parse_scenario(packaged_text("paper-sim1") + "\n[controller]\nperiod = 0.5\n")
    ds = shoal.simulate(sc)
    t, u = ds["time"].values, ds["control"].values
    tick = np.floor(t / 0.5 + 1e-9)
    for k in np.unique(tick)[:20]:
        same = u[tick == k]
        assert np.array_equal(same, np.broadcast_to(same[0], same.shape))
    assert not np.array_equal(u[tick == 0][0], u[tick == 1][0])


def test_design_reports_the_controller_and_fails_past_the_longest_period(tmp_path):
    for period, code in ((0.5, 0), (0.75, 1)):
        path = tmp_path / f"ctl-{period}.toml"
        path.write_text(packaged_text("paper-sim1") + f"\n[controller]\nperiod = {period}\n")
        proc = subprocess.run(
            [*SHOAL, "design", path, "--json"], capture_output=True, text=True, timeout=300
        )
        assert proc.returncode == code, proc.stderr
        block = json.loads(proc.stdout)["controller"]
        assert block["period"] == period and block["stable"] == (code == 0)
        assert block["longest_period"] == pytest.approx(0.71391, abs=1e-5)


def test_bad_controller_tables_are_named():
    with pytest.raises(shoal.ScenarioError, match=r"controller\.period"):
        parse_scenario(packaged_text("paper-sim1") + "\n[controller]\nperiod = 0.001\n")
    with pytest.raises(shoal.ScenarioError, match=r"controller\.period"):
        parse_scenario(packaged_text("paper-sim1") + "\n[controller]\nperiod = -1.0\n")
    sc = parse_scenario(packaged_text("paper-sim1") + "\n[controller]\nperiod = 0.5\n")
    with pytest.raises(shoal.ScenarioError, match="fixed-step rk4"):
        shoal.simulate(sc, integrator="adaptive")


def test_make_scenario_takes_a_controller_period():
    formation = shoal.formation_from_expressions(5, ["0", "0"])
    args = ("made", families.cycle(5), formation, np.eye(5, 2), np.zeros((5, 2)))
    sc = shoal.make_scenario(*args, duration=10.0, dt=0.01, controller_period=0.3)
    cert = shoal.design(sc)
    assert cert.controller is not None and cert.controller.period == 0.3
    lam = sc.topology.nonzero_eigenvalues()
    assert cert.controller.longest_period == pytest.approx(longest_period(cert.K1, cert.K2, lam))
    with pytest.raises(shoal.ScenarioError, match=r"controller\.period"):
        shoal.make_scenario(*args, duration=10.0, dt=0.01, controller_period=0.001)
