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
    out: dict[str, Any] = {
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
    if "force" in ds:
        out.update(vehicle_summary(ds))
    return out


def vehicle_summary(ds: xr.Dataset) -> dict[str, Any]:
    """Saturation time per channel, energy and the error against the ideal fleet (3-DOF AUVs).

    Saturation time is the output step times the number of output samples at the limit
    (the largest over agents); energy is the integral of sum |tau . nu| (trapezoid).
    """
    t = ds["time"].values
    dt_out = float(ds.attrs.get("output_dt", t[1] - t[0] if t.size > 1 else 0.0))
    sat = ds["saturated"].values.astype(bool)
    per_agent = sat.sum(axis=0) * dt_out  # (agent, dof)
    power = np.abs((ds["force"].values * ds["body_velocity"].values).sum(axis=-1)).sum(axis=-1)
    result: dict[str, Any] = {
        "saturation_time": {
            dof: float(per_agent[:, k].max()) for k, dof in enumerate(("surge", "sway", "yaw"))
        },
        "saturation_fraction": float(sat.any(axis=-1).mean()),
        "energy": float(np.trapezoid(power, t)) if t.size > 1 else 0.0,
        "peak_force": {
            dof: float(np.abs(ds["force"].values[..., k]).max())
            for k, dof in enumerate(("surge", "sway", "yaw"))
        },
    }
    if "ideal_position" in ds:
        gap = np.linalg.norm(ds["position"].values - ds["ideal_position"].values, axis=-1).max(
            axis=-1
        )
        result["ideal_position_error_max"] = float(gap.max())
        result["ideal_position_error_final"] = float(gap[-1])
    return result
