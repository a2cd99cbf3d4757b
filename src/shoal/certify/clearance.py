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
from scipy.optimize import minimize_scalar
from scipy.spatial import cKDTree

from shoal.errors import ScenarioError
from shoal.formation.base import Formation

#: Times the formation is sampled at over the run.
CLEARANCE_SAMPLES = 2001
#: Agent-samples the clearance may cost (memory and time are O(agents x samples)).
CLEARANCE_WORK_LIMIT = 50_000_000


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


__all__ = ["CLEARANCE_SAMPLES", "CLEARANCE_WORK_LIMIT", "Clearance", "formation_clearance"]
