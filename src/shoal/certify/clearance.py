"""The formation's own clearance: how close its offsets m_i(t) bring two vehicles, and when.

A safety filter that must keep vehicles D apart can leave the formation alone only if the
formation itself keeps them farther than that: the clearance is min over t in [0, T] of
min_{i != j} |m_ix(t) - m_jx(t)|, with the pair and the time. It is found on a grid of
:data:`CLEARANCE_SAMPLES` times (a k-d tree per time, O(N log N)), then refined on the
closest pair between the grid's neighbours of its time by a bounded scalar search. The
same samples give the formation's largest speed and its largest acceleration per axis
(what the filter's box must leave free for the formation to be kept).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy.optimize import minimize_scalar
from scipy.spatial import cKDTree

from shoal.certify.barrier import pair_row
from shoal.errors import ScenarioError
from shoal.formation.base import Formation

#: Times the formation is sampled at over the run.
CLEARANCE_SAMPLES = 2001
#: Agent-samples the clearance may cost (memory and time are O(agents x samples)).
CLEARANCE_WORK_LIMIT = 50_000_000
#: Pair-samples the barrier slack may cost (pairs within range at t = 0 x samples).
SLACK_WORK_LIMIT = 200_000_000


@dataclass(frozen=True)
class Clearance:
    """What the formation needs of a safety filter.

    Attributes
    ----------
    distance : float
        The least distance between two vehicles' formation positions over the run (m).
    pair : tuple of int
        That pair (0-based, lower first).
    time : float
        When (s).
    peak_speed : float
        The largest |m_iv(t)| (m/s).
    peak_acceleration : float
        The largest |m_iv'(t)| on one axis (m/s^2).
    """

    distance: float
    pair: tuple[int, int]
    time: float
    peak_speed: float
    peak_acceleration: float


def formation_clearance(formation: Formation, duration: float) -> Clearance:
    """The formation's clearance over [0, duration] (module docstring).

    Parameters
    ----------
    formation : Formation
        The formation (planar or not; distances in its own axes).
    duration : float
        The run's length (s).

    Raises
    ------
    ScenarioError
        When the sampling would pass :data:`CLEARANCE_WORK_LIMIT` agent-samples (named
        with the figure), or the fleet has a single vehicle.
    """
    n = formation.n_agents
    if n < 2:
        raise ScenarioError("safety", "a fleet of one vehicle has no pair to keep apart")
    if n * CLEARANCE_SAMPLES > CLEARANCE_WORK_LIMIT:
        raise ScenarioError(
            "safety",
            f"the formation's clearance needs {n} agents x {CLEARANCE_SAMPLES} times = "
            f"{n * CLEARANCE_SAMPLES:.3g} agent-samples, above {CLEARANCE_WORK_LIMIT:.3g}",
        )
    times = np.linspace(0.0, duration, CLEARANCE_SAMPLES)
    best, where, pair = np.inf, 0, (0, 1)
    peak_speed = peak_acceleration = 0.0
    chunk = max(1, 2_000_000 // (n * formation.dimension))
    for lo in range(0, times.size, chunk):
        f = formation.evaluate(times[lo : lo + chunk])
        peak_speed = max(peak_speed, float(np.linalg.norm(f.velocity, axis=-1).max()))
        peak_acceleration = max(peak_acceleration, float(np.abs(f.acceleration).max()))
        for k in range(f.position.shape[0]):
            d, nearest = cKDTree(f.position[k]).query(f.position[k], k=2)
            i = int(np.argmin(d[:, 1]))
            if d[i, 1] < best:
                j = int(nearest[i, 1])
                best, where, pair = float(d[i, 1]), lo + k, (min(i, j), max(i, j))
    t_best, d_best = _refine(formation, pair, times, where, best)
    return Clearance(d_best, pair, t_best, peak_speed, peak_acceleration)


@dataclass(frozen=True)
class BarrierSlack:
    """How far the formation's own motion keeps every sensed pair's barrier (a vehicle's share).

    At the formation (its centre not accelerating) each vehicle's row holds with the slack
    share (gain h^3 + dh/dt) of the pair (:func:`shoal.certify.barrier.pair_row`); the least
    over the run and over the pairs within the sensing range.

    Attributes
    ----------
    slack : float
        The least share (m/s^2); inf when no pair is ever within range.
    pair : tuple of int
        Where (0-based).
    time : float
        When (s).
    """

    slack: float
    pair: tuple[int, int]
    time: float


@njit(nogil=True)  # not cached: it calls into barrier.py, which numba's cache does not track
def _pair_slacks(pairs, x, v, a, distance, braking, gain, share):
    """The share of gain h^3 + dh/dt of each pair (rows of ``pairs``) at the formation's state."""
    out = np.empty(pairs.shape[0])
    for k in range(pairs.shape[0]):
        i, j = pairs[k, 0], pairs[k, 1]
        ax, ay, b = pair_row(
            x[i, 0] - x[j, 0],
            x[i, 1] - x[j, 1],
            v[i, 0] - v[j, 0],
            v[i, 1] - v[j, 1],
            a[i, 0],
            a[i, 1],
            a[j, 0],
            a[j, 1],
            distance,
            braking,
            gain,
            1.0,
            0.0,
        )
        out[k] = share * (b - ax * a[i, 0] - ay * a[i, 1])
    return out


def formation_barrier_slack(
    formation: Formation,
    duration: float,
    distance: float,
    braking: float,
    gain: float,
    reach: float,
) -> BarrierSlack:
    """The formation's barrier slack over [0, duration] (see :class:`BarrierSlack`).

    On the :data:`CLEARANCE_SAMPLES` times of :func:`formation_clearance`; a planar
    formation whose pairs all stay farther apart than D (its clearance).

    Parameters
    ----------
    formation : Formation
        The formation (planar).
    duration : float
        The run's length (s).
    distance, braking, gain : float
        The barrier's D (m), a pair's braking (m/s^2) and gain (s/m^2).
    reach : float
        The sensing range (m): farther pairs are not filtered.

    Raises
    ------
    ScenarioError
        When the pairs within range at t = 0 times the samples pass
        :data:`SLACK_WORK_LIMIT` (named with the figure).
    """
    times = np.linspace(0.0, duration, CLEARANCE_SAMPLES)
    start = formation.evaluate(times[:1]).position[0]
    tree = cKDTree(start)  # counted, not listed: a list could itself pass the bound
    pairs_at_start = (int(tree.count_neighbors(tree, reach)) - start.shape[0]) // 2
    if pairs_at_start * CLEARANCE_SAMPLES > SLACK_WORK_LIMIT:
        raise ScenarioError(
            "safety.sensing_range",
            f"the formation's barrier slack needs {pairs_at_start} pairs within {reach:.4g} m "
            f"x {CLEARANCE_SAMPLES} times = {pairs_at_start * CLEARANCE_SAMPLES:.3g} "
            f"pair-samples, above {SLACK_WORK_LIMIT:.3g}: give a shorter sensing_range",
        )
    best, pair, when = np.inf, (0, 1), 0.0
    chunk = max(1, 2_000_000 // (formation.n_agents * formation.dimension))
    for lo in range(0, times.size, chunk):
        f = formation.evaluate(times[lo : lo + chunk])
        for k in range(f.position.shape[0]):
            pairs = cKDTree(f.position[k]).query_pairs(reach, output_type="ndarray")
            if pairs.size == 0:
                continue
            slack = _pair_slacks(
                pairs, f.position[k], f.velocity[k], f.acceleration[k], distance, braking, gain, 0.5
            )
            worst = int(np.argmin(slack))
            if slack[worst] < best:
                best = float(slack[worst])
                pair = (int(pairs[worst, 0]), int(pairs[worst, 1]))
                when = float(times[lo + k])
    return BarrierSlack(best, pair, when)


def _refine(
    formation: Formation, pair: tuple[int, int], times: np.ndarray, where: int, best: float
) -> tuple[float, float]:
    """The pair's closest time between the grid's neighbours of ``times[where]``."""
    lo, hi = times[max(where - 1, 0)], times[min(where + 1, times.size - 1)]
    if hi <= lo:
        return float(times[where]), best

    def distance(t: float) -> float:
        p = formation.evaluate(np.array([t])).position[0]
        return float(np.linalg.norm(p[pair[0]] - p[pair[1]]))

    found = minimize_scalar(distance, bounds=(lo, hi), method="bounded", options={"xatol": 1e-9})
    if found.fun < best:
        return float(found.x), float(found.fun)
    return float(times[where]), best


__all__ = [
    "CLEARANCE_SAMPLES",
    "CLEARANCE_WORK_LIMIT",
    "SLACK_WORK_LIMIT",
    "BarrierSlack",
    "Clearance",
    "formation_barrier_slack",
    "formation_clearance",
]
