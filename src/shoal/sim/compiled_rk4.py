"""The one compiled RK4 loop, generated from a vehicle's and a channel's compiled twins.

numpy cannot reach the engine's throughput target (benchmarks/bench_engine.py measures its
fused limit), so the block of RK4 steps is compiled with numba. It is written once, here,
over four values: the vehicle's :class:`~shoal.vehicles.base.FastPath` (its state width,
``view`` and ``rates``), the channel's compiled ``heard`` (what each receiver holds of each
sender at a stage time) and ``record`` (what it keeps of the errors at each step end), the
formation's stage tables and the protocol's arrays. :func:`compiled_loop`
binds the loop's code to one vehicle kind and one channel kind (a fresh globals dict, as
:func:`compile_twice` does for the serial and parallel variants), so that numba inlines
their functions and keeps one on-disk cache per combination.

Every stage calls the protocol's own per-agent function,
:func:`shoal.sim.protocol.protocol_agent`, so the compiled path and the general numpy path share
the arithmetic of Eq. 14; the RK4 arithmetic is written in the same order as
:func:`shoal.sim.rk4.rk4`, and tests hold the two together.

A run with a safety filter takes a variant generated with ``SAFETY_ON``: the filter's stage
(:data:`shoal.sim.safety_filter.safety_stage_serial`) runs between the protocol and the vehicle at
every stage, and its counts are kept per step; without one the variant is the loop as it
was, the filter's branches compiled away.

All fleet arrays are shaped (batch, agent, ...). Anything that may differ between the runs
of a batch (gains, weights, formation, vehicle parameters, forcing) has a leading axis of
length 1 (shared) or batch.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit, prange

from shoal import limits
from shoal.channels.base import no_record
from shoal.limits import DIVERGENCE_BOUND
from shoal.sim.loop_compiler import compile_twice, sources_digest
from shoal.sim.protocol import protocol_agent
from shoal.sim.safety_filter import (
    count_step,
    safety_scratch,
    safety_stage_parallel,
    safety_stage_serial,
)

# Bound by compiled_loop, per generated loop, to one vehicle's and one channel's functions.
VEHICLE_VIEW: Any = None
VEHICLE_RATES: Any = None
AUX_WIDTH: int = 0
CHANNEL_HEARD: Any = None
CHANNEL_HOLDS_OWN: bool = False
CHANNEL_RECORD: Any = None
CHANNEL_RECORDS: bool = False
SAFETY_ON: bool = False
SAFETY_STAGE: Any = None


@njit(cache=True, nogil=True, inline="always")
def formation_agent(k, s, bm, i, table, coef, basis, tabular, mx, mv, ma):
    """Fill m_x, m_v, m_v' of formation ``bm``, agent i at stage time s of step k.

    Tabular: ``table[k, s, bm, i, a, c]``. Separable: sum_q coef[bm, i, a, c, q] basis[k, s,
    bm, q] (c = 0, 1, 2 for m_x, m_v, m_v').

    Parameters
    ----------
    k, s : int
        The step and its stage time (0 start, 1 midpoint, 2 end).
    bm : int
        The formation (batch member).
    i : int
        The agent.
    table, coef, basis, tabular
        The fields of :class:`FormationTables`.
    mx, mv, ma : (1 or B, N, A)
        Receive m_x, m_v, m_v'.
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

    Parameters
    ----------
    k : int
        The step.
    stage : int
        Its stage time (0 start, 1 midpoint, 2 end).
    table, coef, basis, tabular
        The fields of :class:`FormationTables`.
    mx, mv, ma : (1 or B, N, A)
        Receive m_x, m_v, m_v'.
    """
    s = 0 if stage == 0 else (1 if stage < 3 else 2)
    if stage != 2:
        for bm in range(mx.shape[0]):
            for i in prange(mx.shape[1]):
                formation_agent(k, s, bm, i, table, coef, basis, tabular, mx, mv, ma)
    return s


@njit(cache=True, nogil=True, inline="always")
def stage_start(stage, h, state, slope, acc, stage_state):
    """Stages 1-3 of an RK4 step: the previous slope into the sum, and this stage's state.

    One pass: add the previous stage's slope to the RK4 sum (weights 1, 2, 2, 1) and form
    this stage's state y + c k_prev (c = h/2, h/2, h).

    Parameters
    ----------
    stage : int
        1, 2 or 3.
    h : float
        The step (s).
    state, slope, acc, stage_state : (B, N, W)
        The step's start, the previous stage's derivative, the RK4 sum (updated) and this
        stage's state (written).
    """
    c = 0.5 * h if stage < 3 else h
    weight = 1.0 if stage == 1 else 2.0
    for b in range(state.shape[0]):
        for i in prange(state.shape[1]):
            for w in range(state.shape[2]):
                if stage == 1:
                    acc[b, i, w] = slope[b, i, w]
                else:
                    acc[b, i, w] += weight * slope[b, i, w]
                stage_state[b, i, w] = state[b, i, w] + c * slope[b, i, w]


@njit(cache=True, nogil=True, inline="always")
def rk4_update(y, acc, last, h):
    """The end of an RK4 step, every run and agent: y += h/6 (acc + 1 * last).

    ``acc`` holds k1 + 2 k2 + 2 k3 and ``last`` is k4, added in the same order (and with the
    same weight 1.0) as the numpy RK4 adds its slopes.

    Parameters
    ----------
    y : (B, N, W)
        The state, advanced in place.
    acc : (B, N, W)
        k1 + 2 k2 + 2 k3 (k4 is added into it).
    last : (B, N, W)
        k4.
    h : float
        The step (s).
    """
    for b in range(y.shape[0]):
        for i in prange(y.shape[1]):
            for w in range(y.shape[2]):
                acc[b, i, w] += 1.0 * last[b, i, w]
                y[b, i, w] += (h / 6.0) * acc[b, i, w]


@njit(cache=True, nogil=True, inline="always")
def save_output(y, when, diverged_time, out, saved):
    """Check the state at an output time and save it; (saved, every run has diverged).

    A live run whose state is non-finite or above :data:`~shoal.limits.DIVERGENCE_BOUND`
    gets ``when`` in ``diverged_time`` and its state turns to NaN (the other runs of the
    batch go on).

    Parameters
    ----------
    y : (B, N, W)
        The state at the output time.
    when : float
        The output time (s).
    diverged_time : (B,)
        NaN for live runs; set for runs that diverge now.
    out : (n_saves, B, N, W)
        The saved states.
    saved : int
        How many are saved so far.
    """
    alive = 0
    for b in range(y.shape[0]):
        if not np.isnan(diverged_time[b]):
            continue
        bad = False
        for i in range(y.shape[1]):
            for w in range(y.shape[2]):
                if not abs(y[b, i, w]) <= DIVERGENCE_BOUND:
                    bad = True
        if bad:
            diverged_time[b] = when
            y[b] = np.nan
        else:
            alive += 1
    if alive == 0:
        return saved, True
    out[saved] = y
    return saved + 1, False


def _rk4_block(
    state, steps, stage_times, save, formation, protocol, vehicle, channel, output, safety
):
    """Advance the fleet by classical RK4 over a block of steps (paper Eq. 14 as the outer loop).

    Parameters
    ----------
    state : (B, N, W)
        The packed fleet state, advanced in place.
    steps : (K,)
        Step lengths h_k.
    stage_times : (K, 3)
        Each step's start, midpoint and end (s), the times the channel is read at.
    save : (K,) bool
        Whether the state after step k is an output.
    formation : FormationTables
    protocol : ProtocolArrays
    vehicle : VehicleArrays
    channel : array or tuple of arrays
        The channel's own state (read by its ``heard``, written by its ``record``).
    output : Outputs
    safety : tuple
        The safety filter's settings (12,), its counts (B, 3) and the vehicles' last packets
        (:func:`shoal.sim.safety_packets.compiled_safety`); read only by a loop generated
        with the filter.

    Returns
    -------
    saved : int
        The number of states saved.
    stopped : bool
        Every run has diverged; the block stopped with nothing saved for the last output.
    """
    table, coef, basis, tabular = formation
    indptr, held_index, weights, k1, k2 = protocol
    params, forcing = vehicle
    out, ends, diverged_time = output
    n_batch, n_agents = state.shape[0], state.shape[1]
    n_form = table.shape[2] if tabular else coef.shape[0]
    n_axes = table.shape[4] if tabular else coef.shape[2]
    mx = np.empty((n_form, n_agents, n_axes))
    mv = np.empty_like(mx)
    ma = np.empty_like(mx)
    stage_state = np.empty_like(state)
    slope = np.zeros_like(state)  # the previous stage's derivative
    acc = np.empty_like(state)
    ex = np.empty((n_batch, n_agents, n_axes))
    ev = np.empty_like(ex)
    u = np.empty_like(ex)
    aux = np.empty((n_batch, n_agents, AUX_WIDTH))
    settings, counts, packets = safety
    if SAFETY_ON:  # the filter's scratch and its neighbour lists (built at the first stage)
        work, step_bits, lists = safety_scratch(n_batch, n_agents)
    saved = 0
    for k in range(steps.shape[0]):
        h = steps[k]
        for stage in range(4):
            s = formation_stage(k, stage, table, coef, basis, tabular, mx, mv, ma)
            if stage == 0:
                y = state  # the first stage reads the state itself
            else:
                stage_start(stage, h, state, slope, acc, stage_state)
                y = stage_state
            # the vehicle's and the channel's functions run once per stage over the fleet:
            # a call per agent would pass a dozen arrays, each a reference count to update
            VEHICLE_VIEW(y, params, mx, mv, ex, ev, aux)
            # the protocol reads the neighbours' errors: a loop of its own. A channel that
            # holds the senders' own errors (the ideal one) passes them straight through:
            # 7 % faster at 1000 agents than the same arrays returned by its heard
            if CHANNEL_HOLDS_OWN:
                for b in range(n_batch):
                    for i in prange(n_agents):
                        protocol_agent(
                            b, i, ex, ev, ex, ev, held_index, indptr, weights, k1, k2, ma, u
                        )
            else:
                hx, hv = CHANNEL_HEARD(ex, ev, channel, stage_times[k, s])
                for b in range(n_batch):
                    for i in prange(n_agents):
                        protocol_agent(
                            b, i, ex, ev, hx, hv, held_index, indptr, weights, k1, k2, ma, u
                        )
            if SAFETY_ON:
                first = k == 0 and stage == 0
                lists = SAFETY_STAGE(
                    first,
                    ex,
                    ev,
                    mx,
                    mv,
                    ma,
                    u,
                    settings,
                    work,
                    lists,
                    step_bits,
                    stage_times[k, s],
                    packets,
                )
            VEHICLE_RATES(y, u, params, forcing, k, s, aux, slope)
        rk4_update(state, acc, slope, h)
        if SAFETY_ON:
            count_step(step_bits, counts)
        if CHANNEL_RECORDS:
            # the errors at the step's end (the last stage's formation values are the end's)
            VEHICLE_VIEW(state, params, mx, mv, ex, ev, aux)
            CHANNEL_RECORD(stage_times[k, 2], ex, ev, channel)
        if save[k]:
            saved, stopped = save_output(state, ends[k], diverged_time, out, saved)
            if stopped:
                return saved, True
    return saved, False


_LOOPS: dict[tuple[str, str], tuple] = {}


def compiled_loop(
    vehicle_kind: str,
    view: Any,
    rates: Any,
    aux_width: int,
    channel_kind: str,
    heard: Any,
    holds_own: bool = False,
    record: Any = None,
    safety: bool = False,
) -> tuple:
    """The RK4 block loop for one vehicle kind and one channel kind: (serial, parallel).

    Generated once per process and combination; numba compiles it on first call (or loads
    it from its cache).

    Parameters
    ----------
    vehicle_kind : str
        The vehicle's :attr:`FastPath.kind`.
    view, rates : numba function
        The vehicle's compiled functions (:class:`~shoal.vehicles.base.FastPath`).
    aux_width : int
        Floats per agent that ``view`` passes to ``rates``.
    channel_kind : str
        The channel's kind.
    heard : numba function
        The channel's compiled ``heard``.
    holds_own : bool
        Whether receivers hold each sender's current value (one held value per sender).
    record : numba function or None
        The channel's compiled ``record``, called after every step (None: it keeps nothing).
    safety : bool
        Whether the loop runs the safety filter (:data:`shoal.sim.safety_filter.safety_stage_serial`)
        between the protocol and the vehicle.
    """
    key = (vehicle_kind, channel_kind, safety)
    if key not in _LOOPS:
        # and what the loop inlines from elsewhere: the protocol and the divergence bound
        bound = (view, rates, heard, record, protocol_agent)
        if safety:
            bound += (safety_scratch, safety_stage_serial, safety_stage_parallel, count_step)
        name = f"rk4_{vehicle_kind}_{channel_kind}{'_safe' if safety else ''}"
        _LOOPS[key] = compile_twice(
            _rk4_block,
            f"{name}_{sources_digest(bound, (limits.__file__,))}",
            {
                "VEHICLE_VIEW": view,
                "VEHICLE_RATES": rates,
                "AUX_WIDTH": aux_width,
                "CHANNEL_HEARD": heard,
                "CHANNEL_HOLDS_OWN": holds_own,
                "CHANNEL_RECORD": no_record if record is None else record,
                "CHANNEL_RECORDS": record is not None,
                "SAFETY_ON": safety,
            },
            {"SAFETY_STAGE": (safety_stage_serial, safety_stage_parallel)},
        )
    return _LOOPS[key]
