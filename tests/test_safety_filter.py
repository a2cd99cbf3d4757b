"""The safety filter's parts against independent routes: the QP against quadprog, the
fallback against scipy's LP, the neighbour lists against brute force, the compiled stage
against the numpy path, and pairs on their barrier against the 1-D prediction."""

import numpy as np
import pytest
import quadprog
from scipy.integrate import solve_ivp
from scipy.optimize import linprog

from shoal.certify.barrier import pair_closing_rhs
from shoal.formation.building import formation_from_expressions
from shoal.graph.families import complete, cycle
from shoal.output.safety_summary import closest_per_time
from shoal.sim import Fleet, run
from shoal.sim.safety import Safety
from shoal.sim.safety_agent import INFEASIBLE, MOVED, OVERFLOW, TOOK_OVER
from shoal.sim.safety_filter import filter_commands
from shoal.sim.safety_neighbours import build_lists
from shoal.sim.safety_qp import best_braking, solve_qp

BOX = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])


def random_rows(rng, limit, count):
    rows = np.zeros((4 + count, 3))
    rows[:4, :2] = BOX
    rows[:4, 2] = limit
    angle = rng.uniform(0, 2 * np.pi, count)
    rows[4:, 0], rows[4:, 1] = np.cos(angle), np.sin(angle)
    rows[4:, 2] = rng.normal(0, limit, count)
    return rows


def test_qp_equals_quadprog_on_thousands_of_random_problems():
    # the exact enumeration against a dual active-set library solver: 1e-9 is far above both
    # solvers' rounding (measured 2e-14) and far below any wrong active set (O(limit))
    rng = np.random.default_rng(23)
    solved = infeasible = 0
    for _ in range(4000):
        limit = rng.uniform(0.2, 2.0)
        rows = random_rows(rng, limit, int(rng.integers(0, 8)))
        u0 = rng.normal(0, 2 * limit, 2)
        out = np.zeros(2)
        status = solve_qp(rows, rows.shape[0], u0[0], u0[1], out)
        try:
            oracle = quadprog.solve_qp(np.eye(2), u0, -rows[:, :2].T, -rows[:, 2])[0]
        except ValueError:
            oracle = None
        if status == 2:
            infeasible += 1
            assert oracle is None or (rows[:, :2] @ oracle - rows[:, 2]).max() > 1e-9
            continue
        solved += 1
        assert oracle is not None
        np.testing.assert_allclose(out, oracle, atol=1e-9)
        assert (status == 0) == bool(np.all(rows[:, :2] @ u0 <= rows[:, 2] + 1e-12))
    assert solved > 1000 and infeasible > 1000  # both branches were exercised


def test_fallback_maximises_the_worst_slack_like_the_lp():
    # max t s.t. b_k - a_k.u >= t over the box: scipy's HiGHS as the oracle
    rng = np.random.default_rng(5)
    for _ in range(300):
        limit = rng.uniform(0.2, 2.0)
        rows = random_rows(rng, limit, int(rng.integers(2, 7)))
        centre = rng.normal(0, limit, 2)
        out = np.zeros(2)
        got = best_braking(rows, 4, rows.shape[0], centre[0], centre[1], limit, out)
        pair = rows[4:]
        lp = linprog(
            [0.0, 0.0, -1.0],
            A_ub=np.column_stack([pair[:, :2], np.ones(len(pair))]),
            b_ub=pair[:, 2],
            bounds=[
                (centre[0] - limit, centre[0] + limit),
                (centre[1] - limit, centre[1] + limit),
                (None, None),
            ],
        )
        assert lp.status == 0
        assert got == pytest.approx(-lp.fun, abs=1e-9)
        assert np.all(np.abs(out - centre) <= limit * (1 + 1e-9))
        assert (pair[:, 2] - pair[:, :2] @ out).min() == pytest.approx(got, abs=1e-12)


@pytest.mark.parametrize("spread", [3.0, 1e4])
def test_neighbour_lists_equal_brute_force(spread):
    # a packed fleet and one spread so thin that the grid's cells must grow
    rng = np.random.default_rng(1)
    position = rng.uniform(-spread, spread, (2, 300, 2))
    position[1, 7] = np.nan  # a diverged agent is nobody's neighbour
    reference = np.empty_like(position)
    start, items = build_lists(position, 1.5, reference)
    for b in range(2):
        d = np.linalg.norm(position[b][:, None] - position[b][None], axis=-1)
        for i in range(300):
            want = set(np.flatnonzero(d[i] <= 1.5)) - {i}
            assert set(items[start[b, i] : start[b, i + 1]]) == want


def one_d_prediction(d0, closing, distance, braking, gain, duration):
    """d(t) of a pair on a line under zero nominal commands and the barrier, by solve_ivp."""

    def rhs(t, y):
        return [y[1], max(pair_closing_rhs(y[0], y[1], distance, braking, gain), 0.0)]

    return solve_ivp(rhs, (0, duration), [d0, -closing], rtol=1e-12, atol=1e-12, dense_output=True)


@pytest.mark.parametrize("fraction", [0.9, 0.99, 0.999, 1.0])
@pytest.mark.parametrize("geometry", ["head-on", "crossing"])
def test_pair_at_the_largest_closing_speed_follows_the_barrier(fraction, geometry):
    # coasting vehicles (zero gains) closing at a fraction of sqrt(2 braking (d0 - D)), the
    # largest speed from which the pair can still stop: the filtered run's distance is the
    # 1-D barrier ODE's (RK4 at dt = 1 ms against solve_ivp at 1e-12: 1e-7), and never below D
    distance, limit, gain, d0 = 1.0, 0.5, 1.0, 6.0
    closing = fraction * np.sqrt(2 * 2 * limit * (d0 - distance))
    if geometry == "head-on":
        p = np.array([[-d0 / 2, 0.0], [d0 / 2, 0.0]])
        v = np.array([[closing / 2, 0.0], [-closing / 2, 0.0]])
    else:  # at right angles, each d0 / sqrt(2) from the crossing point
        c = d0 / np.sqrt(2)
        p = np.array([[-c, 0.0], [0.0, -c]])
        v = np.array([[closing / np.sqrt(2), 0.0], [0.0, closing / np.sqrt(2)]])
    fleet = Fleet(complete(2), np.zeros(2), np.zeros(2), p, v)
    form = formation_from_expressions(2, ["0", "0"])
    r = run(
        fleet,
        form,
        duration=12.0,
        dt=0.001,
        output_dt=0.01,
        safety=Safety(distance, limit, 40.0, gain),
    )
    d = np.linalg.norm(r.position[:, 0] - r.position[:, 1], axis=-1)
    predicted = one_d_prediction(d0, closing, distance, 2 * limit, gain, 12.0).sol(r.times)[0]
    if fraction < 1.0:
        np.testing.assert_allclose(d, predicted, atol=1e-7)
    else:
        # h(0) = 0: the pair brakes to a stop exactly at D, where d'' = braking d' / sqrt(...)
        # is singular; RK4 follows it to 0.01 m of D, and stops within 2 mm of it, outside
        far = predicted > distance + 0.01
        np.testing.assert_allclose(d[far], predicted[far], atol=1e-6)
        assert d.min() <= distance + 2e-3
    assert d.min() >= distance * (1 - 1e-9)
    if fraction < 1.0:  # at h = 0 each vehicle must brake exactly at its limit: by rounding,
        assert r.safety_counts.tolist() == [0, 0, 0]  # a hair past its box


def test_a_filter_that_never_acts_changes_nothing_to_the_bit():
    # a filter returns the nominal command itself when it keeps every row: a fleet far apart
    rng = np.random.default_rng(3)
    p = rng.uniform(-1, 1, (6, 2)) + 100.0 * np.arange(6)[:, None]
    fleet = Fleet(cycle(6), np.array([-1.0, -2.0]), np.array([0.5, 1.0]), p, np.zeros((6, 2)))
    form = formation_from_expressions(6, ["100*(i-1)", "0"])
    plain = run(fleet, form, duration=5.0, dt=0.01, output_dt=0.1)
    safe = run(fleet, form, duration=5.0, dt=0.01, output_dt=0.1, safety=Safety(1.0, 1.0, 5.0))
    assert np.array_equal(plain.position, safe.position)
    assert np.array_equal(plain.control, safe.control)
    assert not safe.extra["safety_active"][1].any()


def test_compiled_stage_agrees_with_the_numpy_path(monkeypatch):
    # the compiled loop reads positions as errors plus formation (rounding differs): the two
    # paths agree to 1e-9 m on a packed fleet whose filter acts
    from shoal.sim import rk4

    rng = np.random.default_rng(11)
    n = 12
    p = rng.uniform(-2, 2, (n, 2))
    v = rng.normal(0, 0.5, (n, 2))
    fleet = Fleet(cycle(n), np.array([-0.5, -1.0]), np.array([1.0, 1.5]), p, v)
    form = formation_from_expressions(n, ["4*cos(2*pi*(i-1)/N)", "4*sin(2*pi*(i-1)/N)"])
    safety = Safety(0.5, 1.0, 4.0)
    compiled = run(fleet, form, duration=8.0, dt=0.01, output_dt=0.1, safety=safety)
    monkeypatch.setattr(rk4, "fast_paths", lambda loop, n_axes: None)
    numpy_path = run(fleet, form, duration=8.0, dt=0.01, output_dt=0.1, safety=safety)
    assert compiled.extra["safety_active"][1].any()
    np.testing.assert_allclose(compiled.position, numpy_path.position, atol=1e-9)
    assert compiled.safety_counts.tolist() == numpy_path.safety_counts.tolist()


def test_filtered_command_keeps_every_sensed_pair_row():
    # at random packed states, the filtered command keeps each pair's decentralised row
    from shoal.certify.barrier import pair_row

    rng = np.random.default_rng(8)
    s = Safety(0.6, 1.0, 3.0)
    checked = 0
    for _ in range(50):
        p = rng.uniform(-2, 2, (1, 10, 2))
        v = rng.normal(0, 1.0, (1, 10, 2))
        u0 = rng.normal(0, 1.0, (1, 10, 2))
        accel = rng.normal(0, 0.3, (1, 10, 2))  # the formation's accelerations
        u, status = filter_commands(p, v, accel, u0, s.settings())
        checked += int(np.sum((status & (INFEASIBLE | OVERFLOW | TOOK_OVER)) == 0))
        for i in range(10):
            if status[0, i] & (INFEASIBLE | OVERFLOW | TOOK_OVER):
                continue  # the fallback and the takeover are checked on their own
            for j in range(10):
                dp = p[0, i] - p[0, j]
                if i == j or np.hypot(*dp) > s.sensing_range:
                    continue
                dv = v[0, i] - v[0, j]
                ai, aj = accel[0, i], accel[0, j]
                ax, ay, c = pair_row(*dp, *dv, *ai, *aj, s.distance, s.braking, s.gain, 0.5, 1.0)
                assert ax * u[0, i, 0] + ay * u[0, i, 1] <= c + 1e-9 * (1 + abs(c))
            moved = not np.array_equal(u[0, i], u0[0, i])
            assert moved == bool(status[0, i] & MOVED)
    assert checked > 40  # measured 68 of 500: random states squeeze most vehicles


#: Of the 30 packed starts, at least this many have no uncovered pair.
COVERED_RUNS = 15  # measured 17


def packed_run(seed, sensing_range=30.0):
    """A seeded packed start (8-20 vehicles in 5 m x 5 m, random velocities and digraph)."""
    from shoal.graph.families import random as random_digraph

    rng = np.random.default_rng(seed)
    n = int(rng.integers(8, 21))
    topology = random_digraph(n, 2.0, seed=seed)
    p = rng.uniform(-2.5, 2.5, (n, 2))
    v = rng.normal(0, 0.5, (n, 2))
    radius = 1.2 * n / np.pi  # neighbours on the circle about 2.4 m apart
    form = formation_from_expressions(
        n, [f"{radius}*cos(2*pi*(i-1)/N) + 0.2*t", f"{radius}*sin(2*pi*(i-1)/N)"]
    )
    fleet = Fleet(topology, np.array([-0.2, -0.6]), np.array([0.8, 1.2]), p, v)
    safety = Safety(0.4, 1.0, sensing_range)
    return run(fleet, form, duration=30.0, dt=0.01, output_dt=0.05, safety=safety), form


def test_random_packed_starts_never_violate_where_every_pair_is_covered():
    # from the first time every pair is in the safe set (d >= D, h >= 0), no pair comes
    # closer than D (1e-6 of D: RK4's error) in every run where no pair of two squeezed
    # vehicles went uncovered; a 30 m range covers the braking distance at the 5 m/s the
    # transients reach
    from shoal.output.safety_summary import in_safe_set

    covered = 0
    for seed in range(30):
        r, _ = packed_run(seed)
        least, _ = closest_per_time(r.position)
        safe = np.flatnonzero(in_safe_set(r.position, r.velocity, 0.4, 2.0))
        assert safe.size, seed
        if r.safety_counts[2] == 0:
            covered += 1
            assert least[safe[0] :].min() >= 0.4 * (1 - 1e-6), seed
    assert covered >= COVERED_RUNS


def test_a_short_sensing_range_breaks_the_speed_assumption():
    # the same starts with a 3 m range: the implied speed bound 0.5 sqrt(2 2a (R - D)) =
    # 1.6 m/s is passed by the transients, and pairs beyond range leave the safe set
    from shoal.output.safety_summary import in_safe_set

    r, _ = packed_run(6, sensing_range=3.0)
    assert np.linalg.norm(r.velocity, axis=-1).max() > 0.5 * np.sqrt(4 * (3.0 - 0.4))
    safe = in_safe_set(r.position, r.velocity, 0.4, 2.0)
    first = np.flatnonzero(safe)[0]
    assert not safe[first:].all()


def test_the_parallel_loop_filters_to_the_bit_of_the_serial_one(monkeypatch):
    # each vehicle's QP is its own: spread over numba's threads the run is the same to the bit
    from conftest import count_parallel_calls
    from shoal.vehicles import double_integrator

    rng = np.random.default_rng(2)
    n = 400
    side = 20
    grid = np.stack([np.arange(n) % side, np.arange(n) // side], axis=1).astype(float)
    p = grid + rng.normal(0, 0.2, grid.shape)
    v = rng.normal(0, 0.2, grid.shape)
    form = formation_from_expressions(
        n, ["gx + 0.5*t", "gy"], parameters={"gx": grid[:, 0].tolist(), "gy": grid[:, 1].tolist()}
    )
    fleet = Fleet(cycle(n), np.array([-2.0, -1.2]), np.array([0.5, 1.0]), p, v)
    kwargs = {"duration": 2.0, "dt": 0.01, "output_dt": 0.1, "safety": Safety(0.5, 1.0, 1.5)}
    serial = run(fleet, form, **kwargs)  # 400 vehicles: below the parallel loop's size
    monkeypatch.setattr(double_integrator, "PARALLEL_MIN_VALUES", 0)
    calls = count_parallel_calls(monkeypatch)
    parallel = run(fleet, form, **kwargs)
    assert calls and serial.extra["safety_active"][1].any()
    assert np.array_equal(serial.position, parallel.position)
    assert serial.safety_counts.tolist() == parallel.safety_counts.tolist()


def test_the_two_shares_add_up_to_the_barrier_derivative():
    # dh/dt by central differences along the pair's motion under accelerations a_i, a_j
    # equals the two rows' slacks summed, minus gain h^3: the row formula, checked on h itself
    from shoal.certify.barrier import barrier_value, pair_row

    rng = np.random.default_rng(4)
    distance, braking, gain = 0.7, 1.6, 0.8
    for _ in range(200):
        pi, pj = rng.uniform(-3, 3, 2), rng.uniform(-3, 3, 2)
        if np.linalg.norm(pi - pj) < distance + 0.3:
            continue
        vi, vj, ai, aj, mi, mj = rng.normal(0, 1.0, (6, 2))

        def h(t, pi=pi, pj=pj, vi=vi, vj=vj, ai=ai, aj=aj):
            dp = (pi + vi * t + 0.5 * ai * t * t) - (pj + vj * t + 0.5 * aj * t * t)
            dv = (vi + ai * t) - (vj + aj * t)
            d = np.linalg.norm(dp)
            return barrier_value(d, dp @ dv / d, distance, braking)

        step = 1e-5
        rate = (h(step) - h(-step)) / (2 * step)
        row_i = pair_row(*(pi - pj), *(vi - vj), *mi, *mj, distance, braking, gain, 0.5, 1.0)
        row_j = pair_row(*(pj - pi), *(vj - vi), *mj, *mi, distance, braking, gain, 0.5, 1.0)
        slack = sum(b - (ax * a[0] + ay * a[1]) for (ax, ay, b), a in ((row_i, ai), (row_j, aj)))
        assert slack == pytest.approx(rate + gain * h(0.0) ** 3, rel=1e-6, abs=1e-6)


def test_a_squeezed_vehicles_pairs_are_taken_over_by_its_neighbours():
    # vehicle 1 between 0 and 2, both closing on it on a line: its two shares cannot both
    # hold; each neighbour then keeps the whole pair's constraint given vehicle 1's
    # command, and every pair's barrier rate holds
    from shoal.certify.barrier import pair_row
    from shoal.sim.safety_agent import UNCOVERED

    s = Safety(1.0, 1.0, 10.0, gain=1.0)
    rng = np.random.default_rng(9)
    covered = 0
    for _ in range(200):
        gap = rng.uniform(1.9, 2.1, 2)
        p = np.array([[[-gap[0], 0.0], [0.0, 0.0], [gap[1], 0.0]]])
        p[0, :, 1] += rng.normal(0, 0.05, 3)
        # at 0.6-0.66 of the largest closing speed each share asks vehicle 1 for about 0.4
        # m/s^2 away from its neighbour: both at once are infeasible; a neighbour alone can
        # keep the pair's whole constraint within its own box (0.8 of its limit)
        speed = rng.uniform(0.6, 0.66, 2) * np.sqrt(2 * s.braking * (gap - s.distance))
        v = np.array([[[speed[0], 0.0], [0.0, 0.0], [-speed[1], 0.0]]])
        u0 = rng.normal(0, 0.02, (1, 3, 2))
        u, status = filter_commands(p, v, np.zeros_like(p), u0, s.settings())
        if not status[0, 1] & INFEASIBLE:
            continue
        assert status[0, 0] & TOOK_OVER and status[0, 2] & TOOK_OVER
        assert not (status & UNCOVERED).any()
        covered += 1
        for j in (0, 2):
            ax, ay, c = pair_row(
                *(p[0, j] - p[0, 1]),
                *(v[0, j] - v[0, 1]),
                0,
                0,
                0,
                0,
                s.distance,
                s.braking,
                s.gain,
                1.0,
                1.0,
            )
            # the pair's constraint -n.(a_j - a_1) <= c with n from 1 to j: a row on a_j
            assert ax * (u[0, j, 0] - u[0, 1, 0]) + ay * (u[0, j, 1] - u[0, 1, 1]) <= c + 1e-9 * (
                1 + abs(c)
            )
    assert covered > 50
