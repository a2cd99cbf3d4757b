"""Summary metrics of a run, computed from its result Dataset (issue 3 §2)."""

from __future__ import annotations

from typing import Any

import numpy as np
import xarray as xr


def settling_time(time: np.ndarray, error: np.ndarray, threshold: float) -> float | None:
    """First time after which ``error`` stays below ``threshold`` (None if it never does)."""
    above = np.flatnonzero(error >= threshold)
    if above.size == 0:
        return float(time[0])
    last = above[-1]
    return float(time[last + 1]) if last + 1 < time.size else None


def minimum_distance(position: np.ndarray) -> tuple[float, int, tuple[int, int]]:
    """Smallest distance between any two agents over (time, agent, axis): value, time index, pair.

    The pair is 0-based. Computed time by time to bound memory at N^2 per output time.
    """
    n = position.shape[1]
    if n < 2:
        return float("inf"), 0, (0, 0)
    best, when, pair = np.inf, 0, (0, 1)
    iu = np.triu_indices(n, 1)
    for k in range(position.shape[0]):
        d = np.linalg.norm(position[k][:, None, :] - position[k][None, :, :], axis=-1)[iu]
        j = int(np.argmin(d))
        if d[j] < best:
            best, when, pair = float(d[j]), k, (int(iu[0][j]), int(iu[1][j]))
    return best, when, pair


def summary(ds: xr.Dataset) -> dict[str, Any]:
    """Final error, settling times, minimum distance, peak |u| and the integral of |u|^2.

    Parameters
    ----------
    ds : xarray.Dataset
        A result of :func:`shoal.simulate`.
    """
    t = ds["time"].values
    e = ds["formation_error"].values
    u = ds["control"].values
    e0 = float(e[0])
    dist, when, pair = minimum_distance(ds["position"].values)
    u_norm = np.linalg.norm(u, axis=-1)
    energy = float(np.trapezoid((u**2).sum(axis=(1, 2)), t)) if t.size > 1 else 0.0
    return {
        "final_time": float(t[-1]),
        "final_error": float(e[-1]),
        "final_error_position": float(ds["formation_error_position"].values[-1]),
        "initial_error": e0,
        "settling_time_1pct": settling_time(t, e, 0.01 * e0) if e0 > 0 else 0.0,
        "settling_time_1e-3": settling_time(t, e, 1e-3),
        "min_distance": dist,
        "min_distance_time": float(t[when]),
        "min_distance_agents": [pair[0] + 1, pair[1] + 1],
        "peak_control": float(u_norm.max()),
        "control_energy": energy,
        "partial": bool(ds.attrs.get("partial", 0)),
        "partial_reason": str(ds.attrs.get("partial_reason", "")),
    }
