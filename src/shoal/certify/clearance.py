"""The formation's own clearance: how close its offsets m_i(t) bring two vehicles, and when.

A safety filter that must keep vehicles D apart can leave the formation alone only if the
formation itself keeps them farther than that: the clearance is min over t in [0, T] of
min_{i != j} |m_ix(t) - m_jx(t)|, with the pair and the time. It is found on a grid of
:data:`CLEARANCE_SAMPLES` times (pair by pair, compiled, for fleets of at most
:data:`PAIRWISE_AGENTS`; a k-d tree per time, O(N log N), for larger ones), then refined on the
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
#: Fleets up to this size are searched pair by pair at every time (a k-d tree per time costs
#: about 0.1 ms of Python even for 5 vehicles: 0.2 s a design, which a sweep over starts pays
#: for each run).
PAIRWISE_AGENTS = 32
#: Pairs a pairwise pass holds at once (times x pairs), a bound on its memory.
PAIRWISE_BLOCK = 1_000_000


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
    chunk = _times_per_chunk(n, formation.dimension)
    for lo in range(0, times.size, chunk):
        f = formation.evaluate(times[lo : lo + chunk])
        peak_speed = max(peak_speed, float(np.linalg.norm(f.velocity, axis=-1).max()))
        peak_acceleration = max(peak_acceleration, float(np.abs(f.acceleration).max()))
        if n <= PAIRWISE_AGENTS:
            closest, first, second = _closest_pairs(f.position)
            k = int(np.argmin(closest))
            if closest[k] < best:
                best, where, pair = float(closest[k]), lo + k, (int(first[k]), int(second[k]))
            continue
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
def _pair_slacks(pairs, when, x, v, a, distance, braking, gain, share):
    """The share of gain h^3 + dh/dt of each pair (rows of ``pairs``) at its sample.

    ``when`` holds each pair's sample of the formation's states x, v, a (times, agents, 2).
    """
    out = np.empty(pairs.shape[0])
    for k in range(pairs.shape[0]):
        i, j, s = pairs[k, 0], pairs[k, 1], when[k]
        ax, ay, b = pair_row(
            x[s, i, 0] - x[s, j, 0],
            x[s, i, 1] - x[s, j, 1],
            v[s, i, 0] - v[s, j, 0],
            v[s, i, 1] - v[s, j, 1],
            a[s, i, 0],
            a[s, i, 1],
            a[s, j, 0],
            a[s, j, 1],
            distance,
            braking,
            gain,
            1.0,
            0.0,
        )
        out[k] = share * (b - ax * a[s, i, 0] - ay * a[s, i, 1])
    return out


@njit(cache=True, nogil=True)
def _closest_pairs(position):
    """Each sample's closest pair, pair by pair: distance (K,), lower and upper vehicle (K,).

    ``position`` is (K, N, dimension); ties keep the first pair in (i, j) order.
    """
    n_times, n = position.shape[0], position.shape[1]
    closest = np.full(n_times, np.inf)
    first = np.zeros(n_times, dtype=np.int64)
    second = np.ones(n_times, dtype=np.int64)
    for k in range(n_times):
        for i in range(n):
            for j in range(i + 1, n):
                d2 = 0.0
                for c in range(position.shape[2]):
                    gap = position[k, i, c] - position[k, j, c]
                    d2 += gap * gap
                if d2 < closest[k]:
                    closest[k], first[k], second[k] = d2, i, j
        closest[k] = np.sqrt(closest[k])
    return closest, first, second


@njit(cache=True, nogil=True)
def _pairs_within(position, reach):
    """Every pair i < j within ``reach`` at each sample: pairs (P, 2) and their samples (P,)."""
    n_times, n = position.shape[0], position.shape[1]
    reach2 = reach * reach
    count = 0
    for stage in range(2):  # count, then fill
        if stage == 1:
            pairs = np.empty((count, 2), dtype=np.int64)
            when = np.empty(count, dtype=np.int64)
            count = 0
        for k in range(n_times):
            for i in range(n):
                for j in range(i + 1, n):
                    dx = position[k, i, 0] - position[k, j, 0]
                    dy = position[k, i, 1] - position[k, j, 1]
                    if dx * dx + dy * dy <= reach2:
                        if stage == 1:
                            pairs[count, 0], pairs[count, 1], when[count] = i, j, k
                        count += 1
    return pairs, when


def _times_per_chunk(n: int, dimension: int, pairwise: bool = False) -> int:
    """Samples evaluated at once: 2e6 numbers of states, and :data:`PAIRWISE_BLOCK` pairs."""
    chunk = max(1, 2_000_000 // (n * dimension))
    if pairwise:
        chunk = min(chunk, max(1, PAIRWISE_BLOCK // max(1, n * (n - 1) // 2)))
    return chunk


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
    pairwise = formation.n_agents <= PAIRWISE_AGENTS
    chunk = _times_per_chunk(formation.n_agents, formation.dimension, pairwise)
    for lo in range(0, times.size, chunk):
        f = formation.evaluate(times[lo : lo + chunk])
        if pairwise:
            blocks = [(*_pairs_within(f.position, reach), f.position, f.velocity, f.acceleration)]
        else:
            blocks = []
            for k in range(f.position.shape[0]):
                found = cKDTree(f.position[k]).query_pairs(reach, output_type="ndarray")
                here = np.full(found.shape[0], k, dtype=np.int64)
                blocks.append((found, here, f.position, f.velocity, f.acceleration))
        for pairs, at, x, v, a in blocks:
            if pairs.size == 0:
                continue
            slack = _pair_slacks(pairs, at, x, v, a, distance, braking, gain, 0.5)
            worst = int(np.argmin(slack))
            if slack[worst] < best:
                best = float(slack[worst])
                pair = (int(pairs[worst, 0]), int(pairs[worst, 1]))
                when = float(times[lo + at[worst]])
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
    "PAIRWISE_AGENTS",
    "SLACK_WORK_LIMIT",
    "BarrierSlack",
    "Clearance",
    "formation_barrier_slack",
    "formation_clearance",
]
