"""The safety filter over a fleet: every vehicle's QP, and a second pass for the conflicts.

Per vehicle i, from the positions and velocities it senses (every vehicle within the
sensing range, as a ranging sonar gives them), the QP of :mod:`shoal.sim.safety_agent`:

    min |u - u_nominal|^2   s.t.   its share of each sensed pair's barrier row

A vehicle squeezed between neighbours that close on it from opposite sides cannot keep
all its shares (its QP is infeasible): it takes the acceleration that maximises its worst
row, and in a second pass each of its neighbours that could keep its own shares takes that
pair's whole constraint over, given the squeezed vehicle's command (one message each way
on a real fleet). A pair of two infeasible vehicles is nobody's: it is counted as
uncovered, and the guarantee of docs/safety.md does not hold at that step.

Vehicles that know each other from packets (``messages``) have no second pass: taking a
pair over needs the squeezed neighbour's command, a message they do not get; an infeasible
vehicle's pairs are counted as uncovered.

The neighbour search is a uniform grid with a skin (:mod:`shoal.sim.safety_neighbours`).
The same passes run in the compiled RK4 loop (a stage between the protocol and the
vehicle, :func:`_safety_stage`) and on numpy arrays (:func:`filter_commands`, for the numpy
integrators and for the outputs).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit, prange

from shoal.sim.loop_compiler import compile_twice, sources_digest
from shoal.sim.safety_agent import (
    INFEASIBLE,
    MAX_ROWS,
    MESSAGES,
    OVERFLOW,
    RANGE,
    SKIN,
    TOOK_OVER,
    UNCOVERED,
    filter_agent_inline,
)
from shoal.sim.safety_neighbours import build_lists, moved_beyond

#: Bound by :func:`compile_twice` in each copy of the stage to that copy's passes.
FILTER_PASSES: Any = None


@njit(cache=True, nogil=True, inline="always")
def _infeasible_near(b, i, position, start, items, flags, reach2):
    """Whether a vehicle within range of vehicle i was infeasible in the first pass."""
    for e in range(start[b, i], start[b, i + 1]):
        j = items[e]
        if flags[b, j] & INFEASIBLE:
            dx = position[b, i, 0] - position[b, j, 0]
            dy = position[b, i, 1] - position[b, j, 1]
            if dx * dx + dy * dy <= reach2:
                return True
    return False


def _filter_passes(
    position, velocity, seen, accel, u, settings, start, items, rows, scratch, status
):
    """Both passes over every vehicle of every run, in place; status (B, N) gets the bits.

    Parameters
    ----------
    position, velocity : (B, N, 2)
        The vehicles' states.
    seen : tuple
        What each knows of the others (:func:`shoal.sim.safety_agent.collect_rows`).
    accel : (1 or B, N, 2)
        The formation's accelerations.
    u : (B, N, 2)
        The nominal commands, replaced by the filtered ones.
    settings : (12,)
        As :func:`shoal.sim.safety_agent.filter_agent`.
    start, items : arrays
        The neighbour lists.
    rows : (N, MAX_ROWS + 4, 3)
        Scratch, a block of rows per vehicle.
    scratch : tuple
        (nominal (B, N, 2), first-pass bits (B, N)): scratch.
    status : (B, N) int
        Receives the status bits.
    """
    nominal, flags = scratch
    n_batch, n_agents = u.shape[0], u.shape[1]
    reach2 = settings[RANGE] * settings[RANGE]
    conflicts = 0
    for b in range(n_batch):
        for i in prange(n_agents):
            nominal[b, i, 0], nominal[b, i, 1] = u[b, i, 0], u[b, i, 1]
            flags[b, i] = 0
        for i in prange(n_agents):
            status[b, i] = filter_agent_inline(
                b, i, position, velocity, seen, accel, u, settings, start, items, rows[i], flags, u
            )
        for i in range(n_agents):
            flags[b, i] = status[b, i]
            conflicts += (status[b, i] & INFEASIBLE) != 0
    if conflicts == 0:
        return
    if settings[MESSAGES] != 0.0:  # no second message round: a squeezed vehicle's pairs
        for b in range(n_batch):
            for i in range(n_agents):
                if status[b, i] & INFEASIBLE:
                    status[b, i] |= UNCOVERED
        return
    for b in range(n_batch):
        for i in prange(n_agents):
            near = _infeasible_near(b, i, position, start, items, flags, reach2)
            if flags[b, i] & INFEASIBLE:
                if near:
                    status[b, i] |= UNCOVERED  # a pair of two squeezed vehicles
                continue
            if not near:
                continue
            u[b, i, 0], u[b, i, 1] = nominal[b, i, 0], nominal[b, i, 1]
            bits = filter_agent_inline(
                b, i, position, velocity, seen, accel, u, settings, start, items, rows[i], flags, u
            )
            status[b, i] = bits | TOOK_OVER | (UNCOVERED if bits & INFEASIBLE else 0)


#: Both passes, compiled once for one core and once for many: the loop's stage and
#: :func:`filter_commands` call them (inlined into every vehicle's and channel's loop, they
#: were compiled again with each, 10-25 s a loop on a clean cache).
filter_passes_serial, filter_passes_parallel = compile_twice(
    _filter_passes, f"filter_passes_{sources_digest((filter_agent_inline,), (__file__,))}"
)


@njit(cache=True, nogil=True, inline="always")
def safety_scratch(n_batch, n_agents):
    """The compiled loop's scratch for the filter: (work, step_bits, lists).

    ``work`` as :func:`_safety_stage` reads it (with the estimates of vehicles known from
    packets), ``step_bits`` (B, N) zero, and empty lists (the first stage builds them).

    Parameters
    ----------
    n_batch, n_agents : int
        The runs and the vehicles.
    """
    work = (
        np.empty((n_batch, n_agents, 2)),
        np.empty((n_batch, n_agents, 2)),
        np.empty((n_batch, n_agents, 2)),
        np.empty((n_agents, MAX_ROWS + 4, 3)),
        (np.empty((n_batch, n_agents, 2)), np.zeros((n_batch, n_agents), dtype=np.int64)),
        np.zeros((n_batch, n_agents), dtype=np.int64),
        (
            np.empty((n_batch, n_agents, 2)),
            np.empty((n_batch, n_agents, 2)),
            np.zeros((n_batch, n_agents)),
        ),
    )
    lists = (np.zeros((n_batch, n_agents + 1), dtype=np.int64), np.zeros(0, dtype=np.int64))
    return work, np.zeros((n_batch, n_agents), dtype=np.int64), lists


def _safety_stage(first, ex, ev, mx, mv, ma, u, settings, work, lists, step_bits, t, packets):
    """The filter as a stage of the compiled RK4 loop: u filtered in place; the lists back.

    Positions and velocities are the formation errors plus the formation's values; the
    neighbour lists are rebuilt (with a skin) on the first stage of a block and whenever
    some vehicle has moved half the skin since the last build. Vehicles known from packets
    are seen at their last packet's position moved on with its velocity to ``t``.

    Parameters
    ----------
    first : bool
        The block's first stage (no lists yet).
    ex, ev : (B, N, 2)
        The formation errors.
    mx, mv, ma : (1 or B, N, 2)
        The formation's values.
    u : (B, N, 2)
        The protocol's commands, filtered in place.
    settings : (12,)
        As :func:`filter_agent`.
    work : tuple
        (position, velocity, reference) (B, N, 2), rows (N, MAX_ROWS + 4, 3), the passes'
        scratch, the stage's bits (B, N) and the estimates (position, velocity, age):
        scratch.
    lists : tuple
        The current lists (start, items).
    step_bits : (B, N) int
        Each vehicle's status bits over the step, OR-ed in.
    t : float
        The stage time (s).
    packets : tuple
        Every vehicle's last packet: position, velocity (B, N, 2) and the time it was sent
        (N,) (:class:`shoal.sim.safety_packets.SafetyPackets`; read with ``messages``).
    """
    position, velocity, reference, rows, scratch, bits, estimate = work
    start, items = lists
    n_batch, n_agents = ex.shape[0], ex.shape[1]
    for b in range(n_batch):
        bm = b if mx.shape[0] > 1 else 0
        for i in prange(n_agents):
            for a in range(2):
                position[b, i, a] = ex[b, i, a] + mx[bm, i, a]
                velocity[b, i, a] = ev[b, i, a] + mv[bm, i, a]
    if first or moved_beyond(position, reference, 0.5 * settings[SKIN]):
        start, items = build_lists(position, settings[RANGE] + settings[SKIN], reference)
    if settings[MESSAGES] != 0.0:
        extrapolated(packets, t, estimate)
        seen = estimate
    else:
        seen = (position, velocity, estimate[2])
    FILTER_PASSES(position, velocity, seen, ma, u, settings, start, items, rows, scratch, bits)
    for b in range(n_batch):
        for i in prange(n_agents):
            step_bits[b, i] |= bits[b, i]
    return start, items


@njit(cache=True, nogil=True, inline="always")
def extrapolated(packets, t, estimate):
    """Each vehicle's last packet moved on with its velocity to ``t``, and its age, in place.

    Parameters
    ----------
    packets : tuple
        position, velocity (B, N, 2) and sent (N,), as :func:`_safety_stage` reads them.
    t : float
        Now (s).
    estimate : tuple
        position, velocity (B, N, 2) and age (B, N): receives the estimates.
    """
    held_p, held_v, sent = packets
    seen_p, seen_v, age = estimate
    for b in range(held_p.shape[0]):
        for j in prange(held_p.shape[1]):
            tau = max(t - sent[j], 0.0)
            age[b, j] = tau
            for a in range(2):
                seen_v[b, j, a] = held_v[b, j, a]
                seen_p[b, j, a] = held_p[b, j, a] + tau * held_v[b, j, a]


#: The stage compiled twice, each copy calling its own passes: every loop with a filter calls
#: it once a stage (a call per stage, not per vehicle), so its code compiles once, not
#: once per vehicle and channel.
safety_stage_serial, safety_stage_parallel = compile_twice(
    _safety_stage,
    f"safety_stage_{sources_digest((filter_agent_inline, build_lists, moved_beyond), (__file__,))}",
    variants={"FILTER_PASSES": (filter_passes_serial, filter_passes_parallel)},
)


@njit(cache=True, nogil=True, inline="always")
def count_step(step_bits, counts):
    """Add the step's runs with an uncovered pair, an overflow, to ``counts`` (B, 3); reset the bits.

    The counts: steps with an infeasible QP somewhere, with an overflow, with a pair of
    two infeasible vehicles (uncovered).

    Parameters
    ----------
    step_bits : (B, N) int
        The vehicles' status bits over the step.
    counts : (B, 3) int
        Steps with an infeasible QP, with an overflow, with an uncovered pair.
    """
    for b in range(step_bits.shape[0]):
        bits = 0
        for i in range(step_bits.shape[1]):
            bits |= step_bits[b, i]
            step_bits[b, i] = 0
        if bits & INFEASIBLE:
            counts[b, 0] += 1
        if bits & OVERFLOW:
            counts[b, 1] += 1
        if bits & UNCOVERED:
            counts[b, 2] += 1


def filter_commands(
    position: np.ndarray,
    velocity: np.ndarray,
    accel: np.ndarray,
    u: np.ndarray,
    settings: np.ndarray,
    seen: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The filtered commands and each vehicle's status bits, for (..., agent, 2) arrays.

    Any leading axes (time, runs) are flattened into one batch of independent fleets.

    Parameters
    ----------
    position, velocity, u : numpy.ndarray
        (..., agent, 2): states and nominal commands.
    accel : numpy.ndarray
        (..., agent, 2): the formation's accelerations m_i' (broadcast against ``u``).
    settings : numpy.ndarray
        (12,), see :class:`shoal.sim.safety.Safety`.
    seen : tuple of numpy.ndarray, optional
        With ``messages``: what the vehicles know of each other, the estimated positions
        and velocities (..., agent, 2) and the packets' ages (..., agent) (the leading axes
        as ``u``'s).
    """
    shape = u.shape
    n = shape[-2]
    flat = (-1, n, 2)
    p = np.array(np.broadcast_to(position, shape).reshape(flat), dtype=float)
    v = np.array(np.broadcast_to(velocity, shape).reshape(flat), dtype=float)
    a = np.array(np.broadcast_to(accel, shape).reshape(flat), dtype=float)
    out = np.array(u, dtype=float).reshape(flat)
    reference = np.empty_like(p)
    # known from packets, a vehicle keeps every one whose estimate is within range: the
    # lists (of true positions) reach past it by the skin, as the compiled loop's do
    reach = float(settings[RANGE]) + (float(settings[SKIN]) if seen is not None else 0.0)
    start, items = build_lists(p, reach, reference)
    status = np.zeros(out.shape[:2], dtype=np.int64)
    rows = np.empty((n, MAX_ROWS + 4, 3))
    settings = np.asarray(settings, dtype=float)
    if seen is None:
        known = (p, v, np.zeros(status.shape))
    else:
        known = (
            np.array(np.broadcast_to(seen[0], shape).reshape(flat), dtype=float),
            np.array(np.broadcast_to(seen[1], shape).reshape(flat), dtype=float),
            np.array(np.broadcast_to(seen[2], shape[:-1]).reshape(-1, n), dtype=float),
        )
    scratch = (np.empty_like(out), np.zeros(status.shape, dtype=np.int64))
    filter_passes_serial(p, v, known, a, out, settings, start, items, rows, scratch, status)
    return out.reshape(shape), status.reshape(shape[:-1])


__all__ = [
    "count_step",
    "extrapolated",
    "filter_commands",
    "filter_passes_parallel",
    "filter_passes_serial",
    "safety_scratch",
    "safety_stage_parallel",
    "safety_stage_serial",
]
