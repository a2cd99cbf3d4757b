"""Fleet events on the figures: when the graph changed, where a vehicle was lost.

A run with events (docs/resilience.md) records each piece's u1~ (``piece_left_eigenvector``)
and which vehicles are still in the fleet (``in_fleet``); the measured centre of the fleet
at a time is weighted by the u1~ of the graph in force then, over the vehicles in it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import matplotlib.pyplot as plt
import numpy as np

if TYPE_CHECKING:  # xarray loads on first use
    import xarray as xr

#: The colour of event marks (Okabe-Ito vermillion).
EVENT_COLOUR = "#D55E00"


def centre_weights(ds: xr.Dataset) -> np.ndarray:
    """(time, agent) u1~ of the graph in force at each output time (NaN: no spanning tree).

    Parameters
    ----------
    ds : xarray.Dataset
        A run.
    """
    t = ds["time"].values
    if "piece_start" not in ds.coords:
        return np.broadcast_to(ds["left_eigenvector"].values, (t.size, ds.sizes["agent"]))
    starts = ds["piece_start"].values
    piece = np.searchsorted(starts, t + 1e-9, side="right") - 1
    return ds["piece_left_eigenvector"].values[piece]


def measured_centre(ds: xr.Dataset, values: np.ndarray) -> np.ndarray:
    """(time, axis) the u1~-weighted mean of ``values`` (time, agent, axis) over the fleet.

    Parameters
    ----------
    ds : xarray.Dataset
        A run.
    values : numpy.ndarray
        Positions, or offsets x - m, per agent.
    """
    weights = centre_weights(ds)
    present = np.where(np.isnan(values), 0.0, values)  # a lost vehicle weighs zero
    return np.einsum("tj,tjk->tk", weights, present)


def mark_event_times(ax: plt.Axes, ds: xr.Dataset) -> None:
    """Dotted vertical lines at the event times of a time plot (nothing without events).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    ds : xarray.Dataset
    """
    if "piece_start" not in ds.coords:
        return
    for k, t in enumerate(ds["piece_start"].values[1:]):
        ax.axvline(
            float(t),
            color=EVENT_COLOUR,
            ls=":",
            lw=1.0,
            label="fleet event" if k == 0 else None,
        )


def mark_losses(ax: plt.Axes, ds: xr.Dataset, east: np.ndarray, north: np.ndarray) -> None:
    """A cross where each lost vehicle was last seen, on a trajectory figure.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    ds : xarray.Dataset
    east, north : numpy.ndarray
        The positions drawn (time, agent).
    """
    if "in_fleet" not in ds:
        return
    in_fleet = ds["in_fleet"].values.astype(bool)
    lost = np.flatnonzero(~in_fleet[-1])
    if lost.size == 0:
        return
    last = np.array([np.flatnonzero(in_fleet[:, k])[-1] for k in lost])
    ax.plot(
        east[last, lost],
        north[last, lost],
        "X",
        color=EVENT_COLOUR,
        ms=11,
        mec="k",
        mew=0.6,
        linestyle="none",
        label="vehicle lost",
    )
