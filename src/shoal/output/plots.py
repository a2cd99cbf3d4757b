"""Figures of a result Dataset (matplotlib; PNG, PDF).

The animated GIF is :mod:`shoal.output.animation`; a sweep's figures are :mod:`shoal.sweep.plots`.

Colour-blind-safe (Okabe-Ito palette); each agent keeps one colour and one marker in every
figure (the paper's square, diamond, two triangles and a left-pointing triangle, then
others), and the formation centre is a pentagram. Figures mirror the paper's: X-Y
trajectories (Figs. 6a, 8a, 9a), velocities (6b, 8b, 9b), snapshots with the formation
polygon (Fig. 7), plus E(t) on a log scale and the predicted against the measured centre.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import scipy.sparse as sp
from matplotlib.figure import Figure

from shoal import roles
from shoal.output.event_marks import mark_event_times, mark_losses, measured_centre
from shoal.output.figure_sampling import (
    DRAWN_AGENTS,
    agent_label,
    drawn_agents,
    drawn_note,
)
from shoal.output.safety_marks import mark_safety
from shoal.text import for_figure

if TYPE_CHECKING:  # figures of a Dataset take one; sweep figures need no xarray
    import xarray as xr

OKABE_ITO = ("#0072B2", "#E69F00", "#009E73", "#D55E00", "#CC79A7", "#56B4E9", "#F0E442", "#000000")
MARKERS = ("s", "D", "^", "v", "<", ">", "o", "h", "P", "X")
CENTER_MARKER = "*"


def agent_style(k: int) -> dict[str, str]:
    """Colour and marker of agent k (0-based), the same in every figure.

    Parameters
    ----------
    k : int
        The agent, 0-based.
    """
    return {"color": OKABE_ITO[k % len(OKABE_ITO)], "marker": MARKERS[k % len(MARKERS)]}


def _label(ds: xr.Dataset) -> str:
    return for_figure(ds.attrs.get("scenario_name", "shoal"))


def _planar(ds: xr.Dataset) -> bool:
    return ds.sizes["axis"] >= 2


def hull_outline(x: float, y: float, heading: float, length: float) -> np.ndarray:
    """A torpedo-like outline (nose forward) of ``length`` at (x, y) pointing along ``heading``.

    Parameters
    ----------
    x, y : float
        Position of the hull's centre (m).
    heading : float
        Heading (rad), the nose along (cos, sin) of it in the plot's axes.
    length : float
        Overall length drawn (m).
    """
    shape = np.array([[0.5, 0.0], [0.2, 0.12], [-0.5, 0.1], [-0.5, -0.1], [0.2, -0.12]]) * length
    c, s = np.cos(heading), np.sin(heading)
    return np.column_stack(
        [x + c * shape[:, 0] - s * shape[:, 1], y + s * shape[:, 0] + c * shape[:, 1]]
    )


def _glyph_length(pos: np.ndarray) -> float:
    span = np.nanmax(pos[..., :2], axis=(0, 1)) - np.nanmin(pos[..., :2], axis=(0, 1))
    return 0.04 * float(max(span.max(), 1.0))


def _draw_hulls(ax: plt.Axes, ds: xr.Dataset, every: int | None = None) -> None:
    from matplotlib.patches import Polygon

    pos = ds["position"].values
    heading = ds[roles.in_dataset(ds, roles.HEADING)].values
    length = _glyph_length(pos)
    count = ds.sizes["time"]
    every = every or max(1, count // 12)
    for k_t in range(0, count, every):
        for k in drawn_agents(pos.shape[1]):
            # east across, north up: a heading psi (from north towards east) points the
            # nose along (sin psi, cos psi), the plot's angle pi/2 - psi
            outline = hull_outline(
                pos[k_t, k, 1], pos[k_t, k, 0], np.pi / 2 - heading[k_t, k], length
            )
            ax.add_patch(
                Polygon(outline, closed=True, fc=agent_style(k)["color"], ec="k", lw=0.4, alpha=0.8)
            )


def trajectories(ds: xr.Dataset) -> Figure:
    """X-Y paths of the agents and of the predicted centre; circles at the start.

    Parameters
    ----------
    ds : xarray.Dataset
        A result of :func:`shoal.simulate` (or read back from result.nc).
    """
    fig, ax = plt.subplots(figsize=(6.4, 5.6), layout="constrained")
    pos = ds["position"].values
    center = ds["center_position"].values
    if not _planar(ds):
        t = ds["time"].values
        for place, k in enumerate(drawn_agents(pos.shape[1])):
            ax.plot(t, pos[:, k, 0], color=agent_style(k)["color"], label=agent_label(k, place))
        ax.plot(t, center[:, 0], "k--", label="centre c(t)")
        title = f"{_label(ds)}: positions{drawn_note(pos.shape[1])}"
        ax.set(xlabel="time (s)", ylabel="x (m)", title=title)
        ax.legend(fontsize=8)
        return fig
    east, north = pos[..., 1], pos[..., 0]
    for place, k in enumerate(drawn_agents(pos.shape[1])):
        style = agent_style(k)
        ax.plot(east[:, k], north[:, k], color=style["color"], lw=1.2)
        ax.plot(east[0, k], north[0, k], "o", mfc="none", color=style["color"], ms=7)
        ax.plot(
            east[-1, k], north[-1, k], linestyle="none", ms=8, label=agent_label(k, place), **style
        )
    # the fleet's centre, measured (the weighted mean of the positions), and the predicted
    # centre c(t) of the offsets x_i - m_i (where the formation's own motion is not)
    fleet = measured_centre(ds, pos)
    ax.plot(fleet[:, 1], fleet[:, 0], ":", color="0.35", lw=1.0)
    ax.plot(
        fleet[-1, 1],
        fleet[-1, 0],
        CENTER_MARKER,
        mfc="none",
        color="0.2",
        ms=13,
        label="fleet centre (measured)",
    )
    ax.plot(center[:, 1], center[:, 0], "k--", lw=1.0)
    ax.plot(
        center[-1, 1],
        center[-1, 0],
        CENTER_MARKER,
        color="k",
        ms=13,
        label="c(t), offsets' centre (predicted)",
    )
    if roles.in_dataset(ds, roles.HEADING) is not None:
        _draw_hulls(ax, ds)
    if "safety_active" in ds:
        mark_safety(ax, ds["safety_active"].values.astype(bool), east, north)
    mark_losses(ax, ds, east, north)
    _current_arrow(ax, ds)
    title = f"{_label(ds)}: trajectories{drawn_note(pos.shape[1])}"
    ax.set(xlabel="east (m)", ylabel="north (m)", title=title)
    ax.set_aspect("equal", adjustable="datalim")
    _legend_outside(ax)
    return fig


def _legend_outside(ax: plt.Axes, **kwargs: object) -> None:
    """The legend to the right of the axes, off the data."""
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, **kwargs)


def _current_arrow(ax: plt.Axes, ds: xr.Dataset) -> None:
    """An arrow for the sea current (its mean over the run) in the axes' top-left corner."""
    name = roles.in_dataset(ds, roles.CURRENT)
    if name is None:
        return
    mean = np.nanmean(ds[name].values, axis=0)  # [north, east]
    speed = float(np.hypot(*mean))
    if speed == 0.0:
        return
    d_east, d_north = mean[1] / speed, mean[0] / speed
    ax.annotate(
        "",
        xy=(0.1 + 0.08 * d_east, 0.88 + 0.08 * d_north),
        xytext=(0.1, 0.88),
        xycoords="axes fraction",
        arrowprops={"arrowstyle": "-|>", "color": OKABE_ITO[5], "lw": 2},
    )
    ax.text(
        0.03,
        0.97,
        f"current {speed:.2g} m/s",
        transform=ax.transAxes,
        fontsize=8,
        va="top",
        color=OKABE_ITO[5],
    )


def velocities(ds: xr.Dataset) -> Figure:
    """Each velocity component against time, one panel per axis.

    Parameters
    ----------
    ds : xarray.Dataset
        A result of :func:`shoal.simulate` (or read back from result.nc).
    """
    n_axes = ds.sizes["axis"]
    fig, axes = plt.subplots(
        n_axes, 1, figsize=(6.4, 2.4 * n_axes), sharex=True, layout="constrained"
    )
    axes = np.atleast_1d(axes)
    t = ds["time"].values
    vel = ds["velocity"].values
    for a, ax in enumerate(axes):
        for place, k in enumerate(drawn_agents(vel.shape[1])):
            ax.plot(
                t, vel[:, k, a], color=agent_style(k)["color"], lw=1.1, label=agent_label(k, place)
            )
        name = str(ds["axis"].values[a])
        direction = {"x": " north", "y": " east"}.get(name, "") if n_axes >= 2 else ""
        ax.set_ylabel(f"v_{name}{direction} (m/s)")
    axes[0].set_title(f"{_label(ds)}: velocities{drawn_note(vel.shape[1])}")
    _legend_outside(axes[0])
    axes[-1].set_xlabel("time (s)")
    return fig


def snapshots(ds: xr.Dataset, times: Iterable[float] | None = None) -> Figure:
    """Fleet positions at a few times, one panel each, with the formation polygon (Fig. 7).

    Parameters
    ----------
    ds : xarray.Dataset
        A result of :func:`shoal.simulate` (or read back from result.nc).
    times : iterable of float, optional
        Times to draw (s); by default four over the last quarter of the run.
    """
    t = ds["time"].values
    if times is None:
        times = np.linspace(t[-1] * 0.75, t[-1], 4)
    index = [int(np.argmin(np.abs(t - s))) for s in times]
    fig, axes = plt.subplots(
        1,
        len(index),
        figsize=(3.0 * len(index), 3.3),
        layout="constrained",
        sharex=True,
        sharey=True,
    )
    axes = np.atleast_1d(axes)
    pos = ds["position"].values
    if pos.shape[-1] < 2:
        pos = np.concatenate([pos, np.zeros_like(pos)], axis=-1)
    fleet = measured_centre(ds, pos)
    for ax, k_t in zip(axes, index, strict=True):
        ring = np.vstack([pos[k_t, :, :2], pos[k_t, :1, :2]])
        ax.plot(ring[:, 1], ring[:, 0], "-", color="0.55", lw=0.9)
        if pos.shape[1] <= DRAWN_AGENTS:
            for k in range(pos.shape[1]):
                ax.plot(pos[k_t, k, 1], pos[k_t, k, 0], linestyle="none", ms=7, **agent_style(k))
        else:  # every agent, as one scatter (O(N), no artist per agent)
            ax.scatter(pos[k_t, :, 1], pos[k_t, :, 0], s=3, color=OKABE_ITO[0], linewidths=0)
        ax.plot(fleet[k_t, 1], fleet[k_t, 0], CENTER_MARKER, mfc="none", color="0.2", ms=11)
        ax.set_title(f"t = {t[k_t]:.1f} s", fontsize=9)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("east (m)")
    axes[0].set_ylabel("north (m)")
    fig.suptitle(f"{_label(ds)}: formation snapshots", fontsize=10)
    return fig


def error(ds: xr.Dataset) -> Figure:
    """E(t) of docs/theory.md §5 on a log scale, with the position-only variant.

    Parameters
    ----------
    ds : xarray.Dataset
        A result of :func:`shoal.simulate` (or read back from result.nc).
    """
    fig, ax = plt.subplots(figsize=(6.4, 3.6), layout="constrained")
    t = ds["time"].values
    floor = 1e-16
    ax.semilogy(
        t, np.maximum(ds["formation_error"].values, floor), label="E(t) (position and velocity)"
    )
    ax.semilogy(
        t,
        np.maximum(ds["formation_error_position"].values, floor),
        "--",
        label="E(t), positions only",
    )
    mark_event_times(ax, ds)
    ax.set(xlabel="time (s)", ylabel="formation error", title=f"{_label(ds)}: formation error")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def center_check(ds: xr.Dataset) -> Figure:
    """The Lemma 5 centre against the measured u1~-weighted mean of theta - m, per axis.

    Parameters
    ----------
    ds : xarray.Dataset
        A result of :func:`shoal.simulate` (or read back from result.nc).
    """
    measured = measured_centre(ds, ds["position"].values - ds["formation_position"].values)
    predicted = ds["center_position"].values
    n_axes = ds.sizes["axis"]
    fig, axes = plt.subplots(
        n_axes, 1, figsize=(6.4, 2.4 * n_axes), sharex=True, layout="constrained"
    )
    axes = np.atleast_1d(axes)
    t = ds["time"].values
    for a, ax in enumerate(axes):
        ax.plot(t, predicted[:, a], "k-", lw=2.0, alpha=0.5, label="predicted c(t) (Lemma 5)")
        ax.plot(t, measured[:, a], "--", color=OKABE_ITO[3], lw=1.0, label="measured u1~^T (x - m)")
        ax.set_ylabel(f"c_{ds['axis'].values[a]} (m)")
        mark_event_times(ax, ds)
    gap = float(np.nanmax(np.abs(measured - predicted))) if t.size else 0.0
    axes[0].set_title(f"{_label(ds)}: centre, max |measured - predicted| = {gap:.2e} m")
    _legend_outside(axes[0])
    axes[-1].set_xlabel("time (s)")
    return fig


def graph(ds: xr.Dataset) -> Figure:
    """The communication graph the run used (:func:`shoal.output.graph_plot.graph_figure`).

    Parameters
    ----------
    ds : xarray.Dataset
        A result with ``edge_receiver`` and ``edge_sender`` (1-based).
    """
    from shoal.graph.topology import Topology
    from shoal.output.graph_plot import graph_figure

    n = ds.sizes["agent"]
    receivers = ds["edge_receiver"].values.astype(np.int64) - 1
    senders = ds["edge_sender"].values.astype(np.int64) - 1
    # sparse: O(N + E) (a dense N x N array was 74.5 GiB at 10^5 agents); the run's edges,
    # their weights the scenario's
    weights = sp.csr_array((np.ones(receivers.size), (receivers, senders)), shape=(n, n))
    weights.sum_duplicates()
    weights.data[:] = 1.0
    return graph_figure(Topology.from_adjacency(weights), f"{_label(ds)}: communication graph")


def drawable(ds: xr.Dataset) -> xr.Dataset:
    """``ds`` with every non-finite value, or one beyond 1e12, of its float data as NaN.

    Values past the engine's divergence bound are a diverged run's; matplotlib cannot place
    them on an axis (it overflows near 1e308).

    Parameters
    ----------
    ds : xarray.Dataset
        A result of :func:`shoal.simulate` (or read back from result.nc).
    """
    out = ds.copy()
    for name, var in ds.data_vars.items():
        if np.issubdtype(var.dtype, np.floating):
            values = var.values
            bad = ~np.isfinite(values) | (np.abs(values) > DRAWABLE_LIMIT)
            if bad.any():
                out[name] = var.where(~bad)
    return out


#: Largest magnitude drawn (the engine's divergence bound).
DRAWABLE_LIMIT = 1e12


def _finite_span(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-axis (low, high) of the finite values over every leading axis; (-1, 1) if none."""
    flat = values.reshape(-1, values.shape[-1])
    finite = np.isfinite(flat)
    lo = np.where(finite, flat, np.inf).min(axis=0)
    hi = np.where(finite, flat, -np.inf).max(axis=0)
    none = ~finite.any(axis=0)
    return np.where(none, -1.0, lo), np.where(none, 1.0, hi)
