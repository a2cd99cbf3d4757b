"""The torpedo AUV's reference tracker and plant for one vehicle, compiled (docs/vehicles.md).

This is the one implementation of the torpedo's arithmetic: :class:`shoal.vehicles.torpedo.
Torpedo` calls :func:`torpedo_rates_rows` for any array of vehicles and the compiled RK4 loop
calls :func:`torpedo_stage_rates`. Per vehicle the packed state is (STATE_WIDTH floats)

    [p_ref (2), v_ref (2), z (2), x, y, psi, u, v, r, thrust, rudder]

- reference: the double integrator the outer loop drives, p_ref' = v_ref, v_ref' = a
  (the protocol's command); the fleet exchanges these states;
- guidance (earth frame, e = p_ref - p, z' = e, z clamped at +-z_max):
  v_d = v_ref + k_e e + k_i z,  v_d' = a + k_e (v_ref - v_ground) + k_i e;
  through the water w_d = v_d - V_c (current known) or w_d = v_d;
- heading: psi_d = atan2(w_d), r_d = (w_d x w_d') / |w_d|^2,
  r_cmd = clip(r_d - k_psi ssa(psi - psi_d), +-max_turn_rate), r'_des = k_r (r_cmd - r);
- speed: u_d = e_psi . w_d, u_d' = e_psi . w_d' + r e_psi_perp . w_d;
  thrust T_cmd = m11 (u_d' + k_u (u_d - u_c)) + [C(nu) nu + D(nu) nu]_surge, clipped at
  +-T_max; with a lag T' = (T_cmd - T) / t_T, else T = T_cmd;
- rudder: the angle that gives r' = r'_des in the model's coupled sway-yaw equations,
  delta_cmd = (det r'_des + m22 F_yaw - m23 F_sway) / ((m22 N_d - m23 Y_d) max(u_c^2, u_min^2)),
  clipped at +-delta_max; the fin follows delta' = clip((delta_cmd - delta) / t_delta,
  +-rate_max);
- plant: M nu_r' + C(nu_r) nu_r + D(nu_r) nu_r = [T, Y_d u_r^2 delta, N_d u_r^2 delta],
  nu' = nu_r' + nu_c' (:func:`shoal.vehicles.auv_equations.coriolis_damping`).

u_c = u_r: the hull's own loops work on its velocity through the water, which it measures
(a speed log, a DVL's water track), with or without a known current; what a known current
(feed-forward) adds is guidance over ground: w_d = v_d - V_c. Without it the tracker steers
through the water as if it were the ground, and the guidance integral z takes the drift up.
(A model fed the sway over ground would read the current's cross component as sideslip and
answer a Munk moment that is not there: measured, 16 m of tracking error in 0.3 m/s.)
"""

from __future__ import annotations

import math

from numba import njit, prange

from shoal.vehicles.auv_equations import COURSE_MIN_SPEED, MODEL_SIZE, coriolis_damping, ssa

#: Floats of a torpedo's packed state.
STATE_WIDTH = 14
#: Floats :func:`torpedo_rates` writes: the state's derivative, then the commanded thrust,
#: rudder angle and rudder rate before their limits, then the applied [T, Y, N].
OUT_WIDTH = STATE_WIDTH + 6
#: Packed settings: k_e, k_i, k_psi, k_r, k_u, max turn rate, thrust limit, thrust lag,
#: rudder limit, rudder rate limit, rudder lag, Y_d, N_d, feed-forward flag, minimum speed,
#: integral clamp.
SETTINGS_SIZE = 16
#: Floats of the packed parameters: plant model, controller model, settings.
PARAMETERS_SIZE = 2 * MODEL_SIZE + SETTINGS_SIZE
#: Offsets in the packed settings.
THRUST_MAX, THRUST_LAG, RUDDER_MAX, RUDDER_RATE = 6, 7, 8, 9


@njit(cache=True, nogil=True, inline="always")
def _clip(value, limit):
    return min(max(value, -limit), limit)


@njit(cache=True, nogil=True, inline="always")
def torpedo_rates(y, ax, ay, vcx, vcy, acx, acy, plant, controller, st, out):
    """One torpedo's state derivative and actuator values into ``out`` (module docstring).

    Parameters
    ----------
    y : (STATE_WIDTH,) array
        The packed state.
    ax, ay : float
        The outer loop's NED acceleration command (the reference's acceleration).
    vcx, vcy, acx, acy : float
        Earth-frame current velocity and its rate.
    plant, controller : (MODEL_SIZE,) arrays
        The packed hull the water sees and the tracker's model of it.
    st : (SETTINGS_SIZE,) array
        The packed settings.
    out : (STATE_WIDTH,) or (OUT_WIDTH,) array
        Receives d/dt y and, when it is OUT_WIDTH long, the commanded thrust, rudder angle
        and rate, and the applied forces.
    """
    ke, ki, kpsi, kr, ku = st[0], st[1], st[2], st[3], st[4]
    psi, u, v, r = y[8], y[9], y[10], y[11]
    c, s = math.cos(psi), math.sin(psi)
    gvx, gvy = c * u - s * v, s * u + c * v
    ex, ey = y[0] - y[6], y[1] - y[7]
    dvx = y[2] + ke * ex + ki * y[4]
    dvy = y[3] + ke * ey + ki * y[5]
    dax = ax + ke * (y[2] - gvx) + ki * ex
    day = ay + ke * (y[3] - gvy) + ki * ey
    feedforward = st[13] > 0.5
    if feedforward:
        wx, wy, wax, way = dvx - vcx, dvy - vcy, dax - acx, day - acy
    else:
        wx, wy, wax, way = dvx, dvy, dax, day
    w2 = wx * wx + wy * wy
    if w2 > COURSE_MIN_SPEED * COURSE_MIN_SPEED:
        psi_d = math.atan2(wy, wx)
        r_d = (wx * way - wy * wax) / w2
    else:
        psi_d = psi
        r_d = 0.0
    r_cmd = _clip(r_d - kpsi * ssa(psi - psi_d), st[5])
    rdot_des = kr * (r_cmd - r)
    u_d = c * wx + s * wy
    ud_dot = (c * wax + s * way) + r * (-s * wx + c * wy)
    # the current in the body frame and its rate
    bc0, bc1 = c * vcx + s * vcy, -s * vcx + c * vcy
    ba0, ba1 = c * acx + s * acy, -s * acx + c * acy
    cd0, cd1 = r * bc1 + ba0, -r * bc0 + ba1
    ur, vr = u - bc0, v - bc1
    # the hull's own loops work through the water (a speed log or a DVL's water track
    # measures u_r, v_r); what the current's feed-forward adds is guidance that knows it
    f0, f1, f2 = coriolis_damping(controller, ur, vr, r)
    uc = ur
    m11, m22, m33, m23 = controller[0], controller[1], controller[2], controller[3]
    thrust_cmd = m11 * (ud_dot + ku * (u_d - uc)) + f0
    thrust_set = _clip(thrust_cmd, st[THRUST_MAX])
    if st[THRUST_LAG] > 0.0:
        thrust = y[12]
        thrust_dot = (thrust_set - thrust) / st[THRUST_LAG]
    else:
        thrust = thrust_set
        thrust_dot = 0.0
    yd, nd = st[11], st[12]
    q = max(uc * uc, st[14] * st[14])
    det = m22 * m33 - m23 * m23
    rudder_cmd = (det * rdot_des + m22 * f2 - m23 * f1) / ((m22 * nd - m23 * yd) * q)
    rudder_set = _clip(rudder_cmd, st[RUDDER_MAX])
    rudder = y[13]
    rate_cmd = (rudder_set - rudder) / st[10]
    rate = _clip(rate_cmd, st[RUDDER_RATE])
    # plant: M nu_r' = tau - C(nu_r) nu_r - D(nu_r) nu_r
    fin = ur * ur
    t1, t2 = yd * fin * rudder, nd * fin * rudder
    p0, p1, p2 = coriolis_damping(plant, ur, vr, r)
    g0, g1, g2 = thrust - p0, t1 - p1, t2 - p2
    pm11, pm22, pm33, pm23 = plant[0], plant[1], plant[2], plant[3]
    pdet = pm22 * pm33 - pm23 * pm23
    # integral of the tracking error, held at its clamp while the error pushes outwards
    zx = ex if (abs(y[4]) < st[15] or y[4] * ex < 0.0) else 0.0
    zy = ey if (abs(y[5]) < st[15] or y[5] * ey < 0.0) else 0.0
    out[0], out[1], out[2], out[3] = y[2], y[3], ax, ay
    out[4], out[5] = zx, zy
    out[6], out[7], out[8] = gvx, gvy, r
    out[9] = g0 / pm11 + cd0
    out[10] = (pm33 * g1 - pm23 * g2) / pdet + cd1
    out[11] = (pm22 * g2 - pm23 * g1) / pdet
    out[12], out[13] = thrust_dot, rate
    if out.shape[0] > STATE_WIDTH:
        out[14], out[15], out[16] = thrust_cmd, rudder_cmd, rate_cmd
        out[17], out[18], out[19] = thrust, t1, t2


@njit(cache=True, nogil=True)
def torpedo_rates_rows(states, command, current, current_rate, parameters, rows, out):
    """:func:`torpedo_rates` for every vehicle of flat arrays, each with its parameter row.

    Parameters
    ----------
    states : (M, STATE_WIDTH)
    command, current, current_rate : (M, 2)
    parameters : (R, PARAMETERS_SIZE)
    rows : (M,) int
        The parameter row of each vehicle.
    out : (M, OUT_WIDTH)
    """
    for m in range(states.shape[0]):
        p = parameters[rows[m]]
        torpedo_rates(
            states[m],
            command[m, 0],
            command[m, 1],
            current[m, 0],
            current[m, 1],
            current_rate[m, 0],
            current_rate[m, 1],
            p[0:MODEL_SIZE],
            p[MODEL_SIZE : 2 * MODEL_SIZE],
            p[2 * MODEL_SIZE : PARAMETERS_SIZE],
            out[m],
        )


@njit(cache=True, nogil=True, inline="always")
def torpedo_view(y, p, mx, mv, ex, ev, aux):
    """The outer loop's view: each vehicle's reference state minus the formation's.

    Parameters
    ----------
    y : (B, N, W)
        The stage state, packed.
    p : (1 or B, P)
        The vehicle's parameters.
    mx, mv : (1 or B, N, A)
        The formation's m_x and m_v at the stage time.
    ex, ev : (B, N, A)
        Receive the position and velocity errors (earth frame).
    aux : (B, N, aux_width)
        Unused (aux_width is 0).
    """
    for b in range(y.shape[0]):
        bm = b if mx.shape[0] > 1 else 0
        for i in prange(y.shape[1]):
            ex[b, i, 0] = y[b, i, 0] - mx[bm, i, 0]
            ex[b, i, 1] = y[b, i, 1] - mx[bm, i, 1]
            ev[b, i, 0] = y[b, i, 2] - mv[bm, i, 0]
            ev[b, i, 1] = y[b, i, 3] - mv[bm, i, 1]


@njit(cache=True, nogil=True, inline="always")
def torpedo_stage_rates(y, u, p, f, k, s, aux, dy):
    """d/dt of every torpedo's packed state by :func:`torpedo_rates` at stage s of step k.

    Parameters
    ----------
    y : (B, N, W)
        The stage state, packed.
    u : (B, N, A)
        The commanded acceleration (the protocol's output).
    p : (1 or B, P)
        The vehicle's parameters.
    f : (1 or B, K, 3, F)
        The current [vx, vy, ax, ay] per step and stage.
    k, s : int
        The step and its stage time (0 start, 1 midpoint, 2 end).
    aux : (B, N, aux_width)
        Unused.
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
            torpedo_rates(
                y[b, i],
                u[b, i, 0],
                u[b, i, 1],
                vcx,
                vcy,
                acx,
                acy,
                plant,
                controller,
                settings,
                dy[b, i],
            )
