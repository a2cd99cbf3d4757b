"""The kinematic unicycle: its tracker against an independent integration, its limits, its
capability demands and its scenario table."""

import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import shoal
from shoal.formation.shapes import rotating_polygon
from shoal.sim import Fleet, run
from shoal.vehicles.unicycle import Unicycle

RADIUS, OMEGA = 10.0, 0.1


def on_formation(formation):
    f = formation.evaluate(np.array([0.0]))
    return f.position[0], f.velocity[0]


def test_the_tracker_flies_what_its_equations_say():
    # every reference starts on the formation, so the protocol only feeds it forward and
    # each reference is the rotating polygon itself; each unicycle then tracks its circle.
    # The route here: the tracker's equations, written out, integrated by DOP853 against
    # the analytic circle (the engine's RK4 at dt = 0.01 is accurate to ~1e-9 m).
    n = 3
    form = rotating_polygon(n, RADIUS, OMEGA)
    position, velocity = on_formation(form)
    start = position + np.array([[1.5, -1.0], [0.0, 2.0], [-1.0, 0.5]])  # the hulls lag
    vehicle = Unicycle(max_speed=3.0, max_turn_rate=0.6, position_gain=0.4, heading_gain=1.2)
    topo = shoal.graph.cycle(n)
    k1, k2 = np.array([-1.0, -1.5]), np.array([0.5, 1.0])

    class Offset(Unicycle):
        def initial_state(self, p, v):
            state = super().initial_state(p, v)
            return (state[0], state[1], start.copy(), np.array([[0.3], [2.0], [-2.5]]))

    offset = Offset(3.0, 0.6, 0.0, 0.4, 1.2)
    r = run(
        Fleet(topo, k1, k2, position, velocity, vehicle=offset),
        form,
        duration=40.0,
        dt=0.01,
        output_dt=0.5,
    )

    def reference(t):
        f = form.evaluate(np.array([t]))
        return f.position[0], f.velocity[0], f.acceleration[0]

    def rates(t, y):
        p, psi = y[: 2 * n].reshape(n, 2), y[2 * n :]
        p_ref, v_ref, a_ref = reference(t)
        desired = v_ref + 0.4 * (p_ref - p)
        u = np.clip(desired[:, 0] * np.cos(psi) + desired[:, 1] * np.sin(psi), 0.0, 3.0)
        omega_ref = (v_ref[:, 0] * a_ref[:, 1] - v_ref[:, 1] * a_ref[:, 0]) / (v_ref**2).sum(1)
        error = np.angle(np.exp(1j * (np.arctan2(desired[:, 1], desired[:, 0]) - psi)))
        turn = np.clip(omega_ref + 1.2 * error, -0.6, 0.6)
        return np.concatenate([(u[:, None] * np.c_[np.cos(psi), np.sin(psi)]).ravel(), turn])

    y0 = np.concatenate([start.ravel(), [0.3, 2.0, -2.5]])
    exact = solve_ivp(rates, (0.0, 40.0), y0, t_eval=r.times, rtol=1e-11, atol=1e-11)
    flown = exact.y[: 2 * n].T.reshape(-1, n, 2)
    # the clip of the turn rate is met early (the headings start far off): RK4 across its
    # kinks is first order there; measured 8.4e-7 m at dt = 0.01
    assert np.abs(r.position - flown).max() < 1e-5
    # and the hulls do catch their references (measured 1.4e-7 m after 40 s)
    assert np.abs(r.position[-1] - r.extra["reference_position"][1][-1]).max() < 1e-3
    assert vehicle.describe().startswith("unicycle")


def test_the_inputs_stay_within_their_limits():
    sc = shoal.load_scenario("paper-sim1")
    cert = shoal.design(sc)
    vehicle = Unicycle(max_speed=1.2, max_turn_rate=0.3, min_speed=0.2)
    r = run(
        Fleet(
            sc.topology, cert.K1, cert.K2, sc.initial_position, sc.initial_velocity, vehicle=vehicle
        ),
        sc.formation,
        duration=60.0,
        dt=0.01,
        output_dt=0.1,
    )
    inputs = r.extra["inputs"][1]
    assert inputs[..., 0].max() <= 1.2 + 1e-12 and inputs[..., 0].min() >= 0.2 - 1e-12
    assert np.abs(inputs[..., 1]).max() <= 0.3 + 1e-12
    # the limits bite on this fleet (its ideal path asks for 1.9 m/s at the start)
    assert r.extra["saturated"][1].any()
    speed = np.linalg.norm(np.diff(r.position, axis=0), axis=-1) / 0.1
    assert speed.max() <= 1.2 * (1 + 1e-3)  # the hulls' own motion obeys the speed limit


def test_the_capability_check_reads_the_ideal_path():
    sc = shoal.load_scenario("paper-sim1")
    ideal = shoal.design(sc)
    fast = shoal.design(replace(sc, vehicle=Unicycle(max_speed=10.0, max_turn_rate=20.0)))
    slow = shoal.design(replace(sc, vehicle=Unicycle(max_speed=0.5, max_turn_rate=20.0)))
    assert fast.capability.ok and not slow.capability.ok
    speed = fast.capability.demand("speed")
    assert speed.limit == 10.0 and not slow.capability.demand("speed").ok
    # the demand is the ideal fleet's own speed in the window: recomputed from a run
    r = run(
        Fleet(sc.topology, ideal.K1, ideal.K2, sc.initial_position, sc.initial_velocity),
        sc.formation,
        duration=sc.simulation.duration,
        dt=sc.simulation.dt,
        output_dt=sc.simulation.output_dt,
    )
    late = r.times >= fast.capability.window_start
    v, a = r.velocity[late], r.control[late]
    assert speed.peak.max() == pytest.approx(np.linalg.norm(v, axis=-1).max(), rel=0.02)
    cross = v[..., 0] * a[..., 1] - v[..., 1] * a[..., 0]
    turn = np.abs(cross) / (v**2).sum(axis=-1)  # measured 0.22 rad/s in the window
    assert fast.capability.demand("turn rate").peak.max() == pytest.approx(turn.max(), rel=0.02)
    # the transient asks far more (measured 15 rad/s: the ideal fleet swerves at low speed
    # in its first seconds), which a slow-turning unicycle fails
    narrow = shoal.design(replace(sc, vehicle=Unicycle(max_speed=10.0, max_turn_rate=1.0)))
    assert not narrow.capability.demand("turn rate").ok


def scenario_with(tmp_path, table):
    text = shoal.scenario.load.packaged_text("paper-sim1").replace(
        "[simulation]", "[vehicle]\n" + table + "\n\n[simulation]"
    )
    path = tmp_path / "s.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_a_scenario_flies_unicycles_through_the_cli(tmp_path):
    path = scenario_with(tmp_path, 'model = "unicycle"\nmax_speed = 3.0\nmax_turn_rate = 1.0')
    proc = subprocess.run(
        [sys.executable, "-m", "shoal.cli", "simulate", str(path), "-o", "out"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=300,
    )
    assert proc.returncode in (0, 1), proc.stderr
    result = shoal.read_result(tmp_path / "out" / "result.nc")
    assert result["heading"].attrs["role"] == "heading"
    assert np.abs(result["inputs"].values[..., 1]).max() <= 1.0 + 1e-12


@pytest.mark.parametrize(
    ("table", "key"),
    [
        ('model = "unicycle"\nmax_turn_rate = 1.0', "vehicle.max_speed"),
        ('model = "unicycle"\nmax_speed = 1.0\nmax_turn_rate = -1.0', "vehicle.max_turn_rate"),
        ('model = "unicycle"\nmax_speed = 1.0\nmin_speed = 2.0\nmax_turn_rate = 1.0', "vehicle"),
        (
            'model = "unicycle"\nmax_speed = 1.0\nmax_turn_rate = 1.0\nthrust = 2.0',
            "vehicle.thrust",
        ),
    ],
)
def test_bad_input_names_its_key(tmp_path, table, key):
    with pytest.raises(shoal.ScenarioError) as caught:
        shoal.load_scenario(scenario_with(tmp_path, table))
    assert str(caught.value).startswith(key), str(caught.value)
