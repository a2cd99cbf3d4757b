"""The figure of the links: the age of the information held, packets lost, links in range.

Drawn for results over a packet channel (TDMA), whose Dataset has ``information_age`` per
edge (receiver <- sender), ``packets_lost`` and, with a range limit, ``link_in_range`` and
``live_spanning_tree``.
"""

from __future__ import annotations

import textwrap
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from shoal.text import for_figure

if TYPE_CHECKING:
    import xarray as xr

#: Most edges drawn one by one (beyond it: the mean and the largest age).
DRAWN_EDGES = 12


def _edge_labels(ds: xr.Dataset) -> list[str]:
    """``i <- j`` for every edge (1-based agents)."""
    if "edge_receiver" not in ds.coords:
        return [f"edge {k + 1}" for k in range(ds.sizes["edge"])]
    pairs = zip(ds["edge_receiver"].values, ds["edge_sender"].values, strict=True)
    return [f"{int(i)} <- {int(j)}" for i, j in pairs]


def links(ds: xr.Dataset) -> Figure:
    """Information age per edge, packets lost, and (with a range limit) the links in range.

    Parameters
    ----------
    ds : xarray.Dataset
        A result over a packet channel (:func:`shoal.simulate`, or read back from result.nc).
    """
    ranged = "link_in_range" in ds
    rows = 3 if ranged else 2
    fig, axes = plt.subplots(
        rows,
        1,
        figsize=(7.4, 2.3 * rows),
        sharex=True,
        layout="constrained",
        gridspec_kw={"height_ratios": [2, 1, 1.2][:rows]},
    )
    t = ds["time"].values
    age = ds["information_age"].values
    labels = _edge_labels(ds)
    ax = axes[0]
    if age.shape[1] <= DRAWN_EDGES:
        for k, label in enumerate(labels):
            ax.plot(t, age[:, k], lw=0.9, label=label)
        ax.legend(fontsize=7, ncol=1, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    else:
        ax.plot(t, age.mean(axis=1), lw=1.2, label="mean over edges")
        ax.plot(t, age.max(axis=1), lw=0.9, label="oldest")
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    # the channel's description is long (kind, slots, loss, range): wrapped over the figure,
    # a single-axes title ran off both edges
    channel = for_figure(ds.attrs.get("channel", "channel"))
    fig.suptitle("\n".join(textwrap.wrap(channel, 90)), fontsize=9)
    ax.set(ylabel="age (s)", title="information held")
    ax.grid(True, alpha=0.3)
    lost = ds["packets_lost"].values
    received = ds["packets_received"].values
    total = lost[-1].sum() + received[-1].sum() if t.size else 0
    axes[1].plot(t, lost.sum(axis=1), color="#D55E00", lw=1.2)
    axes[1].set(
        ylabel="packets lost",
        title=f"{int(lost[-1].sum()) if t.size else 0} of {int(total)} packets lost",
    )
    axes[1].grid(True, alpha=0.3)
    axes[1].yaxis.set_major_locator(MaxNLocator(integer=True))  # counts: no 2.5 packets
    if ranged:
        _range_panel(axes[2], ds, labels)
    axes[-1].set_xlabel("time (s)")
    return fig


def _range_panel(ax: plt.Axes, ds: xr.Dataset, labels: list[str]) -> None:
    """Which links are in range over time (dark), and when the live graph has no tree."""
    t = ds["time"].values
    up = ds["link_in_range"].values.astype(float)
    if up.size and up.all():
        # a panel of one solid block says nothing: say it in words
        ax.set_yticks([])
        ax.text(
            0.5,
            0.5,
            f"all {up.shape[1]} links stay in range the whole run",
            ha="center",
            va="center",
            transform=ax.transAxes,
            fontsize=9,
        )
        ax.set_title("links in range", fontsize=9)
        return
    ax.imshow(
        up.T,
        aspect="auto",
        interpolation="nearest",
        cmap="Greys",
        vmin=0,
        vmax=1,
        extent=(t[0], t[-1], up.shape[1] - 0.5, -0.5),
    )
    if up.shape[1] <= DRAWN_EDGES:
        ax.set_yticks(range(up.shape[1]), labels, fontsize=7)
    title = "links in range (dark)"
    if "live_spanning_tree" in ds:
        tree = ds["live_spanning_tree"].values.astype(bool)
        share = 100.0 * tree.mean() if tree.size else 0.0
        title += f"; the live graph has a spanning tree {share:.0f} % of the time"
        broken = np.flatnonzero(~tree)
        if broken.size:
            ax.plot(t[broken], np.full(broken.size, -0.5), "|", color="#D55E00", ms=8)
    ax.set_title(title, fontsize=9)
