"""The safety filter's small QP, solved exactly: min |u - u0|^2 subject to rows a.u <= b in the plane.

Every row has |a| = 1. The problem is strictly convex, so its solution is its unique KKT
point, and in the plane that point has at most two constraints it needs (by Caratheodory,
u0 - u lies in a cone spanned by two active normals). The solver enumerates: u0 itself;
u0 projected on one row that u0 breaks; the corner of two rows whose multipliers are
non-negative. The first candidate that keeps every row is the solution, exact up to
the rounding of a 2 x 2 solve: no iteration, no tolerance to tune beyond the feasibility
slack :data:`FEASIBLE_SLACK` (relative).

When no candidate keeps every row the QP is infeasible (the box of the acceleration limit
cannot meet every pair's constraint at once); :func:`best_braking` then returns the
acceleration in the box that maximises the worst slack over the pair rows (an LP in the
plane, solved by enumerating the vertices of its arrangement).
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: A row holds at u when a.u <= b + FEASIBLE_SLACK (1 + |b|).
FEASIBLE_SLACK = 1e-12
#: Two rows whose normals' cross product is below this are parallel (no corner).
PARALLEL = 1e-12


@njit(cache=True, nogil=True, inline="always")
def keeps_rows(rows, m, ux, uy):
    """Whether u = (ux, uy) keeps rows[:m] (each a.u <= b, with the relative slack).

    Parameters
    ----------
    rows : (K, 3)
        Rows [ax, ay, b].
    m : int
        How many are in use.
    ux, uy : float
        The point.
    """
    for k in range(m):
        if rows[k, 0] * ux + rows[k, 1] * uy > rows[k, 2] + FEASIBLE_SLACK * (
            1.0 + abs(rows[k, 2])
        ):
            return False
    return True


@njit(cache=True, nogil=True)
def solve_qp(rows, m, u0x, u0y, out):
    """Solve min |u - u0|^2 s.t. rows[:m]; the solution into out[0:2]. Returns the status.

    0: u0 keeps every row (out = u0); 1: the filter moved u0; 2: infeasible (out untouched).

    Parameters
    ----------
    rows : (K, 3)
        Unit rows [ax, ay, b].
    m : int
        How many are in use.
    u0x, u0y : float
        The nominal command.
    out : (2,)
        Receives the solution.
    """
    if keeps_rows(rows, m, u0x, u0y):
        out[0] = u0x
        out[1] = u0y
        return 0
    for k in range(m):  # one active row: the projection, its multiplier the violation
        excess = rows[k, 0] * u0x + rows[k, 1] * u0y - rows[k, 2]
        if excess <= 0.0:
            continue
        ux = u0x - excess * rows[k, 0]
        uy = u0y - excess * rows[k, 1]
        if keeps_rows(rows, m, ux, uy):
            out[0] = ux
            out[1] = uy
            return 1
    for k in range(m):  # two active rows: their corner, with non-negative multipliers
        a1, b1, c1 = rows[k, 0], rows[k, 1], rows[k, 2]
        for j in range(k + 1, m):
            a2, b2, c2 = rows[j, 0], rows[j, 1], rows[j, 2]
            det = a1 * b2 - a2 * b1
            if abs(det) < PARALLEL:
                continue
            ux = (c1 * b2 - c2 * b1) / det
            uy = (a1 * c2 - a2 * c1) / det
            rx = u0x - ux
            ry = u0y - uy
            scale = FEASIBLE_SLACK * (1.0 + abs(rx) + abs(ry))
            if (rx * b2 - a2 * ry) / det < -scale or (a1 * ry - b1 * rx) / det < -scale:
                continue
            if keeps_rows(rows, m, ux, uy):
                out[0] = ux
                out[1] = uy
                return 1
    return 2


@njit(cache=True, nogil=True, inline="always")
def worst_slack(rows, first, m, ux, uy):
    """The least b - a.u over rows[first:m]: the tightest pair row's slack at u.

    Parameters
    ----------
    rows : (K, 3)
        Unit rows.
    first, m : int
        The pair rows are rows[first:m].
    ux, uy : float
        The point.
    """
    worst = np.inf
    for k in range(first, m):
        worst = min(worst, rows[k, 2] - rows[k, 0] * ux - rows[k, 1] * uy)
    return worst


@njit(cache=True, nogil=True)
def best_braking(rows, first, m, cx, cy, limit, out):
    """The u in the box |u_x - cx|, |u_y - cy| <= limit that maximises the worst slack of rows[first:m].

    The worst slack is concave and piecewise linear; its maximum over the box is at a
    vertex of the arrangement: a box corner, where two rows' slacks are equal on a box
    edge, or where three rows' slacks are equal. All are tried (O(m^4), run only when the
    QP is infeasible). Returns the worst slack there; the point into out[0:2].

    Parameters
    ----------
    rows : (K, 3)
        Unit rows; rows[first:m] are the pair rows.
    first, m : int
        The pair rows' range.
    cx, cy : float
        The box's centre (m/s^2).
    limit : float
        The box's half-width (m/s^2).
    out : (2,)
        Receives the point.
    """
    for k in range(first, m):  # in the box's own coordinates: a.(u - c) <= b - a.c
        rows[k, 2] -= rows[k, 0] * cx + rows[k, 1] * cy
    best = -np.inf
    edge = 1.0 + 1e-12
    for sx in (-1.0, 1.0):
        for sy in (-1.0, 1.0):
            value = worst_slack(rows, first, m, sx * limit, sy * limit)
            if value > best:
                best = value
                out[0] = sx * limit
                out[1] = sy * limit
    for k in range(first, m):
        for j in range(k + 1, m):
            # slack_k = slack_j: (a_j - a_k).u = b_j - b_k
            px = rows[j, 0] - rows[k, 0]
            py = rows[j, 1] - rows[k, 1]
            q = rows[j, 2] - rows[k, 2]
            for fixed in (-limit, limit):  # on the box's four edges: x, then y, held
                for axis in range(2):
                    along = py if axis == 0 else px  # the free coordinate's coefficient
                    if abs(along) <= PARALLEL:
                        continue
                    free = (q - (px if axis == 0 else py) * fixed) / along
                    if abs(free) > limit * edge:
                        continue
                    ux, uy = (fixed, free) if axis == 0 else (free, fixed)
                    value = worst_slack(rows, first, m, ux, uy)
                    if value > best:
                        best = value
                        out[0] = ux
                        out[1] = uy
            for n in range(j + 1, m):  # slack_k = slack_j = slack_n
                rx = rows[n, 0] - rows[k, 0]
                ry = rows[n, 1] - rows[k, 1]
                r = rows[n, 2] - rows[k, 2]
                det = px * ry - py * rx
                if abs(det) < PARALLEL:
                    continue
                ux = (q * ry - py * r) / det
                uy = (px * r - q * rx) / det
                if abs(ux) <= limit * edge and abs(uy) <= limit * edge:
                    value = worst_slack(rows, first, m, ux, uy)
                    if value > best:
                        best = value
                        out[0] = ux
                        out[1] = uy
    for k in range(first, m):
        rows[k, 2] += rows[k, 0] * cx + rows[k, 1] * cy
    out[0] += cx
    out[1] += cy
    return best


__all__ = ["FEASIBLE_SLACK", "best_braking", "keeps_rows", "solve_qp", "worst_slack"]
