"""Switching graphs: the disagreement matrices, the Lyapunov certificates, the search, the run."""

import subprocess
import sys

import numpy as np
import pytest
import scipy.linalg as sla

import shoal
from shoal.certify.resilience import reduced_graph
from shoal.certify.switching import certify_switching, disagreement_matrix
from shoal.certify.switching_search import first_divergence, worst_switching
from shoal.certify.theory import subsystem_matrices
from shoal.graph import families
from shoal.graph.events import FleetEvent, FleetEvents
from shoal.graph.topology import Topology
from shoal.scenario.load import parse_scenario
from shoal.sim.engine import run

SHOAL = [sys.executable, "-m", "shoal.cli"]


def links(n, pairs, weight=2.0):
    """A topology from (receiver, sender) pairs, 1-based."""
    w = np.zeros((n, n))
    for r, s in pairs:
        w[r - 1, s - 1] = weight
    return Topology.from_adjacency(w)


# two 4-vehicle paths (4 -> 3 -> 2 -> 1 and 1 -> 4 -> 2 -> 3), each stable alone with these
# gains, whose average (fast switching) is not: found by a random search over pairs
PATH_GAINS = (np.array([-0.49, -0.05]), np.array([1.6, 0.06]))
PATH_A = [(1, 2), (2, 3), (3, 4)]
PATH_B = [(2, 4), (3, 2), (4, 1)]

PAIRS = {
    "each stable, fast switching not": (PATH_GAINS, (links(4, PATH_A), links(4, PATH_B))),
    "cycle and the cycle cut": (
        (np.array([-0.25, 0.0]), np.array([1.3416, 2.7330])),
        (families.cycle(5), reduced_graph(families.cycle(5), cut=[(0, 1)]).topology),
    ),
    "star and path": (
        (np.array([-0.04, -0.4]), np.array([0.5, 0.3])),
        (families.star(4), families.path(4)),
    ),
    "two other paths, each stable, fast switching not": (
        (np.array([-0.37, -0.02]), np.array([1.41, 0.11])),
        (links(4, [(2, 4), (3, 1), (4, 3)], 1.0), links(4, [(1, 4), (2, 1), (3, 2)], 1.0)),
    ),
    "dense pair": (
        (np.array([-0.08, -0.06]), np.array([1.44, 0.06])),
        (
            links(4, [(1, 2), (1, 3), (2, 3), (2, 4), (4, 2)], 3.0),
            links(4, [(2, 1), (3, 2), (3, 4), (4, 1)], 3.0),
        ),
    ),
    "a two-cycle and a path": (
        (np.array([-0.56, -0.02]), np.array([1.35, 0.06])),
        (links(4, [(1, 2), (2, 1), (3, 4), (4, 2)], 3.0), links(4, [(2, 3), (3, 1), (4, 3)], 3.0)),
    ),
    "paths of three": (
        (np.array([-0.693, -0.09]), np.array([1.791, 0.122])),
        (links(3, [(1, 2), (2, 3)], 1.0), links(3, [(2, 1), (3, 2)], 1.0)),
    ),
}


@pytest.mark.parametrize("seed", range(10))
def test_the_disagreement_matrix_carries_theorem_one_subsystems(seed):
    # eig(M_sigma) is the union over L's non-zero eigenvalues of eig(A - lambda B2 K2)
    rng = np.random.default_rng(seed)
    topology = families.random(int(rng.integers(3, 9)), 2.0, (0.5, 2.0), seed=seed)
    K1, K2 = np.array([-rng.uniform(0.1, 1), -rng.uniform(0, 1)]), rng.uniform(0.1, 2, 2)
    m = disagreement_matrix(K1, K2, topology)
    roots = list(np.linalg.eigvals(m))
    subsystems = subsystem_matrices(K1, K2, topology.nonzero_eigenvalues())
    expected = np.concatenate([np.linalg.eigvals(s) for s in subsystems])
    assert len(roots) == expected.size
    for z in expected:  # each expected root matched to its nearest, once
        k = int(np.argmin(np.abs(np.array(roots) - z)))
        assert abs(roots.pop(k) - z) < 1e-7 * max(1.0, abs(z))


_CERTIFICATES: dict = {}


def certified(name):
    """The pair's certificate, computed once for the module (2-4 s each)."""
    if name not in _CERTIFICATES:
        (K1, K2), graphs = PAIRS[name]
        _CERTIFICATES[name] = certify_switching(K1, K2, list(graphs))
    return _CERTIFICATES[name]


@pytest.mark.parametrize("name", list(PAIRS))
def test_above_the_proven_dwell_every_searched_sequence_converges(name):
    (K1, K2), graphs = PAIRS[name]
    cert = certified(name)
    assert all(cert.each_stable)
    ms = [disagreement_matrix(K1, K2, g) for g in graphs]
    assert cert.dwell_time is not None
    if cert.common_lyapunov:  # any switching: the fastest the search tries converges
        assert cert.dwell_time == 0.0 and cert.common_decay > 0
        assert worst_switching(ms, 1e-3).growth < 0
        return
    for factor in (1.0 + 1e-6, 1.5, 3.0):
        assert worst_switching(ms, factor * cert.dwell_time).growth < 0
    first = first_divergence(ms, cert.dwell_time)
    if first is not None:
        assert first.dwell < cert.dwell_time and first.growth > 0


def test_a_pair_each_stable_whose_fast_switching_diverges():
    (K1, K2), graphs = PAIRS["each stable, fast switching not"]
    ms = [disagreement_matrix(K1, K2, g) for g in graphs]
    assert max(np.linalg.eigvals(m).real.max() for m in ms) < 0
    average = 0.5 * (ms[0] + ms[1])  # what switching much faster than the dynamics feels
    assert np.linalg.eigvals(average).real.max() > 0.3
    assert worst_switching(ms, 0.5).growth > 0.2
    cert = certified("each stable, fast switching not")
    assert not cert.common_lyapunov  # none can exist: the average is unstable
    first = first_divergence(ms, cert.dwell_time)
    assert first is not None
    # measured: proven 98.1 s, the search's first divergence at 94.6 s (1.04x below)
    assert 1.0 < cert.dwell_time / first.dwell < 1.5


def _periodic(sequence, holds, periods, topologies):
    """The sequence as link cuts and restores on the union graph (every pair disjoint)."""
    live = [set(zip(*[t.edges[1], t.edges[0]], strict=True)) for t in topologies]
    union = set().union(*live)
    events, t, current = [], 0.0, sequence[0]
    order = [(g, h) for _ in range(periods) for g, h in zip(sequence, holds, strict=True)]
    for (g, h), (g_next, _) in zip(order, [*order[1:], order[0]], strict=True):
        t += h
        if g_next != current and t < periods * sum(holds) - 1e-9:
            events += [
                FleetEvent(t, "cut", link=(int(a), int(b)))
                for a, b in sorted(live[g] - live[g_next])
            ]
            events += [
                FleetEvent(t, "restore", link=(int(a), int(b)))
                for a, b in sorted(live[g_next] - live[g])
            ]
            current = g_next
    start_cut = tuple(sorted((int(a), int(b)) for a, b in union - live[sequence[0]]))
    return FleetEvents(tuple(events), start_cut), union


@pytest.mark.parametrize("dwell_share", [0.05, 1.0])
def test_the_engine_confirms_the_monodromy_of_the_worst_sequence(dwell_share):
    # the worst periodic sequence at a dwell, flown by the engine over the union graph with
    # links switched by the edge schedule: the disagreement after each period equals the
    # monodromy applied to it (RK4 at dt = 0.01 against expm, 1e-6 relative)
    (K1, K2), graphs = PAIRS["each stable, fast switching not"]
    ms = [disagreement_matrix(K1, K2, g) for g in graphs]
    dwell = dwell_share * certified("each stable, fast switching not").dwell_time
    worst = worst_switching(ms, round(dwell, 2))
    periods = 3 if dwell_share < 1 else 1
    events, union = _periodic(worst.sequence, worst.holds, periods, graphs)
    w = np.zeros((4, 4))
    for s, r in union:
        w[r, s] = 2.0
    topology = Topology.from_adjacency(w)
    rng = np.random.default_rng(5)
    p0, v0 = rng.uniform(-1, 1, (4, 2)), rng.uniform(-1, 1, (4, 2))
    formation = shoal.formation_from_expressions(4, ["0", "0"])
    period = sum(worst.holds)
    result = run(
        shoal.sim.Fleet(topology, K1, K2, p0, v0),
        formation,
        duration=periods * period,
        dt=0.01,
        output_dt=period,
        events=events,
    )
    q, _ = np.linalg.qr(np.column_stack([np.ones(4), np.eye(4)[:, :3]]))
    basis = q[:, 1:]

    def xi(p, v):  # (Q^T (x) I2) theta per axis: rows ordered (mode, [x, v]), as M's
        return np.stack([basis.T @ p, basis.T @ v], axis=1).reshape(3 * 2, 2)

    monodromy = np.eye(6)
    for g, h in zip(worst.sequence, worst.holds, strict=True):
        monodromy = sla.expm(ms[g] * h) @ monodromy
    state = xi(p0, v0)
    for k in range(1, periods + 1):
        state = monodromy @ state
        got = xi(result.position[k], result.velocity[k])
        assert np.abs(got - state).max() <= 1e-6 * max(1.0, np.abs(state).max())
    growth = np.log(np.abs(np.linalg.eigvals(monodromy)).max()) / period
    assert growth == pytest.approx(worst.growth, rel=1e-9)


SCENARIO = """name = "switching-pair"
[topology]
kind = "edges"
agents = 4
edges = [[2, 1, 2.0], [3, 2, 2.0], [4, 3, 2.0], [4, 2, 2.0], [2, 3, 2.0], [1, 4, 2.0]]
[formation]
parameters = { r = 5.0 }
position = ["r*cos(2*pi*(i-1)/N)", "r*sin(2*pi*(i-1)/N)"]
[gains]
K1 = [-0.49, -0.05]
K2 = [1.6, 0.06]
[initial]
random = { seed = 1 }
[simulation]
duration = 400.0
output_dt = 0.5
[switching]
graphs = [[[2, 1], [3, 2], [4, 3]], [[4, 2], [2, 3], [1, 4]]]
"""


@pytest.mark.parametrize(("dwell", "code", "says"), [(100.0, 0, None), (5.0, 1, "diverges")])
def test_design_of_a_switching_scenario(tmp_path, dwell, code, says):
    path = tmp_path / "switching.toml"
    path.write_text(SCENARIO + f"dwell_time = {dwell}\n")
    proc = subprocess.run([*SHOAL, "design", path], capture_output=True, text=True, timeout=300)
    assert proc.returncode == code, proc.stderr
    if says:
        assert f"switching every {dwell:g} s {says}" in proc.stderr


def test_a_switching_run_holds_each_graph_for_the_dwell():
    sc = parse_scenario(SCENARIO + "dwell_time = 100.0\n")
    assert [len(g) for g in sc.switching.graphs] == [3, 3]
    pieces = sc.events.pieces()
    assert [p.start for p in pieces] == [0.0, 100.0, 200.0, 300.0]
    cut_first = {(3, 1), (1, 2), (0, 3)}  # graph 2's links, 0-based (sender, receiver)
    assert set(pieces[0].cut) == cut_first and set(pieces[2].cut) == cut_first


@pytest.mark.parametrize(
    ("extra", "where"),
    [
        ("graphs = [[[1, 3]], [[2, 1]]]\ndwell_time = 1.0\n", "switching.graphs[0][0]"),
        ("graphs = [[[2, 1]]]\ndwell_time = 1.0\n", "switching.graphs"),
        ("graphs = [[[2, 1]], [[3, 2]]]\ndwell_time = 0.0\n", "switching.dwell_time"),
    ],
)
def test_bad_switching_tables_name_the_key(extra, where):
    text = SCENARIO.replace(
        "[switching]\ngraphs = [[[2, 1], [3, 2], [4, 3]], [[4, 2], [2, 3], [1, 4]]]\n",
        "[switching]\n" + extra,
    )
    with pytest.raises(shoal.ScenarioError) as info:
        parse_scenario(text)
    assert str(info.value).startswith(where)


def test_events_and_switching_are_not_combined():
    with pytest.raises(shoal.ScenarioError, match="cannot be combined"):
        parse_scenario(SCENARIO + "dwell_time = 100.0\n[[events]]\ntime = 5.0\nlose = 2\n")
