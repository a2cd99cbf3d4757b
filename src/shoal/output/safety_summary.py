"""What a run's safety filter did, from its dataset: ``summary.json`` ``safety``.

The separation is read from the positions the dataset records (the hulls'), time by time;
a violation is an output time after ``clear_time`` (the first time every pair is in the
barrier's safe set: clear of the distance, and able to stop before it) at which some pair
is closer than the distance by more than :data:`VIOLATION_TOLERANCE` of it (the
integrator's error, not the filter's). A deadlock is
a set of vehicles the filter still holds over the run's last :data:`DEADLOCK_SHARE` while
the formation is not reached: vehicles held against each other short of the formation.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import xarray as xr
from scipy.spatial import cKDTree

from shoal.output.closest_approach import PAIRWISE_AGENTS

#: A pair closer than distance (1 - VIOLATION_TOLERANCE) is a violation.
VIOLATION_TOLERANCE = 1e-6
#: The share of the run at its end over which a held vehicle counts as deadlocked.
DEADLOCK_SHARE = 0.25


def closest_per_time(position: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per output time the least distance between two vehicles, and that pair (0-based).

    Pairwise up to 200 vehicles, a k-d tree per time above.

    Parameters
    ----------
    position : numpy.ndarray
        (time, agent, axis).
    """
    n_times, n = position.shape[:2]
    least = np.full(n_times, np.inf)
    pairs = np.zeros((n_times, 2), dtype=int)
    if n < 2:
        return least, pairs
    iu = np.triu_indices(n, 1)
    for k in range(n_times):
        p = position[k]
        if not np.all(np.isfinite(p)):
            least[k] = np.nan
            continue
        if n > PAIRWISE_AGENTS:
            d, nearest = cKDTree(p).query(p, k=2)
            i = int(np.argmin(d[:, 1]))
            least[k], pairs[k] = d[i, 1], sorted((i, int(nearest[i, 1])))
            continue
        d = np.linalg.norm(p[iu[0]] - p[iu[1]], axis=-1)
        j = int(np.argmin(d))
        least[k], pairs[k] = d[j], (iu[0][j], iu[1][j])
    return least, pairs


def in_safe_set(
    position: np.ndarray, velocity: np.ndarray, distance: float, braking: float
) -> np.ndarray:
    """Per output time, whether every pair is in the barrier's safe set: d >= D and h >= 0.

    h = sqrt(2 braking (d - D)) + d' (:mod:`shoal.certify.barrier`). Only pairs closer
    than D + w^2 / (2 braking) can have h < 0, w the largest relative speed at that time:
    those are found by a k-d tree.

    Parameters
    ----------
    position, velocity : numpy.ndarray
        (time, agent, 2).
    distance, braking : float
        D (m) and a pair's braking (m/s^2).
    """
    out = np.zeros(position.shape[0], dtype=bool)
    for k in range(position.shape[0]):
        p, v = position[k], velocity[k]
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(v))):
            continue
        speed = float(np.linalg.norm(v, axis=-1).max())
        reach = distance + (2.0 * speed) ** 2 / (2.0 * braking) + 1e-9
        pairs = cKDTree(p).query_pairs(reach, output_type="ndarray")
        if pairs.size == 0:
            out[k] = True
            continue
        dp = p[pairs[:, 0]] - p[pairs[:, 1]]
        dv = v[pairs[:, 0]] - v[pairs[:, 1]]
        d = np.linalg.norm(dp, axis=-1)
        gap = d - distance
        rate = np.einsum("ek,ek->e", dp, dv) / np.maximum(d, 1e-300)
        out[k] = bool(
            np.all(gap >= -VIOLATION_TOLERANCE * distance)
            and np.all(np.sqrt(2.0 * braking * np.maximum(gap, 0.0)) + rate >= -VIOLATION_TOLERANCE)
        )
    return out


def violations_after_clear(
    position: np.ndarray, velocity: np.ndarray, distance: float, braking: float
) -> tuple[int | None, int, np.ndarray, np.ndarray]:
    """When every pair was first safe, the output times closer than D after it, and per time.

    Returns (clear index or None, violations, least distance per time, its pair): a run that
    never clears counts every output time as a violation.

    Parameters
    ----------
    position, velocity : numpy.ndarray
        (time, agent, 2).
    distance, braking : float
        D (m) and a pair's braking (m/s^2), as :func:`in_safe_set`.
    """
    least, pairs = closest_per_time(position)
    clear = np.flatnonzero(in_safe_set(position, velocity, distance, braking))
    if clear.size == 0:
        return None, int(least.size), least, pairs
    late = least[int(clear[0]) :]
    return int(clear[0]), int(np.sum(late < distance * (1.0 - VIOLATION_TOLERANCE))), least, pairs


def safety_summary(ds: xr.Dataset, held: bool) -> dict[str, Any]:
    """The ``safety`` block of a filtered run's summary (vehicles numbered from 1).

    Parameters
    ----------
    ds : xarray.Dataset
        A result with ``safety_active`` and the ``safety_*`` attributes.
    held : bool
        Whether the formation was reached (a held vehicle is deadlocked only if not).
    """
    t = ds["time"].values
    distance = float(ds.attrs["safety_distance"])
    clear_index, violations, least, pairs = violations_after_clear(
        ds["position"].values, ds["velocity"].values, distance, float(ds.attrs["safety_braking"])
    )
    k = int(np.nanargmin(least)) if np.isfinite(least).any() else 0
    active = ds["safety_active"].values.astype(bool)
    out: dict[str, Any] = {
        "distance": distance,
        "filter_distance": float(ds.attrs["safety_filter_distance"]),
        "min_distance": float(least[k]),
        "pair": [int(pairs[k, 0]) + 1, int(pairs[k, 1]) + 1],
        "time": float(t[k]),
        "clear_time": None if clear_index is None else float(t[clear_index]),
        "violations": violations,
        "min_distance_after_clear": None
        if clear_index is None
        else float(np.nanmin(least[clear_index:])),
        "active_fraction": float(active.mean()) if active.size else 0.0,
        "infeasible_steps": int(ds.attrs["safety_infeasible_steps"]),
        "overflow_steps": int(ds.attrs["safety_overflow_steps"]),
        "uncovered_steps": int(ds.attrs["safety_uncovered_steps"]),
        "deadlock": None if held else _deadlock(t, active),
    }
    speed = np.linalg.norm(ds["velocity"].values, axis=-1)
    bound = float(ds.attrs["safety_speed_bound"])
    out["max_speed"] = float(np.nanmax(speed)) if speed.size else 0.0
    out["speed_bound"] = bound
    out["speed_bound_held"] = bool(out["max_speed"] <= bound)
    if "reference_position" in ds:
        ref, _ = closest_per_time(ds["reference_position"].values)
        out["reference_min_distance"] = float(np.nanmin(ref))
    if "tracking_error" in ds:
        tracking = float(np.nanmax(ds["tracking_error"].values))
        out["max_tracking_error"] = tracking
        out["tracking_bound"] = float(ds.attrs["safety_tracking_error"])
        out["tracking_bound_held"] = bool(tracking <= out["tracking_bound"])
    return out


def _deadlock(t: np.ndarray, active: np.ndarray) -> dict[str, Any] | None:
    """Vehicles held by the filter through the run's last quarter, and since when."""
    if t.size < 2:
        return None
    tail = t >= t[-1] - DEADLOCK_SHARE * (t[-1] - t[0])
    held = np.flatnonzero(active[tail].all(axis=0))
    if held.size == 0:
        return None
    since = t[-1]
    for agent in held:  # the start of each held vehicle's last unbroken run of activity
        free = np.flatnonzero(~active[:, agent])
        since = min(since, t[free[-1] + 1] if free.size else t[0])
    return {"vehicles": [int(a) + 1 for a in held], "since": float(since)}


__all__ = [
    "DEADLOCK_SHARE",
    "VIOLATION_TOLERANCE",
    "closest_per_time",
    "in_safe_set",
    "safety_summary",
    "violations_after_clear",
]
