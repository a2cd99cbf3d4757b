"""One vehicle's safety filter: its QP rows from what it senses, solved (docs/safety.md).

Vehicle i keeps, for each vehicle j within its sensing range, its share of the pair's
barrier constraint (:func:`shoal.certify.barrier.pair_row`), and a box: its command stays
within |u - c| <= w per axis, where (with ``limit_command``) c = 0 and w = the acceleration
limit, and otherwise c = u_nominal and w = max(|u_nominal|) + the limit (the filter changes
a command by at most its own size plus the braking). The QP is solved exactly
(:mod:`shoal.sim.safety_qp`); an infeasible one takes, of the accelerations in the box
that maximise its worst pair row, the one closest to its nominal command. A vehicle whose neighbour j could not keep its own share may take the
pair's whole constraint over, given j's command (:func:`collect_rows`'s ``flags``): the
fleet's second pass (:mod:`shoal.sim.safety_filter`). A vehicle that knows its neighbours
from packets (``messages``) reads their estimates and ages instead of their states, and
keeps :func:`shoal.certify.barrier.robust_pair_row`'s rows.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from shoal.certify.barrier import pair_row, robust_pair_row
from shoal.sim.loop_compiler import compile_twice, sources_digest
from shoal.sim.safety_qp import best_braking, solve_qp

#: Pair rows kept per vehicle (the four box rows come on top).
MAX_ROWS = 24
#: Status bits of a vehicle at a stage: its command changed; its QP was infeasible; it
#: sensed more pair rows than it keeps; a pair of two infeasible vehicles nobody covered;
#: it took over the pairs of an infeasible neighbour (the second pass).
MOVED, INFEASIBLE, OVERFLOW, UNCOVERED, TOOK_OVER = 1, 2, 4, 8, 16
#: The settings array's entries (:meth:`shoal.sim.safety.Safety.settings`).
(
    DISTANCE,
    BRAKING,
    GAIN,
    SHARE,
    LIMIT,
    RANGE,
    SKIN,
    CLIP,
    MESSAGES,
    ACCEL,
    PACKET_P,
    PACKET_V,
) = range(12)
#: The fallback's worst slack is given up by this much (relative) to stay strictly feasible.
FALLBACK_GIVE = 1e-12


@njit(cache=True, nogil=True, inline="always")
def command_box(u0x, u0y, settings):
    """The box of vehicle i's command: (centre x, centre y, half-width) (module docstring).

    Parameters
    ----------
    u0x, u0y : float
        Its nominal command.
    settings : (12,)
        As :func:`filter_agent`.
    """
    if settings[CLIP] != 0.0:
        return 0.0, 0.0, settings[LIMIT]
    return u0x, u0y, max(abs(u0x), abs(u0y)) + settings[LIMIT]


@njit(cache=True, nogil=True, inline="always")
def packet_spread(settings, tau):
    """(P, V): how far a neighbour known from a packet ``tau`` s old can be from its estimate.

    The packet's own error (zero for the engine's exact packets: x + 0.0 is x), grown by its
    velocity's over the age, and what the neighbour can have done since at |a| <= the box's
    corner. A neighbour is kept out to R + P, so that every pair truly within R has its row.

    Parameters
    ----------
    settings : (12,)
        As :func:`filter_agent`.
    tau : float
        The packet's age (s).
    """
    bound = settings[ACCEL]
    spread_p = settings[PACKET_P] + settings[PACKET_V] * tau + 0.5 * bound * tau * tau
    return spread_p, settings[PACKET_V] + bound * tau


@njit(cache=True, nogil=True, inline="always")
def collect_rows(
    b, i, position, velocity, seen, accel, u0x, u0y, settings, start, items, rows, flags, current
):
    """Vehicle i's QP rows into ``rows``: its box's four, then its pair rows.

    A pair row the box implies is left out; past :data:`MAX_ROWS` pair rows the tightest
    at the nominal command are kept. For a neighbour j flagged infeasible (``flags``) and
    farther than D, the row is the pair's whole constraint given j's command:
    -n.a_i <= c - n.a_j (the takeover). Returns (rows used, overflowed).

    Parameters
    ----------
    b, i : int
        The run and the vehicle.
    position, velocity : (B, N, 2)
        The states: its own is read (and, sensing by range, the others').
    seen : tuple
        (position, velocity (B, N, 2), age (B, N)): what it knows of the others (their
        estimates and how old their packets are; ``position``, ``velocity`` and zeros
        when it senses them by range).
    accel : (1 or B, N, 2)
        The formation's accelerations m_i' (known to every vehicle).
    u0x, u0y : float
        Its nominal command.
    settings : (12,)
        As :func:`filter_agent`.
    start, items : arrays
        The neighbour lists.
    rows : (MAX_ROWS + 4, 3)
        Receives the rows.
    flags : (B, N) int
        The first pass's status bits (zeros in the first pass).
    current : (B, N, 2)
        The first pass's commands (read for flagged neighbours only).
    """
    distance, braking, gain = settings[DISTANCE], settings[BRAKING], settings[GAIN]
    share, limit, reach = settings[SHARE], settings[LIMIT], settings[RANGE]
    seen_p, seen_v, age = seen
    messages, bound = settings[MESSAGES] != 0.0, settings[ACCEL]
    cx, cy, width = command_box(u0x, u0y, settings)
    for k in range(4):  # +-x <= , +-y <= : the box around (cx, cy)
        sx = 1.0 if k == 0 else (-1.0 if k == 1 else 0.0)
        sy = 1.0 if k == 2 else (-1.0 if k == 3 else 0.0)
        rows[k, 0], rows[k, 1], rows[k, 2] = sx, sy, width + sx * cx + sy * cy
    m = 4
    overflow = False
    px, py = position[b, i, 0], position[b, i, 1]
    bm = b if accel.shape[0] > 1 else 0
    for e in range(start[b, i], start[b, i + 1]):
        j = items[e]
        dpx = px - seen_p[b, j, 0]
        dpy = py - seen_p[b, j, 1]
        d2 = dpx * dpx + dpy * dpy
        spread_p, spread_v = packet_spread(settings, age[b, j]) if messages else (0.0, 0.0)
        far = reach + spread_p  # j may be P nearer than its estimate (P = 0 by range)
        if d2 > far * far:
            continue
        if d2 == 0.0:  # coincident: the two are pushed apart along x, opposite ways
            dpx = 1e-9 * distance if i > j else -1e-9 * distance
        dvx = velocity[b, i, 0] - seen_v[b, j, 0]
        dvy = velocity[b, i, 1] - seen_v[b, j, 1]
        mi, mj = accel[bm, i], accel[bm, j]
        if messages:  # what j can have done since its packet, at most |a_j| <= bound
            ax, ay, c = robust_pair_row(
                dpx,
                dpy,
                dvx,
                dvy,
                mi[0],
                mi[1],
                mj[0],
                mj[1],
                settings,
                spread_p,
                spread_v,
                bound + np.sqrt(mi[0] * mi[0] + mi[1] * mi[1]),
            )
        elif flags[b, j] & INFEASIBLE and d2 > distance * distance:
            ax, ay, c = pair_row(
                dpx, dpy, dvx, dvy, 0.0, 0.0, 0.0, 0.0, distance, braking, gain, 1.0, limit
            )
            c += ax * current[b, j, 0] + ay * current[b, j, 1]
        else:
            ax, ay, c = pair_row(
                dpx,
                dpy,
                dvx,
                dvy,
                mi[0],
                mi[1],
                mj[0],
                mj[1],
                distance,
                braking,
                gain,
                share,
                limit,
            )
        if c >= ax * cx + ay * cy + (abs(ax) + abs(ay)) * width:
            continue  # the box keeps it
        if m < rows.shape[0]:
            rows[m, 0], rows[m, 1], rows[m, 2] = ax, ay, c
            m += 1
            continue
        overflow = True  # keep the tightest rows at the nominal command
        loosest = 4
        widest = -np.inf
        for k in range(4, m):
            here = rows[k, 2] - rows[k, 0] * u0x - rows[k, 1] * u0y
            if here > widest:
                loosest, widest = k, here
        if c - ax * u0x - ay * u0y < widest:
            rows[loosest, 0], rows[loosest, 1], rows[loosest, 2] = ax, ay, c
    return m, overflow


def _filter_agent(
    b, i, position, velocity, seen, accel, u, settings, start, items, rows, flags, current
):
    """Filter vehicle i of run b in place (u[b, i]); returns its status bits.

    An infeasible QP maximises the worst pair row over the box
    (:func:`shoal.sim.safety_qp.best_braking`), then takes the point closest to the nominal
    command among those that reach it (the QP again, every pair row given up to that worst
    slack).

    Parameters
    ----------
    b, i : int
        The run and the vehicle.
    position, velocity : (B, N, 2)
        The current states (its own and, sensing by range, the others').
    seen : tuple
        As :func:`collect_rows`.
    accel : (1 or B, N, 2)
        The formation's accelerations m_i'.
    u : (B, N, 2)
        The nominal commands; vehicle i's is replaced by the filtered one.
    settings : (12,)
        distance, braking, gain, share, limit, range, skin, clip, messages, the acceleration
        bound (the module's indices).
    start, items : arrays
        The neighbour lists (:func:`shoal.sim.safety_neighbours.build_lists`).
    rows : (MAX_ROWS + 4, 3)
        Scratch for the QP's rows.
    flags, current : arrays
        As :func:`collect_rows`.
    """
    px, py = position[b, i, 0], position[b, i, 1]
    if not (np.isfinite(px) and np.isfinite(py)):
        return 0
    u0x, u0y = u[b, i, 0], u[b, i, 1]
    m, overflow = collect_rows(
        b,
        i,
        position,
        velocity,
        seen,
        accel,
        u0x,
        u0y,
        settings,
        start,
        items,
        rows,
        flags,
        current,
    )
    status = OVERFLOW if overflow else 0
    out = u[b, i]
    solved = solve_qp(rows, m, u0x, u0y, out)
    if solved != 2:
        return status | (MOVED if solved == 1 else 0)
    cx, cy, width = command_box(u0x, u0y, settings)
    worst = best_braking(rows, 4, m, cx, cy, width, out)
    give = worst - FALLBACK_GIVE * (1.0 + abs(worst))
    for k in range(4, m):  # every pair row given up to the best worst slack
        rows[k, 2] -= give
    if solve_qp(rows, m, u0x, u0y, out) == 2:  # rounding: keep best_braking's point
        best_braking(rows, 4, m, cx, cy, width, out)
    for k in range(4, m):
        rows[k, 2] += give
    return status | MOVED | INFEASIBLE


#: :func:`_filter_agent` compiled under a name that changes with every file it calls into
#: (numba keys a cached function by its own file only: a changed barrier or QP would
#: otherwise load a stale machine code), for callers in Python (a vehicle's own filter).
filter_agent = compile_twice(
    _filter_agent,
    f"filter_agent_{sources_digest((pair_row, robust_pair_row, solve_qp, best_braking), (__file__,))}",
)[0]
#: The same function inlined into the fleet's passes (a call per vehicle would pass a
#: dozen arrays: about 160 ns of a vehicle's 290 with eight pairs, measured); the loops
#: that inline it are named by the digest of every file it reads.
filter_agent_inline = njit(nogil=True, inline="always")(_filter_agent)


__all__ = [
    "ACCEL",
    "CLIP",
    "INFEASIBLE",
    "MAX_ROWS",
    "MESSAGES",
    "MOVED",
    "OVERFLOW",
    "TOOK_OVER",
    "UNCOVERED",
    "collect_rows",
    "command_box",
    "filter_agent",
    "filter_agent_inline",
]
