"""Summary metrics of a run, computed from its result Dataset (issue 3 §2)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from shoal import roles
from shoal.output.closest_approach import minimum_distance, minimum_distances

if TYPE_CHECKING:  # xarray loads on first use (about 0.4 s with pandas)
    import xarray as xr


def settling_time(time: np.ndarray, error: np.ndarray, threshold: float) -> float | None:
    """First time after which ``error`` stays below ``threshold`` (None if it never does).

    Parameters
    ----------
    time : numpy.ndarray
        Times (s), shaped (T,).
    error : numpy.ndarray
        The error at those times, shaped (T,).
    threshold : float
        The band the error must stay inside.
    """
    value = settling_times(time, np.asarray(error)[:, None], np.array([threshold]))[0]
    return None if np.isnan(value) else float(value)


def settling_times(time: np.ndarray, error: np.ndarray, threshold: np.ndarray) -> np.ndarray:
    """Per run, the first time after which error (time, run) stays below its threshold.

    NaN where the error is still at or above the threshold at the last time.

    Parameters
    ----------
    time : numpy.ndarray
        Times (s), shaped (T,).
    error : numpy.ndarray
        Errors shaped (T, run).
    threshold : numpy.ndarray
        One band per run, shaped (run,).
    """
    above = ~(np.asarray(error) < np.asarray(threshold)[None, :])  # NaN: not settled
    n_times = above.shape[0]
    # index of the last sample at or above the threshold (-1 when there is none)
    last = np.where(above.any(axis=0), n_times - 1 - np.argmax(above[::-1], axis=0), -1)
    out = np.full(above.shape[1], np.nan)
    settled = last + 1 < n_times
    out[settled] = np.asarray(time)[last[settled] + 1]
    return out


def run_metrics(
    time: np.ndarray,
    error: np.ndarray,
    position: np.ndarray,
    control: np.ndarray,
    saturated: np.ndarray | None = None,
    output_dt: float | None = None,
) -> dict[str, np.ndarray]:
    """The sweep metrics of a batch of runs, one value per run.

    Parameters
    ----------
    time : array (T,)
    error : array (T, run)
        E(t), positions and velocities (docs/theory.md §5).
    position, control : arrays (T, run, agent, axis)
    saturated : array (T, run, agent, dof) of bool, optional
        Channels at their limit (vehicles with limits).
    output_dt : float, optional
        The output step, for saturation time (default: the first time step).

    Returns
    -------
    dict of arrays (run,)
        final_error, settling_time_1pct (E below 1 % of E(0) for good), settling_time_1e-3,
        min_distance, peak_control (max |u|), control_energy (int |u|^2 dt) and, with
        ``saturated``, saturation_time (s, the longest over agents and channels).
    """
    t = np.asarray(time, dtype=float)
    e0 = error[0]
    u_norm = np.linalg.norm(control, axis=-1)
    energy = (  # a lost vehicle's NaN samples count nothing (docs/resilience.md)
        np.trapezoid(np.nansum(control**2, axis=(2, 3)), t, axis=0)
        if t.size > 1
        else np.zeros(error.shape[1])
    )
    out = {
        "final_error": error[-1].copy(),
        "settling_time_1pct": np.where(e0 > 0, settling_times(t, error, 0.01 * e0), 0.0),
        "settling_time_1e-3": settling_times(t, error, np.full(error.shape[1], 1e-3)),
        "min_distance": minimum_distances(position),
        "peak_control": np.nanmax(u_norm, axis=(0, 2)),
        "control_energy": energy,
    }
    if saturated is not None:
        out["saturation_time"] = saturation_time(t, saturated, output_dt)
    return out


def saturation_time(
    time: np.ndarray, saturated: np.ndarray, output_dt: float | None = None
) -> np.ndarray:
    """Per run, the longest time any one channel spent at its limit (s).

    Parameters
    ----------
    time : numpy.ndarray
        (T,) output times (s).
    saturated : numpy.ndarray
        (T, run, agent, dof) bool: channels at their limit.
    output_dt : float, optional
        The output step (default: the first time step).
    """
    t = np.asarray(time, dtype=float)
    step = output_dt if output_dt is not None else (t[1] - t[0] if t.size > 1 else 0.0)
    return saturated.sum(axis=0).max(axis=(1, 2)) * step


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
    metrics = run_metrics(t, e[:, None], ds["position"].values[:, None], u[:, None])
    dist, when, pair = minimum_distance(ds["position"].values)
    settle_1pct = float(metrics["settling_time_1pct"][0])
    settle_1e3 = float(metrics["settling_time_1e-3"][0])
    out: dict[str, Any] = {
        "final_time": float(t[-1]),
        "final_error": float(metrics["final_error"][0]),
        "final_error_position": float(ds["formation_error_position"].values[-1]),
        "initial_error": float(e[0]),
        "settling_time_1pct": None if np.isnan(settle_1pct) else settle_1pct,
        "settling_time_1e-3": None if np.isnan(settle_1e3) else settle_1e3,
        "min_distance": dist,
        "min_distance_time": float(t[when]),
        "min_distance_agents": [pair[0] + 1, pair[1] + 1],
        "peak_control": float(metrics["peak_control"][0]),
        "control_energy": float(metrics["control_energy"][0]),
        "partial": bool(ds.attrs.get("partial", 0)),
        "partial_reason": str(ds.attrs.get("partial_reason", "")),
    }
    if roles.in_dataset(ds, roles.ACTUATOR) is not None:
        out.update(vehicle_summary(ds))
    if "information_age" in ds:
        out["channel"] = channel_summary(ds)
    return out


def channel_summary(ds: xr.Dataset) -> dict[str, Any]:
    """Packets received and lost, the information's age, and the live graph's status.

    Parameters
    ----------
    ds : xarray.Dataset
        A result over a packet channel (with ``information_age`` per edge).
    """
    age = ds["information_age"].values
    received = int(ds["packets_received"].values[-1].sum())
    lost = int(ds["packets_lost"].values[-1].sum())
    out: dict[str, Any] = {
        "packets_received": received,
        "packets_lost": lost,
        "loss_fraction": lost / (received + lost) if received + lost else 0.0,
        "mean_information_age": float(age.mean()),
        "max_information_age": float(age.max()),
    }
    if "live_spanning_tree" in ds:
        tree = ds["live_spanning_tree"].values.astype(bool)
        out["spanning_tree_fraction"] = float(tree.mean())
        out["spanning_tree_lost_at"] = (
            None if tree.all() else float(ds["time"].values[np.argmin(tree)])
        )
    if "link_in_range" in ds:
        out["links_in_range_fraction"] = float(ds["link_in_range"].values.mean())
    return out


def vehicle_summary(ds: xr.Dataset) -> dict[str, Any]:
    """Peak effort, saturation time per channel, energy and the error against the ideal fleet.

    Read from the variables the vehicle declared by role (:mod:`shoal.roles`): the actuator
    effort, its saturation and its conjugate velocity. Saturation time is the output step
    times the number of output samples at the limit (the largest over agents); energy is
    the integral of sum |effort . velocity| (trapezoid).

    Parameters
    ----------
    ds : xarray.Dataset
        A result with the vehicle's extra variables (roles in :mod:`shoal.roles`).
    """
    t = ds["time"].values
    dt_out = float(ds.attrs.get("output_dt", t[1] - t[0] if t.size > 1 else 0.0))
    effort = ds[roles.in_dataset(ds, roles.ACTUATOR)]
    names = [roles.channel_name(c) for c in roles.channel_labels(effort.attrs, effort.shape[-1])]
    result: dict[str, Any] = {
        "peak_force": {
            name: float(np.nanmax(np.abs(effort.values[..., k]))) for k, name in enumerate(names)
        },
    }
    saturation = roles.in_dataset(ds, roles.SATURATION)
    if saturation is not None:
        sat = ds[saturation].values.astype(bool)
        per_agent = sat.sum(axis=0) * dt_out  # (agent, channel)
        limited = names  # the saturation's own channels where it declares them
        if "channels" in ds[saturation].attrs:
            labels = roles.channel_labels(ds[saturation].attrs, sat.shape[-1])
            limited = [roles.channel_name(c) for c in labels]
        result["saturation_time"] = {
            name: float(per_agent[:, k].max()) for k, name in enumerate(limited)
        }
        result["saturation_fraction"] = float(sat.any(axis=-1).mean())
    velocity = roles.in_dataset(ds, roles.ACTUATOR_VELOCITY)
    if velocity is not None:
        power = np.nansum(np.abs((effort.values * ds[velocity].values).sum(axis=-1)), axis=-1)
        result["energy"] = float(np.trapezoid(power, t)) if t.size > 1 else 0.0
    if "ideal_position" in ds:
        gap = np.nanmax(
            np.linalg.norm(ds["position"].values - ds["ideal_position"].values, axis=-1), axis=-1
        )
        result["ideal_position_error_max"] = float(gap.max())
        result["ideal_position_error_final"] = float(gap[-1])
    return result


def shape_error(ds: xr.Dataset, t0: float) -> float:
    """The largest shape error from ``t0`` on (m): a vehicle's offset from the fleet's centre.

    The shape error is the largest distance of a vehicle's offset x_i - m_i from the
    weighted mean offset (the left eigenvector's weights). NaN when no sample is that late.

    Parameters
    ----------
    ds : xarray.Dataset
        A run.
    t0 : float
        Start of the window (s).
    """
    u = ds["left_eigenvector"].values
    offset = ds["position"].values - ds["formation_position"].values
    centre = np.einsum("j,tjk->tk", u, offset)
    late = ds["time"].values >= t0
    if not late.any():
        return math.nan
    return float(np.linalg.norm(offset - centre[:, None, :], axis=-1)[late].max())


def shape_fraction(ds: xr.Dataset, t0: float) -> float:
    """:func:`shape_error` from ``t0`` on over the formation's size; inf for a partial run.

    The size is the largest distance of a vehicle from the formation's mean.

    Parameters
    ----------
    ds : xarray.Dataset
        A run.
    t0 : float
        Start of the window (s).
    """
    if not (ds["time"].values >= t0).any() or bool(ds.attrs.get("partial", 0)):
        return math.inf
    m = ds["formation_position"].values
    size = np.linalg.norm(m - m.mean(axis=1, keepdims=True), axis=-1).max()
    return shape_error(ds, t0) / max(float(size), 1e-12)


def saturation_fraction(ds: xr.Dataset, t0: float) -> float:
    """The share of (time, vehicle) samples from ``t0`` on with any actuator at its limit.

    0 for a vehicle that declares no saturation.

    Parameters
    ----------
    ds : xarray.Dataset
        A run.
    t0 : float
        Start of the window (s).
    """
    name = roles.in_dataset(ds, roles.SATURATION)
    late = ds["time"].values >= t0
    if name is None or not late.any():
        return 0.0
    return float(ds[name].values[late].astype(bool).any(axis=-1).mean())


#: Saturation dominates a run when more than this share of its late samples saturate.
SATURATION_DOMINATES = 0.5


def fleet_at_end(ds: xr.Dataset) -> tuple[xr.Dataset, float]:
    """The vehicles still in the fleet at the run's end, with their graph's u1~.

    With fleet events (docs/resilience.md) the formation is judged on the vehicles left,
    weighted by the u1~ of the last graph, from the last event on; without, the run itself
    and 0.

    Parameters
    ----------
    ds : xarray.Dataset
        A run.
    """
    if "in_fleet" not in ds:
        return ds, 0.0
    keep = ds["in_fleet"].values[-1]
    view = ds.isel(agent=np.flatnonzero(keep))
    view["left_eigenvector"] = ("agent", ds["piece_left_eigenvector"].values[-1][keep])
    return view, float(ds["piece_start"].values[-1])


def formation_verdict(ds: xr.Dataset, window_start: float = 0.0) -> dict[str, Any]:
    """Whether the fleet reached and held its formation, over the run's last quarter.

    The window starts at ``window_start`` (when the ideal fleet has settled) or at three
    quarters of the run, whichever is later. The formation is not reached when its shape
    error there exceeds ``HOLDS_FRACTION`` of its size, and not where it was designed when
    its weighted centre is farther from the predicted centre c(t) than that fraction of its
    size (1 m at least); saturation dominates when more than
    SATURATION_DOMINATES of the vehicle samples there have an actuator at its limit.

    Parameters
    ----------
    ds : xarray.Dataset
        A run.
    window_start : float
        The capability check's window start (s), 0 when there is none.

    Returns
    -------
    dict
        ``held`` (bool), ``window_start``, ``shape_fraction``, ``centre_error`` (m),
        ``saturation_fraction`` and ``warnings`` (one line each); after a safety filter
        acted the centre error is reported but not held against the run.
    """
    from shoal.vehicles.capability import HOLDS_FRACTION

    ds, last_event = fleet_at_end(ds)
    t = ds["time"].values
    start = float(min(max(window_start, 0.75 * t[-1], last_event), t[-1]))
    shape = shape_fraction(ds, start)
    saturation = saturation_fraction(ds, start)
    late = t >= start
    m = ds["formation_position"].values
    size = max(float(np.linalg.norm(m - m.mean(axis=1, keepdims=True), axis=-1).max()), 1.0)
    offset = ds["position"].values - m
    measured = np.einsum("j,tjk->tk", ds["left_eigenvector"].values, offset)
    centre = float(np.linalg.norm(measured - ds["center_position"].values, axis=-1)[late].max())
    out = []
    # a safety filter that acted moved the centre: the centre follows from the state at its
    # last action, not from the initial state c(t) was computed from (docs/safety.md)
    filtered = "safety_active" in ds and bool(ds["safety_active"].values.any())
    if not shape <= HOLDS_FRACTION:
        out.append(
            f"the formation is not reached: from t = {start:g} s its shape error is "
            f"{shape:.3g} of its size (at most {HOLDS_FRACTION:g} holds)"
        )
    if not centre <= HOLDS_FRACTION * size and not filtered:
        out.append(
            f"the formation is not where it was designed: from t = {start:g} s the fleet's "
            f"centre is up to {centre:.3g} m from the predicted centre c(t) (the formation "
            f"spans {size:.3g} m)"
        )
    if saturation > SATURATION_DOMINATES:
        out.append(
            f"saturation dominates: {100 * saturation:.0f} % of the vehicle samples from "
            f"t = {start:g} s have an actuator at its limit"
        )
    return {
        "held": not out,
        "window_start": start,
        "shape_fraction": shape if math.isfinite(shape) else None,
        "centre_error": centre if math.isfinite(centre) else None,
        "saturation_fraction": saturation,
        "warnings": out,
    }
