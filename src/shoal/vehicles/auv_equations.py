"""The 3-DOF AUV's inner loop and plant for one vehicle, compiled (docs/vehicles.md).

This is the one implementation of the model's arithmetic: :class:`shoal.vehicles.auv3dof.
AUV3DOF` calls :func:`auv_rates_rows` for any array of vehicles, and the compiled RK4 loop
(:mod:`shoal.sim.compiled_rk4`) calls :func:`auv_rates` per vehicle and stage. Numbers of a
hull and of the loop travel as flat float arrays packed by :func:`pack_model` and
:func:`pack_settings`.

Per vehicle, with c = cos psi, s = sin psi:

    heading:  psi_d, r_d = course of J(psi) [u, v] and its turn rate (or a fixed heading)
              r_ref = clip(r_d - (k_p / k_d) ssa(psi - psi_d), +-max_turn_rate)
              q = -k_d (r - r_ref)
    command:  nu_cmd' = J^T [a_x, a_y, q] - S(r) nu
    torque:   tau = M^ nu_cmd' + C^(nu) nu + D^(nu) nu                  (no feed-forward)
              tau = M^ (nu_cmd' - nu_c') + C^(nu_r) nu_r + D^(nu_r) nu_r  (feed-forward)
              clipped per channel at its limit
    plant:    eta' = J(psi) nu,  nu' = M^-1 (tau - C(nu_r) nu_r - D(nu_r) nu_r) + nu_c'

with nu_c = J^T [V_cx, V_cy, 0] and nu_c' = -S(r) nu_c + J^T V_c' (the current in the body
frame), and C(nu) nu + D(nu) nu as in :func:`coriolis_damping`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from shoal.vehicles.hulls import Hull

#: Below this earth speed (m/s) the "course" heading holds the current heading.
COURSE_MIN_SPEED = 0.1
#: Length of a packed model: m11, m22, m33, m23, then damping (entry, term) row-major
#: (five entries of six terms).
MODEL_SIZE = 34
#: Packed settings: k_p, k_d, max turn rate, three limits, course flag, fixed heading,
#: feed-forward flag.
SETTINGS_SIZE = 9
#: Floats of the packed AUV parameters: plant model, controller model, settings.
PARAMETERS_SIZE = 2 * MODEL_SIZE + SETTINGS_SIZE
#: Offset of the three actuator limits in the packed parameters.
LIMITS_OFFSET = 2 * MODEL_SIZE + 3


def pack_model(hull: Hull) -> np.ndarray:
    """A hull as the flat array the kernels read (MODEL_SIZE floats).

    Parameters
    ----------
    hull : Hull
        The vehicle type.
    """
    masses = np.add(hull.rigid_mass, hull.added_mass)
    return np.concatenate([masses, hull.damping_coefficients().ravel()]).astype(float)


def pack_settings(
    natural_frequency: float,
    damping_ratio: float,
    max_turn_rate: float,
    limits: tuple[float, float, float] | None,
    heading: str | float,
    feedforward: bool,
) -> np.ndarray:
    """The inner loop's settings as the flat array the kernels read (SETTINGS_SIZE floats).

    Parameters
    ----------
    natural_frequency : float
        The heading loop's natural frequency (rad/s): kp = w^2, kd = 2 zeta w.
    damping_ratio : float
        The heading loop's damping ratio zeta.
    max_turn_rate : float
        The commanded yaw rate's limit (rad/s).
    limits : tuple of three floats or None
        Surge (N), sway (N) and yaw (N m) saturation, or None for none.
    heading : str or float
        ``course`` (along the velocity) or a fixed heading (rad).
    feedforward : bool
        Whether the inner loop compensates the known current (damping on the velocity
        relative to the water, and the current's acceleration).
    """
    lim = (np.inf, np.inf, np.inf) if limits is None else tuple(float(x) for x in limits)
    course = heading == "course"
    return np.array(
        [
            natural_frequency**2,
            2.0 * damping_ratio * natural_frequency,
            max_turn_rate,
            *lim,
            1.0 if course else 0.0,
            0.0 if course else float(heading),
            1.0 if feedforward else 0.0,
        ]
    )


@njit(cache=True, nogil=True, inline="always")
def ssa(angle):
    """Smallest signed angle: wrap to [-pi, pi).

    Parameters
    ----------
    angle : float
        An angle (rad).
    """
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True, nogil=True, inline="always")
def _damping_entry(model, entry, u, au, av, ar, uu):
    """One entry of D(nu): c0 + cu |u| + cv |v| + cr |r| + cuu u^2 + cu_signed u."""
    base = 4 + 6 * entry
    return (
        model[base]
        + model[base + 1] * au
        + model[base + 2] * av
        + model[base + 3] * ar
        + model[base + 4] * uu
        + model[base + 5] * u
    )


@njit(cache=True, nogil=True, inline="always")
def coriolis_damping(model, u, v, r):
    """C(nu) nu + D(nu) nu for a packed model (docs/vehicles.md).

    C(nu) = [[0, 0, -m22 v - m23 r], [0, 0, m11 u], [m22 v + m23 r, -m11 u, 0]];
    D(nu) = [[d11, 0, 0], [0, d22, d23], [0, d32, d33]], each d = c0 + cu|u| + cv|v| + cr|r|
    + cuu u^2 + cu_signed u.

    Parameters
    ----------
    model : numpy.ndarray
        The packed hull (:func:`pack_model`).
    u, v, r : float
        Surge, sway and yaw rates in the body frame.
    """
    m11, m22, m23 = model[0], model[1], model[3]
    au, av, ar, uu = abs(u), abs(v), abs(r), u * u
    d11 = _damping_entry(model, 0, u, au, av, ar, uu)
    d22 = _damping_entry(model, 1, u, au, av, ar, uu)
    d23 = _damping_entry(model, 2, u, au, av, ar, uu)
    d32 = _damping_entry(model, 3, u, au, av, ar, uu)
    d33 = _damping_entry(model, 4, u, au, av, ar, uu)
    sway = m22 * v + m23 * r
    return (
        d11 * u - sway * r,
        m11 * u * r + d22 * v + d23 * r,
        sway * u - m11 * u * v + d32 * v + d33 * r,
    )


@njit(cache=True, nogil=True)
def coriolis_damping_rows(model, u, v, r, out):
    """:func:`coriolis_damping` for flat arrays of u, v, r into ``out`` (M, 3).

    Parameters
    ----------
    model : numpy.ndarray
        The packed hull (:func:`pack_model`).
    u, v, r : (M,) arrays
        Surge, sway and yaw rates.
    out : (M, 3) array
        Receives C(nu) nu + D(nu) nu.
    """
    for m in range(u.size):
        out[m, 0], out[m, 1], out[m, 2] = coriolis_damping(model, u[m], v[m], r[m])


@njit(cache=True, nogil=True, inline="always")
def auv_rates(c, s, psi, u, v, r, ax, ay, vcx, vcy, acx, acy, plant, controller, settings):
    """One vehicle's d/dt (eta, nu), applied tau and commanded tau (module docstring).

    Parameters
    ----------
    c, s : float
        cos psi and sin psi (the caller has them already).
    psi, u, v, r : float
        Heading and body velocity over ground.
    ax, ay : float
        The outer loop's NED acceleration command.
    vcx, vcy, acx, acy : float
        Earth-frame current velocity and its rate (zeros for no current).
    plant, controller : (MODEL_SIZE,) arrays
        :func:`pack_model` of what the water sees and of the inner loop's model.
    settings : (SETTINGS_SIZE,) array
        :func:`pack_settings`.

    Returns
    -------
    tuple of 12 floats
        eta' (3), nu' (3), applied tau (3), commanded tau before saturation (3).
    """
    kp, kd, max_rate = settings[0], settings[1], settings[2]
    # heading reference
    if settings[6] > 0.5:
        vx, vy = c * u - s * v, s * u + c * v
        speed2 = vx * vx + vy * vy
        if speed2 > COURSE_MIN_SPEED * COURSE_MIN_SPEED:
            psi_d = math.atan2(vy, vx)
            r_d = (vx * ay - vy * ax) / speed2
        else:
            psi_d = psi
            r_d = 0.0
    else:
        psi_d = settings[7]
        r_d = 0.0
    r_ref = min(max(r_d - (kp / kd) * ssa(psi - psi_d), -max_rate), max_rate)
    q = -kd * (r - r_ref)
    # nu_cmd' = J^T a3 - S(r) nu, with S(r) nu = [-r v, r u, 0]
    n0 = (c * ax + s * ay) + r * v
    n1 = (-s * ax + c * ay) - r * u
    n2 = q
    # the current in the body frame and its rate
    bc0, bc1 = c * vcx + s * vcy, -s * vcx + c * vcy
    ba0, ba1 = c * acx + s * acy, -s * acx + c * acy
    cd0, cd1 = r * bc1 + ba0, -r * bc0 + ba1
    ur, vr = u - bc0, v - bc1
    m11, m22, m33, m23 = controller[0], controller[1], controller[2], controller[3]
    if settings[8] > 0.5:
        f0, f1, f2 = coriolis_damping(controller, ur, vr, r)
        x0, x1, x2 = n0 - cd0, n1 - cd1, n2
    else:
        f0, f1, f2 = coriolis_damping(controller, u, v, r)
        x0, x1, x2 = n0, n1, n2
    w0 = m11 * x0 + f0
    w1 = (m22 * x1 + m23 * x2) + f1
    w2 = (m23 * x1 + m33 * x2) + f2
    t0 = min(max(w0, -settings[3]), settings[3])
    t1 = min(max(w1, -settings[4]), settings[4])
    t2 = min(max(w2, -settings[5]), settings[5])
    # plant: M nu_r' = tau - C(nu_r) nu_r - D(nu_r) nu_r, M = [[m11,0,0],[0,m22,m23],[0,m23,m33]]
    p0, p1, p2 = coriolis_damping(plant, ur, vr, r)
    g0, g1, g2 = t0 - p0, t1 - p1, t2 - p2
    pm11, pm22, pm33, pm23 = plant[0], plant[1], plant[2], plant[3]
    det = pm22 * pm33 - pm23 * pm23
    a0 = g0 / pm11
    a1 = (pm33 * g1 - pm23 * g2) / det
    a2 = (pm22 * g2 - pm23 * g1) / det
    return (
        c * u - s * v,
        s * u + c * v,
        r,
        a0 + cd0,
        a1 + cd1,
        a2,
        t0,
        t1,
        t2,
        w0,
        w1,
        w2,
    )


@njit(cache=True, nogil=True)
def auv_rates_rows(eta, nu, command, current, current_rate, parameters, rows, out):
    """:func:`auv_rates` for every vehicle of flat arrays, each with its parameter row.

    Parameters
    ----------
    eta, nu : (M, 3)
    command, current, current_rate : (M, 2)
    parameters : (R, PARAMETERS_SIZE)
        Packed plant, controller and settings, one row per run.
    rows : (M,) int
        The parameter row of each vehicle.
    out : (M, 12)
        Receives eta', nu', tau, commanded tau.
    """
    for m in range(eta.shape[0]):
        psi = eta[m, 2]
        p = parameters[rows[m]]
        values = auv_rates(
            math.cos(psi),
            math.sin(psi),
            psi,
            nu[m, 0],
            nu[m, 1],
            nu[m, 2],
            command[m, 0],
            command[m, 1],
            current[m, 0],
            current[m, 1],
            current_rate[m, 0],
            current_rate[m, 1],
            p[0:MODEL_SIZE],
            p[MODEL_SIZE : 2 * MODEL_SIZE],
            p[2 * MODEL_SIZE : PARAMETERS_SIZE],
        )
        for k in range(12):
            out[m, k] = values[k]


@njit(cache=True, nogil=True, inline="always")
def auv_view(y, p, mx, mv, ex, ev, aux):
    """The outer loop's view of every vehicle (packed state [x, y, psi, u, v, r]).

    Earth position, and velocity J(psi) [u, v], minus the formation's; cos psi and sin psi
    go to ``aux`` for :func:`auv_stage_rates`.

    Parameters
    ----------
    y : (B, N, W)
        The stage state, packed (W floats per agent).
    p : (1 or B, P)
        The vehicle's parameters.
    mx, mv : (1 or B, N, A)
        The formation's m_x and m_v at the stage time.
    ex, ev : (B, N, A)
        Receive the position and velocity errors (earth frame).
    aux : (B, N, aux_width)
        Receives values ``rates`` reuses (unused here when aux_width is 0).
    """
    for b in range(y.shape[0]):
        bm = b if mx.shape[0] > 1 else 0
        for i in prange(y.shape[1]):
            cp, sp = math.cos(y[b, i, 2]), math.sin(y[b, i, 2])
            aux[b, i, 0], aux[b, i, 1] = cp, sp
            ex[b, i, 0] = y[b, i, 0] - mx[bm, i, 0]
            ex[b, i, 1] = y[b, i, 1] - mx[bm, i, 1]
            ev[b, i, 0] = (cp * y[b, i, 3] - sp * y[b, i, 4]) - mv[bm, i, 0]
            ev[b, i, 1] = (sp * y[b, i, 3] + cp * y[b, i, 4]) - mv[bm, i, 1]


@njit(cache=True, nogil=True, inline="always")
def auv_stage_rates(y, u, p, f, k, s, aux, dy):
    """d/dt (eta, nu) of every vehicle by :func:`auv_rates` at stage s of step k.

    ``p`` holds each run's packed plant, controller and settings (or one row for all);
    ``f[run, k, s]`` the current [vx, vy, ax, ay].

    Parameters
    ----------
    y : (B, N, W)
        The stage state, packed.
    u : (B, N, A)
        The commanded acceleration (the protocol's output).
    p : (1 or B, P)
        The vehicle's parameters.
    f : (1 or B, K, 3, F)
        External forcing per step and stage (F may be 0).
    k, s : int
        The step and its stage time (0 start, 1 midpoint, 2 end).
    aux : (B, N, aux_width)
        What ``view`` left for this stage.
    dy : (B, N, W)
        Receives d/dt y.
    """
    for b in range(y.shape[0]):
        bp = b if p.shape[0] > 1 else 0
        bf = b if f.shape[0] > 1 else 0
        plant = p[bp, 0:MODEL_SIZE]
        controller = p[bp, MODEL_SIZE : 2 * MODEL_SIZE]
        settings = p[bp, 2 * MODEL_SIZE : PARAMETERS_SIZE]
        vcx, vcy, acx, acy = f[bf, k, s, 0], f[bf, k, s, 1], f[bf, k, s, 2], f[bf, k, s, 3]
        for i in prange(y.shape[1]):
            r = auv_rates(
                aux[b, i, 0],
                aux[b, i, 1],
                y[b, i, 2],
                y[b, i, 3],
                y[b, i, 4],
                y[b, i, 5],
                u[b, i, 0],
                u[b, i, 1],
                vcx,
                vcy,
                acx,
                acy,
                plant,
                controller,
                settings,
            )
            for a in range(6):
                dy[b, i, a] = r[a]
