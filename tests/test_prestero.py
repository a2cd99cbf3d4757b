"""shoal's REMUS 100 against Prestero's planar equations written here independently (issue 13).

Prestero (2001) writes the horizontal-plane motion of the REMUS 100 with combined
coefficients: Y_ur, N_uv and N_ur already hold the added-mass Coriolis and Munk terms, and
the surge equation carries X_vr = -Y_vdot and X_rr = -Y_rdot. shoal writes the same vehicle
as M nu' + (C_RB + C_A) nu + D nu = tau, with only the lift parts in D. The two must give the
same motion; the model that counts the added-mass terms twice (C_A on top of the combined
coefficients) must not.
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from shoal.vehicles.auv_equations import coriolis_damping, pack_model
from shoal.vehicles.hulls import PRESTERO_REMUS100, Hull, hull

P = PRESTERO_REMUS100


def prestero_rates(nu, tau):
    """u', v', r' of Prestero's planar equations (x_g = y_g = 0), solved for the rates.

    m (u' - v r) = X_u|u| u|u| + X_udot u' + X_vr v r + X_rr r^2 + X
    m (v' + u r) = Y_v|v| v|v| + Y_r|r| r|r| + Y_vdot v' + Y_rdot r' + Y_ur u r + Y_uv u v + Y
    Izz r'       = N_v|v| v|v| + N_r|r| r|r| + N_vdot v' + N_rdot r' + N_ur u r + N_uv u v + N
    """
    u, v, r = nu
    x_vr, x_rr = -P["Y_vdot"], -P["Y_rdot"]
    m = P["m"]
    lhs = np.array(
        [
            [m - P["X_udot"], 0.0, 0.0],
            [0.0, m - P["Y_vdot"], -P["Y_rdot"]],
            [0.0, -P["N_vdot"], P["Izz"] - P["N_rdot"]],
        ]
    )
    rhs = np.array(
        [
            m * v * r + P["X_uu"] * u * abs(u) + x_vr * v * r + x_rr * r * r + tau[0],
            -m * u * r
            + P["Y_vv"] * v * abs(v)
            + P["Y_rr"] * r * abs(r)
            + P["Y_ur"] * u * r
            + P["Y_uv"] * u * v
            + tau[1],
            P["N_vv"] * v * abs(v)
            + P["N_rr"] * r * abs(r)
            + P["N_ur"] * u * r
            + P["N_uv"] * u * v
            + tau[2],
        ]
    )
    return np.linalg.solve(lhs, rhs)


def shoal_rates(model, mass, nu, tau):
    """u', v', r' of shoal's plant: M^-1 (tau - C(nu) nu - D(nu) nu), its compiled kernel."""
    return np.linalg.solve(mass, np.asarray(tau) - np.array(coriolis_damping(model, *nu)))


def inputs(t):
    """Surge force, sway force and yaw moment: a run up, then sway and yaw excitation."""
    return (
        25.0 * min(t / 5.0, 1.0),
        3.0 * math.sin(0.35 * t),
        0.25 * math.sin(0.21 * t) + 0.1 * math.cos(0.5 * t),
    )


def trajectory(rates, duration=40.0, start=(0.0, 0.0, 0.0)):
    def f(t, y):
        psi, nu = y[2], y[3:]
        c, s = math.cos(psi), math.sin(psi)
        return [c * nu[0] - s * nu[1], s * nu[0] + c * nu[1], nu[2], *rates(nu, inputs(t))]

    times = np.linspace(0.0, duration, 401)
    sol = solve_ivp(
        f,
        (0.0, duration),
        [0.0, 0.0, 0.0, *start],
        method="DOP853",
        rtol=1e-12,
        atol=1e-12,
        t_eval=times,
    )
    assert sol.success
    return sol.y.T


def test_shoal_remus100_moves_as_prestero_s_equations():
    remus = hull("remus100")
    model, mass = pack_model(remus), remus.mass_matrix
    ours = trajectory(lambda nu, tau: shoal_rates(model, mass, nu, tau))
    theirs = trajectory(prestero_rates)
    # it runs up to 2 m/s and, directionally unstable in open loop (Y_v N_r < N_v Y_r for
    # these coefficients), settles into a tight turn: every term of the model is exercised
    assert np.abs(ours[:, 3]).max() > 1.5 and np.abs(ours[:, 4]).max() > 0.3
    assert np.abs(ours[:, 5]).max() > 1.0 and np.hypot(ours[:, 0], ours[:, 1]).max() > 5.0
    assert np.abs(ours[:, :2] - theirs[:, :2]).max() <= 1e-6  # metres
    assert np.abs(ours[:, 2] - theirs[:, 2]).max() <= 1e-8  # heading, rad
    # backwards too: the lift terms turn round with the signed surge speed
    back = trajectory(lambda nu, tau: shoal_rates(model, mass, nu, -np.asarray(tau)), 20.0)
    back_theirs = trajectory(lambda nu, tau: prestero_rates(nu, -np.asarray(tau)), 20.0)
    assert np.abs(back[:, :2] - back_theirs[:, :2]).max() <= 1e-6


def test_counting_the_added_mass_terms_twice_would_be_caught():
    # the model shoal had before: C_A on top of Prestero's combined coefficients, the lift
    # frozen at u0 = 1.5 m/s (the Munk moment then counts twice: -58.6 u v, not -24.0)
    remus = hull("remus100")
    u0 = 1.5
    doubled = Hull(
        "doubled",
        remus.rigid_mass,
        remus.added_mass,
        {
            "d11": {"cu": 1.62},
            "d22": {"c0": -P["Y_uv"] * u0, "cv": -P["Y_vv"]},
            "d23": {"c0": -P["Y_ur"] * u0, "cr": -P["Y_rr"]},
            "d32": {"c0": -P["N_uv"] * u0, "cv": -P["N_vv"]},
            "d33": {"c0": -P["N_ur"] * u0, "cr": -P["N_rr"]},
        },
        remus.limits,
    )
    model, mass = pack_model(doubled), doubled.mass_matrix
    wrong = trajectory(lambda nu, tau: shoal_rates(model, mass, nu, tau))
    theirs = trajectory(prestero_rates)
    assert np.abs(wrong[:, :2] - theirs[:, :2]).max() > 1.0  # metres apart in 40 s

    # the yaw moment's u v coefficient at 1.5 m/s, read off each model
    def yaw_uv(m):
        return -(
            coriolis_damping(m, u0, 0.1, 0.0)[2]
            - coriolis_damping(m, u0, 0.0, 0.0)[2]
            - P["N_vv"] * -0.01
        ) / (u0 * 0.1)

    assert yaw_uv(pack_model(remus)) == pytest.approx(P["N_uv"], rel=1e-12)
    assert yaw_uv(model) == pytest.approx(-58.57, abs=0.01)


def test_the_cross_flow_coefficients_are_within_prestero_s_cross_flow_integral():
    # Prestero's cross-flow drag: Y_v|v| = -1/2 rho c_dc int 2R(x) dx - (fins), and
    # N_r|r| = -1/2 rho c_dc int 2R(x) x^2 |x| dx - (fins). A cylinder of the hull's full
    # diameter over its whole length bounds both integrals from above (the nose and tail
    # taper only reduce R): the values ten times larger found in some copies cannot be
    # these terms.
    rho, c_dc, c_df = 1030.0, 1.1, 0.56
    diameter, x_tail, x_nose = 0.191, -0.721, 0.611  # hull length 1.33 m about the CB
    s_fin, x_fin = 0.00665, -0.6827
    body = 0.5 * rho * c_dc * diameter * (x_nose - x_tail)
    fins = 2 * 0.5 * rho * s_fin * c_df
    assert abs(P["Y_vv"]) <= body + fins  # 131 <= 148
    body_rr = 0.5 * rho * c_dc * diameter * (x_nose**4 + abs(x_tail) ** 4) / 4.0
    assert abs(P["N_rr"]) <= body_rr + fins * abs(x_fin) ** 3  # 9.40 <= 12.3
    assert abs(10 * P["Y_vv"]) > 5 * (body + fins) and abs(10 * P["N_rr"]) > 5 * (body_rr + fins)


def test_cybership2_keeps_its_published_coefficients():
    # Skjetne, Smogeli and Fossen (2004), the CyberShip II model, transcribed here: mass,
    # added mass and the damping derivatives (D entries are minus the derivatives)
    published = {
        "m": 23.8,
        "Iz": 1.76,
        "xg": 0.046,
        "X_udot": -2.0,
        "Y_vdot": -10.0,
        "N_rdot": -1.0,
        "X_u": -0.7225,
        "X_uu": -1.3274,
        "X_uuu": -5.8664,
        "Y_v": -0.88965,
        "Y_vv": -36.47287,
        "Y_rv": -0.805,
        "Y_r": -7.250,
        "Y_vr": -0.845,
        "Y_rr": -3.45,
        "N_v": 0.0313,
        "N_vv": 3.95645,
        "N_rv": 0.130,
        "N_r": -1.900,
        "N_vr": 0.08,
        "N_rr": -0.75,
    }
    p = published
    ship = hull("cybership2")
    assert ship.rigid_mass == pytest.approx((p["m"], p["m"], p["Iz"], p["m"] * p["xg"]))
    assert ship.added_mass == pytest.approx((-p["X_udot"], -p["Y_vdot"], -p["N_rdot"], 0.0))
    d = ship.damping
    assert d["d11"] == pytest.approx({"c0": -p["X_u"], "cu": -p["X_uu"], "cuu": -p["X_uuu"]})
    assert d["d22"] == pytest.approx(
        {"c0": -p["Y_v"], "cv": -p["Y_vv"], "cr": -p["Y_rv"]}, rel=1e-3
    )
    assert d["d23"] == pytest.approx({"c0": -p["Y_r"], "cv": -p["Y_vr"], "cr": -p["Y_rr"]})
    assert d["d32"] == pytest.approx(
        {"c0": -p["N_v"], "cv": -p["N_vv"], "cr": -p["N_rv"]}, rel=1e-3
    )
    assert d["d33"] == pytest.approx({"c0": -p["N_r"], "cv": -p["N_vr"], "cr": -p["N_rr"]})


def steady_turn(rates, rudder_deg, duration=300.0):
    """Diameter (m) and speed (m/s) of the steady turn from 1.5 m/s, thrust held at the
    straight-run drag, the rudder stepped to ``rudder_deg`` (Y_uudr, N_uudr: Prestero)."""
    delta = math.radians(rudder_deg)
    thrust = -P["X_uu"] * 1.5**2

    def f(t, y):
        psi, nu = y[2], y[3:]
        u = nu[0]
        tau = (thrust, 9.64 * u * u * delta, -6.15 * u * u * delta)
        c, s = math.cos(psi), math.sin(psi)
        return [c * nu[0] - s * nu[1], s * nu[0] + c * nu[1], nu[2], *rates(nu, tau)]

    times = np.linspace(0.6 * duration, duration, 2001)
    sol = solve_ivp(
        f,
        (0.0, duration),
        [0.0, 0.0, 0.0, 1.5, 0.0, 0.0],
        method="DOP853",
        rtol=1e-10,
        atol=1e-10,
        t_eval=times,
    )
    x, y = sol.y[0], sol.y[1]
    # the circle through the last 40 %: x^2 + y^2 = 2 a x + 2 b y + c
    a, b, c = np.linalg.lstsq(
        np.column_stack([2 * x, 2 * y, np.ones_like(x)]), x * x + y * y, rcond=None
    )[0]
    return 2.0 * math.sqrt(c + a * a + b * b), float(np.hypot(sol.y[3][-1], sol.y[4][-1]))


def test_the_turning_circle_docs_vehicles_md_quotes_is_the_model_s():
    # docs/vehicles.md: with Y_v|v| = -131 and N_r|r| = -9.40 the bare hull falls into a
    # 2.2-2.5 m spiral at about 0.42 m/s whatever the rudder (5-15 deg): the signature of
    # a directionally unstable hull, which no published REMUS turning circle shows
    remus = hull("remus100")
    model, mass = pack_model(remus), remus.mass_matrix
    diameters = []
    for rudder in (5.0, 10.0, 15.0):
        d_shoal, speed = steady_turn(lambda nu, tau: shoal_rates(model, mass, nu, tau), rudder)
        d_prestero, _ = steady_turn(prestero_rates, rudder)
        assert d_shoal == pytest.approx(d_prestero, rel=1e-6)  # two routes, one model
        diameters.append(d_shoal)
        assert 0.38 < speed < 0.46
    assert diameters[1] == pytest.approx(2.35, abs=0.02)
    assert max(diameters) - min(diameters) < 0.3  # the rudder hardly matters
