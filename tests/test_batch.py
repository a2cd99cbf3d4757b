"""Batched runs (issue 5): a batch of B runs equals B separate runs, on every path."""

import dataclasses
from dataclasses import replace

import numpy as np
import pytest

import shoal
from shoal.formation import formation_from_expressions
from shoal.formation.batch import FormationBatch
from shoal.formation.separable import separate
from shoal.sim import Fleet, run
from shoal.sim.protocol import EdgeList, formation_control
from shoal.sim.stage_tables import stage_values
from shoal.vehicles import DoubleIntegrator
from shoal.vehicles.base import Vehicle


def _with_parameters(formation, **values):
    """The same expressions with other parameter values (what a sweep does)."""
    return dataclasses.replace(formation, parameters={**formation.parameters, **values}, _cache={})


@pytest.mark.parametrize("name", ["paper-sim1", "paper-sim2"])
def test_batch_of_gains_weights_formations_and_states_equals_separate_runs(name, rng):
    # paper-sim1's formation switches (tabulated path), paper-sim2's is separable
    sc = shoal.load_scenario(name)
    cert = shoal.design(sc)
    runs = 4
    n_edges = sc.topology.edges[0].size
    k1 = cert.K1 + rng.uniform(-0.2, 0.0, size=(runs, 2))
    k2 = cert.K2 * rng.uniform(0.8, 1.2, size=(runs, 2))
    weights = rng.uniform(0.5, 1.5, size=(runs, n_edges))
    x0 = sc.initial_position + rng.normal(size=(runs, *sc.initial_position.shape))
    v0 = sc.initial_velocity + rng.normal(size=(runs, *sc.initial_velocity.shape))
    first = next(iter(sc.formation.parameters))
    value = sc.formation.parameters[first]
    # scaling the first parameter (sim1: the radius r) keeps the switching times
    forms = [_with_parameters(sc.formation, **{first: value * (1 + 0.1 * b)}) for b in range(runs)]
    if name == "paper-sim1":
        assert first == "r"
    batch = run(
        Fleet(sc.topology, k1, k2, x0, v0, weights=weights),
        forms,
        duration=12.0,
        dt=0.01,
        output_dt=0.1,
    )
    assert batch.position.shape == (121, runs, sc.n_agents, 2)
    for b in range(runs):
        receivers, senders, _ = sc.topology.edges
        w_b = np.zeros((sc.n_agents, sc.n_agents))
        w_b[receivers, senders] = weights[b]
        topo_b = shoal.graph.Topology.from_adjacency(w_b)
        single = run(
            Fleet(topo_b, k1[b], k2[b], x0[b], v0[b]),
            forms[b],
            duration=12.0,
            dt=0.01,
            output_dt=0.1,
        )
        scale = 1.0 + np.abs(single.position).max()
        assert np.abs(batch.position[:, b] - single.position).max() <= 1e-12 * scale
        assert np.abs(batch.velocity[:, b] - single.velocity).max() <= 1e-12 * scale
        assert np.abs(batch.control[:, b] - single.control).max() <= 1e-12 * scale
    # and the runs really differ (the test would pass vacuously otherwise)
    assert np.abs(batch.position[-1, 0] - batch.position[-1, 1]).max() > 1e-3


class _PlainDoubleIntegrator(Vehicle):
    """The double integrator through the generic (numpy, any-vehicle) RK4 path."""

    def __init__(self):
        self._inner = DoubleIntegrator()

    def initial_state(self, position, velocity):
        return self._inner.initial_state(position, velocity)

    def outer_state(self, state):
        return self._inner.outer_state(state)

    def derivative(self, t, state, command):
        return self._inner.derivative(t, state, command)


@pytest.mark.parametrize("name", ["paper-sim1", "paper-sim3"])
def test_compiled_fast_path_equals_the_generic_rk4(name):
    sc = shoal.load_scenario(name)
    cert = shoal.design(sc)
    fleet = sc.fleet(cert.K1, cert.K2)
    steps = {"duration": 20.0, "dt": 0.01, "output_dt": 0.05}
    fast = run(fleet, sc.formation, **steps)
    generic = run(replace(fleet, vehicle=_PlainDoubleIntegrator()), sc.formation, **steps)
    # same arithmetic in the same order: equal to rounding
    assert np.abs(fast.position - generic.position).max() <= 1e-12
    assert np.abs(fast.control - generic.control).max() <= 1e-12


def test_held_values_per_edge_give_the_ideal_channel_protocol(rng):
    topo = shoal.graph.random(30, 3.0, (0.5, 1.5), seed=3)
    edges = EdgeList.from_topology(topo)
    ex, ev, acc = rng.normal(size=(3, 2, 30, 2))
    k1, k2 = np.array([-2.0, -1.2]), np.array([0.4, 0.9])
    ideal = formation_control(ex, ev, None, None, edges, k1, k2, acc)
    held = formation_control(ex, ev, edges.held(ex), edges.held(ev), edges, k1, k2, acc)
    assert np.array_equal(ideal, held)
    # an independent route: the Laplacian form u = K1 e - K2 (L (x) I) e + m_v'
    lap = topo.laplacian()
    lap = lap.toarray() if hasattr(lap, "toarray") else np.asarray(lap)
    dense = k1[0] * ex + k1[1] * ev - k2[0] * (lap @ ex) - k2[1] * (lap @ ev) + acc
    assert np.abs(ideal - dense).max() <= 1e-12


def test_protocol_refuses_per_run_values_of_the_wrong_batch():
    topo = shoal.graph.cycle(4)
    edges = EdgeList.from_topology(topo)
    e = np.zeros((3, 4, 2))
    with pytest.raises(shoal.ShoalError, match="K1 has 2 rows for 3 runs"):
        formation_control(e, e, None, None, edges, np.ones((2, 2)), np.ones(2), np.zeros((4, 2)))


def test_separable_form_equals_direct_evaluation():
    f = formation_from_expressions(
        7,
        ["(4 + sin(0.3*t))*cos(0.2*t + 2*pi*i/N) + 0.5*t", "3*exp(-0.1*t + i/N)*sin(t - i)"],
    )
    s = separate(f)
    assert s is not None
    t = np.linspace(0.0, 40.0, 97)
    direct = f.evaluate(t)
    values = np.einsum("iacq,tq->tiac", s.coefficients, s.basis(t))
    for c, want in enumerate((direct.position, direct.velocity, direct.acceleration)):
        assert np.abs(values[..., c] - want).max() <= 1e-13 * (1 + np.abs(want).max())


@pytest.mark.parametrize(
    "position",
    [["cos(t*i)", "0"], ["sign(sin(t))*i", "0"], ["(t + 1)**i", "0"]],
)
def test_formations_that_mix_time_and_agent_are_not_separable(position):
    assert separate(formation_from_expressions(4, position)) is None


def test_stage_values_take_the_step_midpoints_switches():
    sc = shoal.load_scenario("paper-sim1")
    bp = sc.formation.breakpoints(0.0, 60.0)[0]
    a, b = np.array([bp - 0.01]), np.array([bp])
    values = stage_values(sc.formation, a, 0.5 * (a + b), b)
    assert values.tabular
    # the end of a step that lands on a breakpoint keeps the piece before it
    before = sc.formation.evaluate(np.array([bp]), np.array([bp - 0.005])).velocity[0]
    assert np.array_equal(values.table[0, 2, 0, :, :, 1], before)


def test_a_batch_cannot_mix_formations_that_switch_at_different_times():
    sc = shoal.load_scenario("paper-sim1")
    other = _with_parameters(sc.formation, w=0.3)
    batch = FormationBatch((sc.formation, other))
    with pytest.raises(shoal.ShoalError, match="member 1 switches at other times"):
        batch.breakpoints(0.0, 60.0)


@pytest.mark.parametrize("generic", [False, True])
def test_a_diverging_run_does_not_stop_the_rest_of_its_batch(generic):
    """On the compiled path and on the generic numpy RK4 (a vehicle without a fused loop)."""
    sc = shoal.load_scenario("paper-sim1")
    cert = shoal.design(sc)
    vehicle = _PlainDoubleIntegrator() if generic else None
    # run 1's K1 has an unstable centre mode (k12 > 0): it diverges, run 0 must not notice
    k1 = np.array([cert.K1, [-2.0, 9.0]])
    x0 = np.stack([sc.initial_position] * 2)
    v0 = np.stack([sc.initial_velocity] * 2)
    fleet = Fleet(sc.topology, k1, np.array([cert.K2, cert.K2]), x0, v0, vehicle=vehicle)
    batch = run(fleet, sc.formation, duration=30.0, dt=0.01, output_dt=0.1)
    single = run(
        Fleet(sc.topology, cert.K1, cert.K2, x0[0], v0[0], vehicle=vehicle),
        sc.formation,
        duration=30.0,
        dt=0.01,
        output_dt=0.1,
    )
    alone = run(
        Fleet(sc.topology, k1[1], cert.K2, x0[1], v0[1], vehicle=vehicle),
        sc.formation,
        duration=30.0,
        dt=0.01,
        output_dt=0.1,
    )
    assert not batch.partial and batch.times[-1] == 30.0
    assert np.isnan(batch.diverged_time[0]) and 0.0 < batch.diverged_time[1] < 30.0
    assert np.array_equal(batch.position[:, 0], single.position)
    # the diverging run stops, alone, at the output time the batch records for it
    assert alone.partial and alone.times[-1] < batch.diverged_time[1] <= alone.times[-1] + 0.1
    after = batch.times >= batch.diverged_time[1]
    assert np.all(np.isnan(batch.position[after, 1]))
    assert np.array_equal(batch.position[~after, 1], alone.position)


def test_a_batch_whose_runs_all_diverge_stops_at_the_last_divergence():
    sc = shoal.load_scenario("paper-sim1")
    k1 = np.array([[-2.0, 9.0], [-2.0, 6.0]])  # both unstable, run 1 more slowly
    x0 = np.stack([sc.initial_position] * 2)
    v0 = np.stack([sc.initial_velocity] * 2)
    fleet = Fleet(sc.topology, k1, np.array([[0.5, 1.0]] * 2), x0, v0)
    steps = {"duration": 60.0, "dt": 0.01, "output_dt": 0.1}
    fused = run(fleet, sc.formation, **steps)
    generic = run(replace(fleet, vehicle=_PlainDoubleIntegrator()), sc.formation, **steps)
    for result in (fused, generic):
        first, last = result.diverged_time
        assert result.partial and 0.0 < first < last < 60.0
        assert result.times[-1] < last  # saved up to the last output before it
    assert np.array_equal(fused.diverged_time, generic.diverged_time)
