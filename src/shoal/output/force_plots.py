"""The forces figure: each vehicle's applied forces and moments against its actuator limits."""

from __future__ import annotations

from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from shoal import roles
from shoal.output.figure_sampling import (
    agent_label,
    drawn_agents,
)

if TYPE_CHECKING:  # figures of a Dataset take one; sweep figures need no xarray
    import xarray as xr
from shoal.output.plots import _label, _legend_outside, agent_style


def forces(ds: xr.Dataset) -> Figure:
    """The actuator effort of each channel against time; saturated samples marked.

    The vehicle declares the variables (:mod:`shoal.roles`): for a 3-DOF AUV, the surge
    force, sway force and yaw moment, with their saturation.

    Parameters
    ----------
    ds : xarray.Dataset
        A result of :func:`shoal.simulate` (or read back from result.nc).
    """
    effort = ds[roles.in_dataset(ds, roles.ACTUATOR)]
    labels = roles.channel_labels(effort.attrs, effort.shape[-1])
    fig, axes = plt.subplots(
        len(labels), 1, figsize=(6.4, 2.2 * len(labels)), sharex=True, layout="constrained"
    )
    axes = np.atleast_1d(axes)
    t = ds["time"].values
    tau = effort.values
    saturation = roles.in_dataset(ds, roles.SATURATION)
    sat = np.zeros(tau.shape, bool) if saturation is None else ds[saturation].values.astype(bool)
    limits = np.atleast_1d(ds.attrs.get("vehicle_limits", []))
    for d, (ax, label) in enumerate(zip(axes, labels, strict=True)):
        for place, k in enumerate(drawn_agents(tau.shape[1])):
            color = agent_style(k)["color"]
            ax.plot(t, tau[:, k, d], color=color, lw=1.0, label=agent_label(k, place))
            hit = sat[:, k, d]
            if hit.any():
                ax.plot(t[hit], tau[hit, k, d], "|", color=color, ms=6)
        # limits drawn where they bound these very channels (a torpedo limits its rudder's
        # angle and rate, not the force channels drawn here)
        own_channels = saturation is not None and "channels" in ds[saturation].attrs
        if limits.size == len(labels) and not own_channels:
            for sign in (-1, 1):
                ax.axhline(sign * limits[d], color="k", ls=":", lw=0.8)
        ax.set_ylabel(label)
    share = 100.0 * sat.any(axis=-1).mean()
    axes[0].set_title(
        f"{_label(ds)}: actuator effort, {share:.0f}% of samples saturated (ticks)", fontsize=10
    )
    _legend_outside(axes[0])
    axes[-1].set_xlabel("time (s)")
    return fig
