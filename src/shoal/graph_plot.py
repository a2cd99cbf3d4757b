"""A figure of the communication graph: who hears whom, the root component marked.

Agents sit on a circle (numbered 1..N); an arrow runs from sender j to receiver i for every
w_ij > 0 (the receiver-row convention: W[i, j] > 0 means agent i hears agent j), its width
growing with the weight. The agents of the root component (those the whole fleet hears,
directly or not) are drawn filled and listed in the title; without a spanning tree, each
root component is named.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from shoal.graph import Topology
from shoal.text import for_figure

#: Above this many agents the figure draws no labels and thin arrows.
LABELLED_AGENTS = 40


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
    wmax = float(np.max(weights)) if len(weights) else 1.0
    for i, j, w in zip(receivers, senders, weights, strict=True):
        ax.annotate(
            "", xy=xy[i], xytext=xy[j],
            arrowprops={
                "arrowstyle": "-|>", "color": "0.35", "shrinkA": 9, "shrinkB": 9,
                "lw": (0.6 + 1.6 * w / wmax) if labelled else 0.3,
                "connectionstyle": "arc3,rad=0.08",
            },
        )  # fmt: skip
    for k in range(n):
        root = k in roots
        ax.plot(*xy[k], "o", ms=16 if labelled else 4, mfc=colour if root else "white",
                mec=colour, mew=1.5)  # fmt: skip
        if labelled:
            ax.text(*xy[k], str(k + 1), ha="center", va="center", fontsize=8,
                    color="white" if root else "black")  # fmt: skip
    if tree.has_spanning_tree:
        status = f"root component (filled): {', '.join(str(a + 1) for a in sorted(roots)[:12])}"
        if len(roots) > 12:
            status += f", ... ({len(roots)} agents)"
    else:
        parts = ", ".join(
            "{" + ", ".join(str(a + 1) for a in c[:6]) + "}" for c in tree.root_components[:6]
        )
        status = f"NO spanning tree: {len(tree.root_components)} root components (filled) {parts}"
    ax.set_title(f"{for_figure(title)}\narrow j -> i: agent i hears agent j\n{status}", fontsize=9)
    ax.set_xlim(-1.25, 1.25)
    ax.set_ylim(-1.25, 1.25)
    ax.set_aspect("equal")
    ax.axis("off")
    return fig
