"""The fused RK4 loop of a 3-DOF AUV fleet under the formation protocol (ideal channel).

The same RK4 as :func:`shoal.sim.integrators.rk4` in the same order of arithmetic, compiled
as one loop: every stage computes each vehicle's earth position and velocity, the protocol
of Eq. 14 (:func:`shoal.protocol.protocol_agent`) and the vehicle's rates
(:func:`shoal.vehicles.auv_kernel.auv_rates`, the one implementation of the inner loop and
plant). Compiled twice like the double-integrator loop: on one core (:data:`rk4_auv_serial`)
and with the vehicle loops spread over the cores (:data:`rk4_auv_parallel`; a vehicle's
rates cost about ten times a double integrator's, so this pays from a few hundred vehicles).
A test holds it to the generic path.

State arrays are shaped (batch, agent, 3): eta = [x, y, psi], nu = [u, v, r].
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from shoal.protocol import protocol_agent
from shoal.sim.kernels import compile_twice, formation_stage, rk4_update, save_output
from shoal.vehicles.auv_kernel import auv_rates


def _rk4_auv(
    eta,
    nu,
    steps,
    save,
    table,
    coef,
    basis,
    tabular,
    indptr,
    senders,
    weights,
    k1,
    k2,
    plant,
    controller,
    settings,
    current,
    current_rate,
    out_eta,
    out_nu,
    ends,
    diverged_time,
):
    """Advance the AUV fleet by classical RK4 over a block of steps.

    Parameters
    ----------
    eta, nu : (B, N, 3)
        The state, advanced in place.
    steps, save, table, coef, basis, tabular, indptr, senders, weights, k1, k2
        As for :func:`shoal.sim.kernels.rk4_serial`.
    plant, controller, settings : (1 or B, size)
        The packed vehicles (:mod:`shoal.vehicles.auv_kernel`), shared or one per run.
    current, current_rate : (1 or B, K, 3, 2)
        Earth-frame current velocity and rate at each step's start, midpoint and end,
        shared or one per run.
    out_eta, out_nu : (n_saves, B, N, 3)
        Receive the saved states, in order.
    ends, diverged_time
        As for :func:`shoal.sim.kernels.rk4_serial`.

    Returns
    -------
    saved : int
    stopped : bool
        Every run has diverged.
    """
    n_batch, n_agents = eta.shape[0], eta.shape[1]
    n_form = table.shape[2] if tabular else coef.shape[0]
    mx = np.empty((n_form, n_agents, 2))
    mv = np.empty_like(mx)
    ma = np.empty_like(mx)
    es = np.empty_like(eta)  # stage state
    ns = np.empty_like(nu)
    de = np.zeros_like(eta)  # the previous stage's slope
    dn = np.zeros_like(nu)
    acc_e = np.empty_like(eta)
    acc_n = np.empty_like(nu)
    ex = np.empty((n_batch, n_agents, 2))
    ev = np.empty_like(ex)
    u = np.empty_like(ex)
    trig = np.empty_like(ex)  # cos psi, sin psi of the stage state
    saved = 0
    for k in range(steps.shape[0]):
        h = steps[k]
        for stage in range(4):
            s = formation_stage(k, stage, table, coef, basis, tabular, mx, mv, ma)
            c = 0.0 if stage == 0 else (0.5 * h if stage < 3 else h)
            for b in range(n_batch):
                bm = b if n_form > 1 else 0
                for i in prange(n_agents):
                    for a in range(3):
                        if stage:
                            es[b, i, a] = eta[b, i, a] + c * de[b, i, a]
                            ns[b, i, a] = nu[b, i, a] + c * dn[b, i, a]
                        else:
                            es[b, i, a] = eta[b, i, a]
                            ns[b, i, a] = nu[b, i, a]
                    # the outer loop's view: earth position and velocity J(psi) [u, v]
                    cp, sp = math.cos(es[b, i, 2]), math.sin(es[b, i, 2])
                    trig[b, i, 0], trig[b, i, 1] = cp, sp
                    ex[b, i, 0] = es[b, i, 0] - mx[bm, i, 0]
                    ex[b, i, 1] = es[b, i, 1] - mx[bm, i, 1]
                    ev[b, i, 0] = (cp * ns[b, i, 0] - sp * ns[b, i, 1]) - mv[bm, i, 0]
                    ev[b, i, 1] = (sp * ns[b, i, 0] + cp * ns[b, i, 1]) - mv[bm, i, 1]
            weight = 1.0 if (stage == 0 or stage == 3) else 2.0
            for b in range(n_batch):
                bc = b if current.shape[0] > 1 else 0
                bp = b if plant.shape[0] > 1 else 0
                vcx, vcy = current[bc, k, s, 0], current[bc, k, s, 1]
                acx, acy = current_rate[bc, k, s, 0], current_rate[bc, k, s, 1]
                # the protocol reads the neighbours' ex, ev: a separate loop from the one above
                for i in prange(n_agents):
                    protocol_agent(b, i, ex, ev, ex, ev, senders, indptr, weights, k1, k2, ma, u)
                    r = auv_rates(
                        trig[b, i, 0],
                        trig[b, i, 1],
                        es[b, i, 2],
                        ns[b, i, 0],
                        ns[b, i, 1],
                        ns[b, i, 2],
                        u[b, i, 0],
                        u[b, i, 1],
                        vcx,
                        vcy,
                        acx,
                        acy,
                        plant[bp],
                        controller[bp],
                        settings[bp],
                    )
                    for a in range(3):
                        de[b, i, a] = r[a]
                        dn[b, i, a] = r[3 + a]
                        if stage == 0:
                            acc_e[b, i, a] = r[a]
                            acc_n[b, i, a] = r[3 + a]
                        else:
                            acc_e[b, i, a] += weight * r[a]
                            acc_n[b, i, a] += weight * r[3 + a]
        rk4_update(eta, nu, acc_e, acc_n, h)
        if save[k]:
            saved, stopped = save_output(eta, nu, ends[k], diverged_time, out_eta, out_nu, saved)
            if stopped:
                return saved, True
    return saved, False


#: The fused AUV RK4 block on one core, and with the vehicle loops spread over the cores.
rk4_auv_serial, rk4_auv_parallel = compile_twice(_rk4_auv, "rk4_auv")
