"""A figure of the communication graph: who hears whom, the root component marked.

Agents sit on a circle (numbered 1..N); an arrow runs from sender j to receiver i for every
w_ij > 0 (the receiver-row convention: W[i, j] > 0 means agent i hears agent j), its width
growing with the weight. The agents of the root component (those the whole fleet hears,
directly or not) are drawn filled and listed in the title; without a spanning tree, each
root component is named. Vehicles and links whose single loss breaks the spanning tree
(critical, docs/resilience.md) are drawn in red on labelled figures: a ring round a vehicle,
a red arrow for a link.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure

from shoal.certify.resilience import critical_links, critical_vehicles, vehicle_losses
from shoal.graph.topology import Topology
from shoal.text import for_figure

#: Above this many agents the figure draws no labels, and lines in one collection.
LABELLED_AGENTS = 40
#: At most this many edges are drawn (every k-th past it, said in the title): a figure
#: never costs more than the run it shows.
DRAWN_EDGES = 20_000


#: The colour of critical vehicles and links (a single loss breaks the spanning tree).
CRITICAL = "#CC0000"


def _critical(topology: Topology) -> tuple[set[int], set[tuple[int, int]]]:
    """The critical vehicles and links (sender, receiver) of a small graph, 0-based."""
    losses = vehicle_losses(topology, np.zeros(2), None)
    return set(critical_vehicles(losses)), set(critical_links(topology))


def _ring(ax: plt.Axes, xy: np.ndarray, vehicles: set[int]) -> None:
    """A red ring round each critical vehicle."""
    if vehicles:
        ring = np.array(sorted(vehicles))
        ax.scatter(
            xy[ring, 0], xy[ring, 1], s=520, facecolors="none", edgecolors=CRITICAL, linewidths=2.0
        )


def graph_figure(topology: Topology, title: str = "communication graph") -> Figure:
    """Draw ``topology``: arrows sender -> receiver, root component filled.

    Parameters
    ----------
    topology : Topology
        Receiver-row convention: W[i, j] > 0 means agent i hears agent j.
    title : str
        The figure's title (the scenario's name).
    """
    n = topology.n_agents
    angle = np.pi / 2 - 2 * np.pi * np.arange(n) / max(n, 1)
    xy = np.column_stack([np.cos(angle), np.sin(angle)])
    receivers, senders, weights = topology.edges
    tree = topology.spanning_tree()
    if tree.has_spanning_tree:
        roots, colour = set(tree.roots), "#0072B2"
    else:  # every root component, in warning orange
        roots, colour = {a for c in tree.root_components for a in c}, "#D55E00"
    fig, ax = plt.subplots(figsize=(5.2, 5.4), layout="constrained")
    labelled = n <= LABELLED_AGENTS
    weak_vehicles, weak_links = _critical(topology) if labelled else (set(), set())
    wmax = float(np.max(weights)) if len(weights) else 1.0
    if labelled:  # a few arrows: one annotation each, curved so that i <-> j is two
        for i, j, w in zip(receivers, senders, weights, strict=True):
            ax.annotate(
                "",
                xy=xy[i],
                xytext=xy[j],
                arrowprops={
                    "arrowstyle": "-|>",
                    "color": CRITICAL if (int(j), int(i)) in weak_links else "0.35",
                    "shrinkA": 9,
                    "shrinkB": 9,
                    "lw": 0.6 + 1.6 * w / wmax,
                    "connectionstyle": "arc3,rad=0.08",
                },
            )
    else:  # one collection: O(N + E), every STEP-th edge past DRAWN_EDGES
        step = max(1, -(-len(receivers) // DRAWN_EDGES))
        drawn = slice(None, None, step)
        segments = np.stack([xy[senders[drawn]], xy[receivers[drawn]]], axis=1)
        ax.add_collection(LineCollection(segments, colors="0.35", linewidths=0.2, alpha=0.5))
    filled = np.zeros(n, dtype=bool)
    filled[list(roots)] = True
    for mask, face in ((filled, colour), (~filled, "white")):  # two scatters, not N markers
        ax.scatter(
            xy[mask, 0],
            xy[mask, 1],
            s=256 if labelled else 6,
            c=face,
            edgecolors=colour,
            linewidths=1.5 if labelled else 0.4,
            zorder=3,
        )
    _ring(ax, xy, weak_vehicles)
    if labelled:
        for k in range(n):
            ax.text(
                *xy[k],
                str(k + 1),
                ha="center",
                va="center",
                fontsize=8,
                zorder=4,
                color="white" if filled[k] else "black",
            )
    if tree.has_spanning_tree:
        status = f"root component (filled): {', '.join(str(a + 1) for a in sorted(roots)[:12])}"
        if len(roots) > 12:
            status += f", ... ({len(roots)} agents)"
    else:
        parts = ", ".join(
            "{" + ", ".join(str(a + 1) for a in c[:6]) + "}" for c in tree.root_components[:6]
        )
        status = f"NO spanning tree: {len(tree.root_components)} root components (filled) {parts}"
    how = "arrow j -> i: agent i hears agent j"
    if weak_vehicles or weak_links:
        status += "; red: critical (a single loss breaks the tree)"
    if not labelled:
        how = f"line j - i: agent i hears agent j ({len(receivers)} edges"
        shown = -(-len(receivers) // max(1, -(-len(receivers) // DRAWN_EDGES)))
        how += f", {shown} drawn)" if shown < len(receivers) else ")"
    ax.set_title(f"{for_figure(title)}\n{how}\n{status}", fontsize=9)
    ax.set_xlim(-1.25, 1.25)
    ax.set_ylim(-1.25, 1.25)
    ax.set_aspect("equal")
    ax.axis("off")
    return fig
