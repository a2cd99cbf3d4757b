"""The pairwise safety barrier of two double integrators, and the constraint it puts on each.

For two vehicles i, j with relative position dp = p_i - p_j, relative velocity dv, distance
d = |dp|, closing rate d' = dp.dv / d, each able to brake at ``limit`` along any line (the
pair at ``braking`` = the sum of the two), the barrier (Wang, Ames and Egerstedt 2017) is

    h = sqrt(2 braking (d - D)) + d'                                   (d >= D)

h >= 0 says the pair can still stop before the separation D by braking together. Keeping
dh/dt >= -gain h^3 keeps h >= 0 (docs/safety.md); written on the relative acceleration
da = a_i - a_j it is the linear constraint

    -n.da <= c,   c = gain h^3 + braking d' / sqrt(2 braking (d - D)) + (|dv|^2 - d'^2) / d,

n = dp / d, split between the two vehicles by their shares of the braking (half each for
equal limits), on their departures from the formation's accelerations (:func:`pair_row`).
A pair already closer than D is pushed
apart instead: -n.a_i <= -PUSH_FRACTION limit, which takes it out through d = D with
d' > 0, so into h > 0.

A vehicle that knows its neighbour only from a packet (``sensing = "messages"``) keeps,
instead, a row that holds for every relative state within (P, V) of its estimate
(:func:`robust_pair_row`): at the true state its share then holds too, and the two shares
still add up to the pair's constraint.

These are the formulas the filter (:mod:`shoal.sim.safety_filter`) and the design's
predictions use; written once, here, and compiled.
"""

from __future__ import annotations

import math

from numba import njit

#: The share of its limit a vehicle inside the separation pushes away with.
PUSH_FRACTION = 0.5
#: The smallest sqrt(2 braking (d - D)) the constraint divides by, as a fraction of D.
ROOT_FLOOR = 1e-9


@njit(cache=True, nogil=True, inline="always")
def barrier_value(distance_now, closing_rate, distance, braking):
    """The barrier: sqrt(2 braking (d - D)) + d' for d >= D, -sqrt(2 braking (D - d)) + d' below.

    The inside branch is a continuous extension (h < 0 there), used for reporting only.

    Parameters
    ----------
    distance_now : float
        d = |p_i - p_j| (m).
    closing_rate : float
        d' = (p_i - p_j).(v_i - v_j) / d (m/s; negative when closing).
    distance : float
        D, the separation kept (m).
    braking : float
        The pair's braking, the sum of the two limits (m/s^2).
    """
    gap = distance_now - distance
    if gap >= 0.0:
        return math.sqrt(2.0 * braking * gap) + closing_rate
    return -math.sqrt(-2.0 * braking * gap) + closing_rate


@njit(cache=True, nogil=True, inline="always")
def pair_row(dpx, dpy, dvx, dvy, mix, miy, mjx, mjy, distance, braking, gain, share, limit):
    """Vehicle i's share of the pair's barrier constraint, as a row a.u <= b with |a| = 1.

    Returns (ax, ay, b): the constraint on i's own acceleration u. The pair's constraint
    -n.(a_i - a_j) <= c is split on the vehicles' departures from their formation
    accelerations m_i', m_j' (which both know): writing a_i = m_i' + w_i, vehicle i keeps
    -n.w_i <= share (c + n.(m_i' - m_j')), so that the two shares add up to the pair's
    constraint and a fleet on its formation, its centre not accelerating, keeps each
    share with the slack share (gain h^3 + dh/dt) (docs/safety.md).

    Parameters
    ----------
    dpx, dpy, dvx, dvy : float
        p_i - p_j and v_i - v_j.
    mix, miy, mjx, mjy : float
        The formation accelerations m_i' and m_j' (m/s^2).
    distance : float
        D (m).
    braking : float
        The pair's braking (m/s^2).
    gain : float
        The class-K gain (s/m^2): dh/dt >= -gain h^3.
    share : float
        Vehicle i's share of the pair's constraint (its limit over the pair's braking).
    limit : float
        Vehicle i's own braking (m/s^2), for the push of a pair inside D.
    """
    d = math.sqrt(dpx * dpx + dpy * dpy)  # > 0: the caller separates coincident vehicles
    nx = dpx / d
    ny = dpy / d
    if d <= distance:
        return -nx, -ny, -PUSH_FRACTION * limit
    rate = nx * dvx + ny * dvy
    root = max(math.sqrt(2.0 * braking * (d - distance)), ROOT_FLOOR * distance)
    h = root + rate
    c = gain * h * h * h + braking * rate / root + (dvx * dvx + dvy * dvy - rate * rate) / d
    formation = nx * (mix - mjx) + ny * (miy - mjy)
    return -nx, -ny, share * (c + formation) - (nx * mix + ny * miy)


@njit(cache=True, nogil=True, inline="always")
def robust_pair_row(dpx, dpy, dvx, dvy, mix, miy, mjx, mjy, settings, spread_p, spread_v, reach_w):
    """Vehicle i's share of the pair's row, kept for every state within (P, V) of the estimate.

    The true relative position lies within P of dp and the true relative velocity within V
    of dv. With d = |dp|, theta = min(2, 2 P / d) bounds |n_true - n|, so the closing rate
    lies within R = V + theta |dv| of d' = n.dv, the sideways speed |dv_perp| within R, the
    distance within [d - P, d + P]. Each term of c (:func:`pair_row`) is bounded below over
    that set: gain h^3 by its value at root(d - P) + d' - R; braking d' / root at the
    extreme corner; |dv_perp|^2 / d by max(0, |dv_perp| - R)^2 / (d + P). The direction's
    error costs theta |w_i| <= theta W on the left and theta |m_i' - m_j'| on the right:

        -n.u <= share (c_low + n.dm - theta |dm|) - theta W - n.m_i'

    (docs/safety.md, "Known from packets"). With P = V = 0 it is :func:`pair_row`'s row (to
    rounding). An estimate within D itself gets the push row.

    Parameters
    ----------
    dpx, dpy, dvx, dvy, mix, miy, mjx, mjy : float
        As :func:`pair_row`, from the estimate of j.
    settings : (12,) array
        :class:`shoal.sim.safety.Safety`'s: distance, braking, gain, share and limit are read.
    spread_p, spread_v : float
        P and V (m, m/s): how far the truth can be from the estimate.
    reach_w : float
        W (m/s^2): a bound on |u_i - m_i'| (the command's box and the formation's
        acceleration).
    """
    distance, braking, gain = settings[0], settings[1], settings[2]
    share, limit = settings[3], settings[4]
    d = math.sqrt(dpx * dpx + dpy * dpy)
    nx = dpx / d
    ny = dpy / d
    if d <= distance:
        return -nx, -ny, -PUSH_FRACTION * limit
    rate = nx * dvx + ny * dvy
    speed2 = dvx * dvx + dvy * dvy
    theta = min(2.0, 2.0 * spread_p / d)
    spread = spread_v + theta * math.sqrt(speed2)
    floor = ROOT_FLOOR * distance
    root_low = max(math.sqrt(2.0 * braking * max(d - spread_p - distance, 0.0)), floor)
    root_high = max(math.sqrt(2.0 * braking * (d + spread_p - distance)), floor)
    rate_low = rate - spread
    h = root_low + rate_low
    closing = braking * rate_low / (root_low if rate_low < 0.0 else root_high)
    side = max(math.sqrt(max(speed2 - rate * rate, 0.0)) - spread, 0.0)
    c = gain * h * h * h + closing + side * side / (d + spread_p)
    dmx, dmy = mix - mjx, miy - mjy
    formation = nx * dmx + ny * dmy - theta * math.sqrt(dmx * dmx + dmy * dmy)
    return -nx, -ny, share * (c + formation) - theta * reach_w - (nx * mix + ny * miy)


@njit(cache=True, nogil=True)
def pair_closing_rhs(distance_now, closing_rate, distance, braking, gain):
    """The d'' of a pair held on its barrier (the constraint active): for predictions.

    From dh/dt = -gain h^3 with d'' = n.da + (|dv|^2 - d'^2) / d and no sideways motion
    (|dv| = |d'|): d'' = -gain h^3 - braking d' / sqrt(2 braking (d - D)).

    Parameters
    ----------
    distance_now, closing_rate : float
        d (m) and d' (m/s).
    distance, braking, gain : float
        D, the pair's braking and the gain, as in :func:`pair_row`.
    """
    root = max(math.sqrt(2.0 * braking * (distance_now - distance)), ROOT_FLOOR * distance)
    h = root + closing_rate
    return -gain * h * h * h - braking * closing_rate / root


__all__ = ["PUSH_FRACTION", "barrier_value", "pair_closing_rhs", "pair_row", "robust_pair_row"]
