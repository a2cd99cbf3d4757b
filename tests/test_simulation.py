import warnings
from dataclasses import replace

import numpy as np
import pytest

import shoal
from conftest import engine_args
from shoal import graph
from shoal.certify import center, theory
from shoal.formation import formation_from_expressions
from shoal.mission.simulation import (
    DivergenceWarning,
    FailedConditionWarning,
    StepSizeWarning,
    simulate,
)
from shoal.output.io import atomic_write, read_result, write_netcdf
from shoal.output.metrics import minimum_distance, minimum_distances, settling_time
from shoal.scenario.load import Gains, Scenario, SimulationSettings
from shoal.sim import Fleet, run


def measured_center(ds):
    u = ds["left_eigenvector"].values
    return np.einsum("j,tjk->tk", u, ds["position"].values - ds["formation_position"].values)


@pytest.fixture(scope="module")
def paper_runs():
    out = {}
    for name in ("paper-sim1", "paper-sim2", "paper-sim3"):
        sc = shoal.load_scenario(name)
        out[name] = {integ: simulate(sc, integrator=integ) for integ in ("rk4", "adaptive")}
    return out


@pytest.mark.parametrize("name", ["paper-sim1", "paper-sim2", "paper-sim3"])
def test_paper_centre_matches_lemma5_at_every_output_time(paper_runs, name):
    for integ, tol in (("rk4", 1e-6), ("adaptive", 1e-8)):
        ds = paper_runs[name][integ]
        gap = np.abs(measured_center(ds) - ds["center_position"].values).max()
        assert gap < tol, (integ, gap)
        assert float(ds["formation_error"].values[-1]) < 1e-6
        assert ds["time"].values[-1] == 60.0 and ds.sizes["time"] == 1201


def test_rk4_and_adaptive_agree_on_paper_sim1(paper_runs):
    a, b = paper_runs["paper-sim1"]["rk4"], paper_runs["paper-sim1"]["adaptive"]
    assert np.abs(a["position"].values - b["position"].values).max() < 1e-6
    assert np.abs(a["velocity"].values - b["velocity"].values).max() < 1e-6


def _random_case(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 31))
    topo = graph.random(n, float(rng.uniform(1.0, min(3.0, n - 1))), (0.5, 1.5), seed=seed)
    form = formation_from_expressions(
        n,
        ["a*sin(w*t + p) + b", "a*cos(w*t + p) - b + 0.1*t"],
        parameters={
            "a": rng.uniform(1, 5, n).tolist(),
            "p": rng.uniform(0, 2 * np.pi, n).tolist(),
            "b": rng.uniform(-3, 3, n).tolist(),
            "w": float(rng.uniform(0.05, 0.4)),
        },
    )
    k1 = theory.k1_from_modes([-1 + 1j, -1 - 1j])
    k2 = theory.theorem2_gain(k1, topo.re_lambda2()).K2
    x0, v0 = rng.uniform(-5, 5, (n, 2)), rng.uniform(-1, 1, (n, 2))
    return topo, form, k1, k2, x0, v0


@pytest.mark.parametrize("seed", range(20))
def test_random_digraph_centre_and_convergence(seed):
    topo, form, k1, k2, x0, v0 = _random_case(seed)
    u = topo.left_null_vector()
    for integ, tol in (("rk4", 1e-6), ("adaptive", 1e-8)):
        r = run(
            Fleet(topo, k1, k2, x0, v0),
            form,
            duration=60.0,
            dt=0.01,
            output_dt=0.05,
            integrator=integ,
        )
        f = form.evaluate(r.times)
        cx, cv = center.formation_center(r.times, x0, v0, form, k1, u)
        measured = np.einsum("j,tjk->tk", u, r.position - f.position)
        assert np.abs(measured - cx).max() < tol
        ex = r.position[-1] - f.position[-1] - cx[-1]
        ev = r.velocity[-1] - f.velocity[-1] - cv[-1]
        assert np.sqrt(((ex**2).sum(-1) + (ev**2).sum(-1)).max()) < 1e-6


def test_rk4_keeps_fourth_order_across_breakpoints():
    sc, _, args = engine_args("paper-sim1", 20.0)
    ref = run(
        **args, dt=0.04, output_dt=0.04, integrator="adaptive"
    ).position  # 10 + breakpoints inside the run: 3
    coarse = run(**args, dt=0.04, output_dt=0.04, integrator="rk4").position
    fine = run(**args, dt=0.02, output_dt=0.04, integrator="rk4").position
    e_coarse, e_fine = np.abs(coarse - ref).max(), np.abs(fine - ref).max()
    assert sc.formation.breakpoints(0, 20).size == 3
    assert 13.0 < e_coarse / e_fine < 19.0, e_coarse / e_fine


def test_rk4_order_is_lost_if_the_piece_reference_is_dropped():
    # the mechanism matters: evaluating the last stage with the right-continuous sign
    # (reference = t) drops the order at every breakpoint
    sc, _, exact = engine_args("paper-sim1", 20.0)

    class PlainSign:
        n_agents, dimension = 5, 2

        def evaluate(self, t, reference=None):
            return sc.formation.evaluate(t)

        def breakpoints(self, t0, t1):
            return sc.formation.breakpoints(t0, t1)

    _, _, args = engine_args("paper-sim1", 20.0, formation=PlainSign())
    ref = run(**exact, dt=0.04, output_dt=0.04, integrator="adaptive").position
    e_coarse = np.abs(run(**args, dt=0.04, output_dt=0.04, integrator="rk4").position - ref).max()
    e_fine = np.abs(run(**args, dt=0.02, output_dt=0.04, integrator="rk4").position - ref).max()
    assert e_coarse / e_fine < 6.0


def test_as_printed_sim1_keeps_error_above_one_after_ten_seconds():
    with pytest.warns(FailedConditionWarning, match="infeasible"):
        ds = simulate(shoal.load_scenario("paper-sim1-as-printed"))
    e = ds["formation_error"].values[ds["time"].values >= 10.0]
    assert e.min() > 1.0


def test_unstable_design_diverges_into_a_partial_result():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ds = simulate(shoal.load_scenario("paper-sim2-as-printed"))
    kinds = {type(w.message) for w in caught}
    assert FailedConditionWarning in kinds and DivergenceWarning in kinds
    assert ds.attrs["partial"] == 1 and "diverged" in ds.attrs["partial_reason"]
    assert 5.0 < ds["time"].values[-1] < 60.0
    assert np.all(np.isfinite(ds["position"].values))


def test_batch_axis_equals_separate_runs(rng):
    sc = shoal.load_scenario("paper-sim1")
    cert = shoal.design(sc)
    x0 = sc.initial_position + rng.normal(size=(3, 5, 2))
    v0 = sc.initial_velocity + rng.normal(size=(3, 5, 2))
    steps = {"duration": 10.0, "dt": 0.01, "output_dt": 0.1}
    batch = run(Fleet(sc.topology, cert.K1, cert.K2, x0, v0), sc.formation, **steps)
    for b in range(3):
        single = run(Fleet(sc.topology, cert.K1, cert.K2, x0[b], v0[b]), sc.formation, **steps)
        assert np.abs(batch.position[:, b] - single.position).max() <= 1e-12
        assert np.abs(batch.control[:, b] - single.control).max() <= 1e-12


def test_result_file_reads_back_equal(tmp_path, paper_runs):
    ds = paper_runs["paper-sim1"]["rk4"]
    write_netcdf(ds, tmp_path / "result.nc")
    back = read_result(tmp_path / "result.nc")
    for name in ds.data_vars:
        assert np.array_equal(back[name].values, ds[name].values), name
        assert back[name].attrs["units"] == ds[name].attrs["units"]
    assert np.array_equal(back.attrs["K2"], ds.attrs["K2"])
    assert back.attrs["scenario"] == shoal.load_scenario("paper-sim1").source
    assert list(back["axis"].values) == ["x", "y"] and list(back["agent"].values) == [1, 2, 3, 4, 5]


def test_interrupted_write_leaves_no_file(tmp_path):
    def fail(tmp):
        tmp.write_text("half")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        atomic_write(tmp_path / "result.nc", fail)
    assert list(tmp_path.iterdir()) == []


def test_oversized_output_refused_before_running():
    sc = shoal.load_scenario("paper-sim1")
    big = Scenario(
        name="big",
        dimension=2,
        topology=graph.cycle(20000),
        formation=formation_from_expressions(20000, ["0*t", "0*t"]),
        gains=Gains(sc.gains.K1, None),
        initial_position=np.zeros((20000, 2)),
        initial_velocity=np.zeros((20000, 2)),
        simulation=SimulationSettings(1000.0, 0.01, 0.01),
    )
    with pytest.raises(
        shoal.ScenarioError, match=r"simulation.output_dt: the output would be about \d+"
    ):
        simulate(big)


def test_settling_time_and_minimum_distance():
    t = np.arange(6.0)
    assert settling_time(t, np.array([5, 3, 0.5, 2, 0.4, 0.1]), 1.0) == 4.0
    assert settling_time(t, np.array([5, 3, 2, 2, 2, 2.0]), 1.0) is None
    pos = np.random.default_rng(1).normal(size=(7, 6, 2))
    d, k, (i, j) = minimum_distance(pos)
    brute = min(
        np.linalg.norm(pos[s, a] - pos[s, b])
        for s in range(7)
        for a in range(6)
        for b in range(a + 1, 6)
    )
    assert d == pytest.approx(brute) and d == pytest.approx(np.linalg.norm(pos[k, i] - pos[k, j]))


def test_rk4_step_warning_predicts_divergence():
    # complete graph of 6 with weight 10: lambda = 60 and k22 = 5 give a mode |s| ~ 300 1/s
    text = (
        'name = "stiff"\n[topology]\nkind = "complete"\nagents = 6\nweight = 10.0\n'
        '[formation]\nposition = ["cos(t + i)", "sin(t + i)"]\n[gains]\nK1 = [-1.0, -2.0]\nK2 = [5.0, 5.0]\n'
        "[initial]\nrandom = { seed = 2 }\n[simulation]\nduration = 20.0\ndt = DT\noutput_dt = 0.1\n"
    )
    flagged = shoal.parse_scenario(text.replace("DT", "0.01"))
    cert = shoal.design(flagged)
    (note,) = [w for w in cert.warnings if "rk4 at dt" in w]
    assert "is unstable" in note and "a divergence is numerical" in note
    limit = float(note.rsplit("stable below ", 1)[1].split()[0])
    assert 0.001 < limit < 0.01
    with (
        pytest.warns(DivergenceWarning, match="the divergence is numerical"),
        pytest.warns(StepSizeWarning, match="is unstable"),
    ):
        assert simulate(flagged).attrs["partial"] == 1
    fine = shoal.parse_scenario(text.replace("DT", "0.004"))
    # stable at 0.004 s (|s| dt = 1.2: coarse for the fastest mode, which the warning says)
    notes = [w for w in shoal.design(fine).warnings if "rk4 at dt" in w]
    assert limit > 0.004 and notes and all("is coarse" in w for w in notes)
    with pytest.warns(StepSizeWarning, match="is coarse"):
        ds = simulate(fine)
    assert ds.attrs["partial"] == 0 and float(ds["formation_error"].values[-1]) < 1e-6


@pytest.mark.parametrize("n_agents", [7, 230])
def test_batched_minimum_distances_equal_the_pairwise_matrix_per_run(n_agents, rng):
    # 7 agents: offsets per agent; 230: the k-d tree; both against the full distance matrix
    position = rng.normal(size=(9, 3, n_agents, 2)) * 10.0
    got = minimum_distances(position)
    for b in range(3):
        want, _, _ = minimum_distance(position[:, b])
        assert got[b] == pytest.approx(want, rel=1e-12)


def test_integrators_are_values_that_answer_for_their_own_stability():
    from shoal.errors import ScenarioError
    from shoal.sim.adaptive import Adaptive
    from shoal.sim.integrators import integrator_named
    from shoal.sim.rk4 import ACCURACY_RADIUS, RK4, STABILITY_RADIUS

    # RK4's region reaches |s| dt = 2.785 on the negative real axis; the bound is 2.5, and
    # from |s| dt = 0.2 on the step is coarse (the warning says so, with the dt to use)
    assert RK4(0.1).stability_warning(1.9) is None
    coarse = RK4(0.1).stability_warning(24.0)
    assert "is coarse" in coarse and f"use dt below {ACCURACY_RADIUS / 24.0:.3g} s" in coarse
    warning = RK4(0.1).stability_warning(26.0)
    assert "is unstable" in warning and f"stable below {STABILITY_RADIUS / 26.0:.3g} s" in warning
    assert Adaptive().stability_warning(1e9) is None
    assert integrator_named("rk4", 0.02) == RK4(0.02)
    with pytest.raises(ScenarioError, match=r"simulation\.integrator: unknown integrator 'euler'"):
        integrator_named("euler", 0.02, "simulation.integrator")
    # a value runs exactly as its name
    _, _, args = engine_args("paper-sim1", 5.0)
    by_name = run(**args, dt=0.01, output_dt=0.05, integrator="rk4")
    by_value = run(**args, dt=0.01, output_dt=0.05, integrator=RK4(0.01))
    assert by_value.integrator == "rk4"
    assert np.array_equal(by_name.position, by_value.position)
    with pytest.raises(
        ScenarioError, match=r"integrator: its step 0\.02 s differs from dt = 0\.01 s"
    ):
        run(**args, dt=0.01, output_dt=0.05, integrator=RK4(0.02))


def test_a_formation_at_rest_at_the_origin_runs_on_the_compiled_path():
    # "0" on every axis has no time basis at all: the compiled loop's stage tables once
    # stacked an empty list and crashed; the fleet must instead reach consensus at rest
    from shoal.formation import formation_from_expressions
    from shoal.vehicles import DoubleIntegrator

    class NumpyIntegrator(DoubleIntegrator):
        def fast_path(self, n_axes):
            return None

    still = formation_from_expressions(3, ["0", "0"])
    x0 = np.arange(6.0).reshape(3, 2)
    fleet = Fleet(shoal.graph.cycle(3), [-2.0, -1.2], [0.3, 0.7], x0, np.zeros((3, 2)))
    steps = {"duration": 30.0, "dt": 0.05, "output_dt": 0.5}
    fast = shoal.sim.run(fleet, still, **steps)
    slow = shoal.sim.run(replace(fleet, vehicle=NumpyIntegrator()), still, **steps)
    assert np.abs(fast.position - slow.position).max() <= 1e-12
    # K1 = [-2, -1.2] pulls every state to the origin (e ~ exp(-t) at least): far below 1e-6
    assert np.abs(fast.position[-1]).max() < 1e-6
