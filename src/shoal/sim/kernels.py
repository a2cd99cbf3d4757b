"""The compiled RK4 of the double-integrator fleet over an ideal channel (the fast path).

numpy cannot reach the engine's throughput target (benchmarks/bench_engine.py measures its
fused limit), so this one loop is compiled with numba, twice: on one core
(:data:`rk4_serial`) and with every agent loop spread over the cores (:data:`rk4_parallel`,
for large fleets). Every stage calls the protocol's own per-agent function,
:func:`shoal.protocol.protocol_agent`, so the fast path and the general path (any vehicle,
any channel) share the arithmetic of Eq. 14; the RK4 arithmetic is written in the same order
as :func:`shoal.sim.integrators.rk4`, and a test holds the two together.

All fleet arrays are shaped (batch, agent, axis). Anything that may differ between the runs
of a batch (gains, weights, formation) has a leading axis of length 1 (shared) or batch.
"""

from __future__ import annotations

import types

import numpy as np
from numba import njit, prange

from shoal.protocol import protocol_agent

#: A state whose magnitude passes this is taken as diverged (checked at output times).
DIVERGENCE_BOUND = 1e12


@njit(cache=True, nogil=True, inline="always")
def formation_agent(k, s, bm, i, table, coef, basis, tabular, mx, mv, ma):
    """Fill m_x, m_v, m_v' of formation ``bm``, agent i at stage time s of step k.

    Tabular: ``table[k, s, bm, i, a, c]``. Separable: sum_q coef[bm, i, a, c, q] basis[k, s,
    bm, q] (c = 0, 1, 2 for m_x, m_v, m_v').
    """
    n_axes = mx.shape[2]
    if tabular:
        for a in range(n_axes):
            mx[bm, i, a] = table[k, s, bm, i, a, 0]
            mv[bm, i, a] = table[k, s, bm, i, a, 1]
            ma[bm, i, a] = table[k, s, bm, i, a, 2]
        return
    n_basis = coef.shape[4]
    bb = bm if basis.shape[2] > 1 else 0
    for a in range(n_axes):
        px = 0.0
        pv = 0.0
        pa = 0.0
        for q in range(n_basis):
            phi = basis[k, s, bb, q]
            px += coef[bm, i, a, 0, q] * phi
            pv += coef[bm, i, a, 1, q] * phi
            pa += coef[bm, i, a, 2, q] * phi
        mx[bm, i, a] = px
        mv[bm, i, a] = pv
        ma[bm, i, a] = pa


@njit(cache=True, nogil=True, inline="always")
def formation_stage(k, stage, table, coef, basis, tabular, mx, mv, ma):
    """Fill m_x, m_v, m_v' of every formation and agent for RK4 stage ``stage`` of step k.

    Stages 1 and 2 share the step's midpoint: stage 2 keeps stage 1's values. Returns the
    stage time's index s (0 start, 1 midpoint, 2 end).
    """
    s = 0 if stage == 0 else (1 if stage < 3 else 2)
    if stage != 2:
        for bm in range(mx.shape[0]):
            for i in prange(mx.shape[1]):
                formation_agent(k, s, bm, i, table, coef, basis, tabular, mx, mv, ma)
    return s


@njit(cache=True, nogil=True, inline="always")
def rk4_update(y, z, acc_y, acc_z, h):
    """The end of an RK4 step, every run and agent: y += h/6 acc_y, z += h/6 acc_z."""
    for b in range(y.shape[0]):
        for i in prange(y.shape[1]):
            for a in range(y.shape[2]):
                y[b, i, a] += (h / 6.0) * acc_y[b, i, a]
                z[b, i, a] += (h / 6.0) * acc_z[b, i, a]


@njit(cache=True, nogil=True, inline="always")
def save_output(x, v, when, diverged_time, out_x, out_v, saved):
    """Check the state at an output time and save it; (saved, every run has diverged).

    A live run whose state is non-finite or above :data:`DIVERGENCE_BOUND` gets ``when`` in
    ``diverged_time`` and its state turns to NaN (the other runs of the batch go on).
    """
    alive = 0
    for b in range(x.shape[0]):
        if not np.isnan(diverged_time[b]):
            continue
        bad = False
        for i in range(x.shape[1]):
            for a in range(x.shape[2]):
                if not (
                    abs(x[b, i, a]) <= DIVERGENCE_BOUND and abs(v[b, i, a]) <= DIVERGENCE_BOUND
                ):
                    bad = True
        if bad:
            diverged_time[b] = when
            x[b] = np.nan
            v[b] = np.nan
        else:
            alive += 1
    if alive == 0:
        return saved, True
    out_x[saved] = x
    out_v[saved] = v
    return saved + 1, False


def _rk4_double_integrator(
    x,
    v,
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
    out_x,
    out_v,
    ends,
    diverged_time,
):
    """Advance x' = v, v' = u (Eq. 14, ideal channel) by classical RK4 over a block of steps.

    Parameters
    ----------
    x, v : (B, N, A)
        The state, advanced in place.
    steps : (K,)
        Step lengths h_k.
    save : (K,) bool
        Whether the state after step k is an output.
    table, coef, basis, tabular
        The formation at each step's start, midpoint and end (see :func:`formation_agent`).
    indptr, senders, weights, k1, k2
        The protocol (see :func:`protocol_kernel`).
    out_x, out_v : (n_saves, B, N, A)
        Receive the saved states, in order.
    ends : (K,)
        The time at the end of each step.
    diverged_time : (B,)
        NaN for a live run; a run whose state at an output is non-finite or above
        :data:`DIVERGENCE_BOUND` gets that time here and its state turns to NaN (the other
        runs of the batch go on).

    Returns
    -------
    saved : int
        The number of states saved.
    stopped : bool
        Every run has diverged; the block stopped with nothing saved for the last output.
    """
    n_batch, n_agents, n_axes = x.shape
    n_form = table.shape[2] if tabular else coef.shape[0]
    mx = np.empty((n_form, n_agents, n_axes))
    mv = np.empty_like(mx)
    ma = np.empty_like(mx)
    vs = np.empty_like(x)
    ex = np.empty_like(x)
    ev = np.empty_like(x)
    u = np.empty_like(x)
    accx = np.empty_like(x)
    accv = np.empty_like(x)
    saved = 0
    for k in range(steps.shape[0]):
        h = steps[k]
        for stage in range(4):
            formation_stage(k, stage, table, coef, basis, tabular, mx, mv, ma)
            # stage state y + c k_prev, where k_prev = (vs, u) is the previous stage's slope
            c = 0.0 if stage == 0 else (0.5 * h if stage < 3 else h)
            for b in range(n_batch):
                bm = b if n_form > 1 else 0
                for i in prange(n_agents):
                    for a in range(n_axes):
                        xi = x[b, i, a] + c * vs[b, i, a] if stage else x[b, i, a]
                        vi = v[b, i, a] + c * u[b, i, a] if stage else v[b, i, a]
                        vs[b, i, a] = vi
                        ex[b, i, a] = xi - mx[bm, i, a]
                        ev[b, i, a] = vi - mv[bm, i, a]
            weight = 1.0 if (stage == 0 or stage == 3) else 2.0
            for b in range(n_batch):
                # the protocol reads the neighbours' ex, ev: a separate loop from the one above
                for i in prange(n_agents):
                    protocol_agent(b, i, ex, ev, ex, ev, senders, indptr, weights, k1, k2, ma, u)
                    for a in range(n_axes):
                        if stage == 0:
                            accx[b, i, a] = vs[b, i, a]
                            accv[b, i, a] = u[b, i, a]
                        else:
                            accx[b, i, a] += weight * vs[b, i, a]
                            accv[b, i, a] += weight * u[b, i, a]
        rk4_update(x, v, accx, accv, h)
        if save[k]:
            saved, stopped = save_output(x, v, ends[k], diverged_time, out_x, out_v, saved)
            if stopped:
                return saved, True
    return saved, False


def compile_twice(source, name):
    """``source`` compiled under its own names, on one core and spread over the cores.

    One source, two machine codes (``prange`` runs as ``range`` on one core); distinct
    names keep numba's on-disk caches apart. Returns (serial, parallel).
    """
    variants = []
    for suffix, parallel in (("serial", False), ("parallel", True)):
        qualname = f"{name}_{suffix}"
        func = types.FunctionType(
            source.__code__, source.__globals__, qualname, source.__defaults__
        )
        func.__qualname__ = qualname
        func.__doc__ = source.__doc__
        variants.append(njit(cache=True, nogil=True, parallel=parallel)(func))
    return variants[0], variants[1]


#: The fused RK4 block on one core, and with every agent loop spread over the cores.
rk4_serial, rk4_parallel = compile_twice(_rk4_double_integrator, "rk4")
