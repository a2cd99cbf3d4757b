"""The safety filter over a fleet: each vehicle's command changed as little as keeps every pair safe.

Per vehicle i, from the positions and velocities it senses (every vehicle within the
sensing range, as a ranging sonar gives them):

    min |u - u_nominal|^2   s.t.   -n_ij.u <= share c_ij  (each sensed j, :mod:`shoal.certify.barrier`)
                                   |u_x|, |u_y| <= limit   (the braking it may count on)

solved exactly (:mod:`shoal.sim.safety_qp`); an infeasible QP takes the braking that
maximises the worst pair row, and is counted. The neighbour search is a uniform grid with a
skin (:mod:`shoal.sim.safety_neighbours`). Pair rows already implied by the box are left
out; at most :data:`MAX_ROWS` pair rows are kept per vehicle (the tightest), and a vehicle
with more is counted as an overflow.

The same kernel runs in the compiled RK4 loop (a stage between the protocol and the
vehicle) and on numpy arrays (:func:`filter_commands`, for the numpy integrators and for
the outputs).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from shoal.certify.barrier import pair_row
from shoal.sim.safety_neighbours import build_lists, moved_beyond
from shoal.sim.safety_qp import best_braking, solve_qp

#: Pair rows kept per vehicle (the four box rows come on top).
MAX_ROWS = 24
#: Status bits of a vehicle at a stage.
MOVED, INFEASIBLE, OVERFLOW = 1, 2, 4
#: The settings array's entries.
DISTANCE, BRAKING, GAIN, SHARE, LIMIT, RANGE, SKIN, CLIP = range(8)
#: Without the box, pair rows whose slack at the nominal command passes this many pair
#: brakings are left out (a correction that large is counted as an overflow).
KEEP_SLACK = 2.0


@njit(cache=True, nogil=True, inline="always")
def collect_rows(b, i, position, velocity, accel, u0x, u0y, settings, start, items, rows, keep):
    """Vehicle i's QP rows into ``rows``: the box (with ``settings[CLIP]``) then pair rows.

    A pair row is left out when the box implies it, or (without the box) when its slack at
    the nominal command is at least ``keep``; past :data:`MAX_ROWS` pair rows the tightest
    at the nominal command are kept. Returns (rows used, the first pair row, overflowed).

    Parameters
    ----------
    b, i : int
        The run and the vehicle.
    position, velocity : (B, N, 2)
        What it senses.
    accel : (1 or B, N, 2)
        The formation's accelerations m_i' (known to every vehicle).
    u0x, u0y : float
        Its nominal command.
    settings : (8,)
        As :func:`filter_agent`.
    start, items : arrays
        The neighbour lists.
    rows : (MAX_ROWS + 4, 3)
        Receives the rows.
    keep : float
        The slack past which a row is left out without the box (m/s^2; inf keeps all).
    """
    distance, braking, gain = settings[DISTANCE], settings[BRAKING], settings[GAIN]
    share, limit, reach = settings[SHARE], settings[LIMIT], settings[RANGE]
    clip = settings[CLIP] != 0.0
    first = 4 if clip else 0
    for k in range(first):  # the box: +-x <= limit, +-y <= limit
        rows[k, 0] = 1.0 if k == 0 else (-1.0 if k == 1 else 0.0)
        rows[k, 1] = 1.0 if k == 2 else (-1.0 if k == 3 else 0.0)
        rows[k, 2] = limit
    m = first
    overflow = False
    px, py = position[b, i, 0], position[b, i, 1]
    bm = b if accel.shape[0] > 1 else 0
    for e in range(start[b, i], start[b, i + 1]):
        j = items[e]
        dpx = px - position[b, j, 0]
        dpy = py - position[b, j, 1]
        d2 = dpx * dpx + dpy * dpy
        if d2 > reach * reach:
            continue
        if d2 == 0.0:  # coincident: the two are pushed apart along x, opposite ways
            dpx = 1e-9 * distance if i > j else -1e-9 * distance
        dvx = velocity[b, i, 0] - velocity[b, j, 0]
        dvy = velocity[b, i, 1] - velocity[b, j, 1]
        ax, ay, c = pair_row(
            dpx,
            dpy,
            dvx,
            dvy,
            accel[bm, i, 0],
            accel[bm, i, 1],
            accel[bm, j, 0],
            accel[bm, j, 1],
            distance,
            braking,
            gain,
            share,
            limit,
        )
        slack = c - ax * u0x - ay * u0y
        if (clip and c >= (abs(ax) + abs(ay)) * limit) or (not clip and slack >= keep):
            continue  # it cannot bind
        if m < rows.shape[0]:
            rows[m, 0], rows[m, 1], rows[m, 2] = ax, ay, c
            m += 1
            continue
        overflow = True  # keep the tightest rows at the nominal command
        loosest = first
        widest = -np.inf
        for k in range(first, m):
            here = rows[k, 2] - rows[k, 0] * u0x - rows[k, 1] * u0y
            if here > widest:
                loosest, widest = k, here
        if slack < widest:
            rows[loosest, 0], rows[loosest, 1], rows[loosest, 2] = ax, ay, c
    return m, first, overflow


@njit(cache=True, nogil=True)
def filter_agent(b, i, position, velocity, accel, u, settings, start, items, rows):
    """Filter vehicle i of run b in place (u[b, i]); returns its status bits.

    Without the box (``settings[CLIP]`` = 0) the rows whose slack at the nominal command
    passes :data:`KEEP_SLACK` pair brakings are left out at first; a correction that large
    could break one of them, so the QP is then solved again with every sensed row.

    Parameters
    ----------
    b, i : int
        The run and the vehicle.
    position, velocity : (B, N, 2)
        What it senses (its own and the others' current states).
    accel : (1 or B, N, 2)
        The formation's accelerations m_i'.
    u : (B, N, 2)
        The nominal commands; vehicle i's is replaced by the filtered one.
    settings : (8,)
        distance, braking, gain, share, limit, range, skin, clip (the module's indices).
    start, items : arrays
        The neighbour lists (:func:`shoal.sim.safety_neighbours.build_lists`).
    rows : (MAX_ROWS + 4, 3)
        Scratch for the QP's rows.
    """
    px, py = position[b, i, 0], position[b, i, 1]
    if not (np.isfinite(px) and np.isfinite(py)):
        return 0
    u0x, u0y = u[b, i, 0], u[b, i, 1]
    keep = KEEP_SLACK * settings[BRAKING]
    out = u[b, i]
    for _attempt in range(2):
        m, first, overflow = collect_rows(
            b, i, position, velocity, accel, u0x, u0y, settings, start, items, rows, keep
        )
        status = OVERFLOW if overflow else 0
        if m == 0:
            return status
        solved = solve_qp(rows, m, u0x, u0y, out)
        if solved == 2:
            if first == 4:
                best_braking(rows, 4, m, 0.0, 0.0, settings[LIMIT], out)
            else:
                best_braking(rows, 0, m, u0x, u0y, KEEP_SLACK * settings[BRAKING], out)
            return status | MOVED | INFEASIBLE
        if first == 4 or (out[0] - u0x) ** 2 + (out[1] - u0y) ** 2 < keep * keep:
            break
        keep = np.inf  # a large correction: solve again with every sensed row
        out[0], out[1] = u0x, u0y
    return status | (MOVED if solved == 1 else 0)


@njit(cache=True, nogil=True)
def filter_fleet(position, velocity, accel, u, settings, start, items, rows, status):
    """Filter every vehicle of every run, in place; status (B, N) receives each one's bits.

    Parameters
    ----------
    position, velocity, u : (B, N, 2)
        What each vehicle senses, and the nominal commands (replaced).
    accel : (1 or B, N, 2)
        The formation's accelerations.
    settings : (8,)
        As :func:`filter_agent`.
    start, items : arrays
        The neighbour lists.
    rows : (N, MAX_ROWS + 4, 3)
        Scratch, a block of rows per vehicle.
    status : (B, N) int
        Receives the status bits.
    """
    for b in range(position.shape[0]):
        for i in prange(position.shape[1]):
            status[b, i] = filter_agent(
                b, i, position, velocity, accel, u, settings, start, items, rows[i]
            )


@njit(cache=True, nogil=True, inline="always")
def safety_scratch(n_batch, n_agents):
    """The compiled loop's scratch for the filter: (work, step_bits, lists).

    ``work`` as :func:`safety_stage` reads it, ``step_bits`` (B, N) zero, and empty lists
    (the first stage builds them).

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
    )
    lists = (np.zeros((n_batch, n_agents + 1), dtype=np.int64), np.zeros(0, dtype=np.int64))
    return work, np.zeros((n_batch, n_agents), dtype=np.int64), lists


@njit(cache=True, nogil=True, inline="always")
def safety_stage(first, ex, ev, mx, mv, ma, u, settings, work, lists, step_bits):
    """The filter as a stage of the compiled RK4 loop: u filtered in place; the lists back.

    Positions and velocities are the formation errors plus the formation's values; the
    neighbour lists are rebuilt (with a skin) on the first stage of a block and whenever
    some vehicle has moved half the skin since the last build.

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
    settings : (8,)
        As :func:`filter_agent`.
    work : tuple
        (position, velocity, reference) (B, N, 2) and rows (N, MAX_ROWS + 4, 3): scratch.
    lists : tuple
        The current lists (start, items).
    step_bits : (B, N) int
        Each vehicle's status bits over the step, OR-ed in.
    """
    position, velocity, reference, rows = work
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
    for b in range(n_batch):
        for i in prange(n_agents):
            step_bits[b, i] |= filter_agent(
                b, i, position, velocity, ma, u, settings, start, items, rows[i]
            )
    return start, items


@njit(cache=True, nogil=True, inline="always")
def count_step(step_bits, counts):
    """Add the step's infeasible and overflowing runs to ``counts`` (B, 2); reset the bits.

    Parameters
    ----------
    step_bits : (B, N) int
        The vehicles' status bits over the step.
    counts : (B, 2) int
        Steps with an infeasible QP, with an overflow.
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


def filter_commands(
    position: np.ndarray,
    velocity: np.ndarray,
    accel: np.ndarray,
    u: np.ndarray,
    settings: np.ndarray,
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
        (8,), see :class:`shoal.sim.safety.Safety`.
    """
    shape = u.shape
    n = shape[-2]
    flat = (-1, n, 2)
    p = np.ascontiguousarray(np.broadcast_to(position, shape).reshape(flat), dtype=float)
    v = np.ascontiguousarray(np.broadcast_to(velocity, shape).reshape(flat), dtype=float)
    a = np.ascontiguousarray(np.broadcast_to(accel, shape).reshape(flat), dtype=float)
    out = np.array(u, dtype=float).reshape(flat)
    reference = np.empty_like(p)
    start, items = build_lists(p, float(settings[RANGE]), reference)
    status = np.zeros(out.shape[:2], dtype=np.int64)
    rows = np.empty((n, MAX_ROWS + 4, 3))
    filter_fleet(p, v, a, out, np.asarray(settings, dtype=float), start, items, rows, status)
    return out.reshape(shape), status.reshape(shape[:-1])


__all__ = [
    "INFEASIBLE",
    "MAX_ROWS",
    "MOVED",
    "OVERFLOW",
    "collect_rows",
    "count_step",
    "filter_agent",
    "filter_commands",
    "filter_fleet",
    "safety_scratch",
    "safety_stage",
]
