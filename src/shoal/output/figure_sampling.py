"""How many of a large fleet's agents a figure draws, and what a failed figure says.

A figure with one line per agent costs O(N) artists, and a legend entry per agent is
slower still: above :data:`DRAWN_AGENTS` agents the per-agent figures draw an evenly spread
sample and their titles say so; whole-fleet figures (snapshots, the graph) use one
collection instead. A figure that fails is a :class:`FigureWarning`, never a lost result.
"""

from __future__ import annotations

import numpy as np

#: Figures of one line per agent draw at most this many agents, evenly spread over the
#: fleet (a 10^4-agent legend alone took minutes); the title says how many.
DRAWN_AGENTS = 40
#: Legends name at most this many agents.
LEGEND_AGENTS = 12


def drawn_agents(n: int) -> np.ndarray:
    """The agents (0-based) a per-agent figure draws: all, or DRAWN_AGENTS spread evenly.

    Parameters
    ----------
    n : int
        Agents in the fleet.
    """
    if n <= DRAWN_AGENTS:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, DRAWN_AGENTS).round().astype(int))


def agent_label(k: int, place: int) -> str:
    """The legend entry of an agent: named for the first LEGEND_AGENTS drawn only.

    Parameters
    ----------
    k : int
        The agent (0-based).
    place : int
        Its place among the agents drawn (0-based).
    """
    return f"agent {k + 1}" if place < LEGEND_AGENTS else "_nolegend_"


def drawn_note(n: int) -> str:
    """`` (40 of 10000 agents drawn)`` when the figure leaves agents out, else nothing.

    Parameters
    ----------
    n : int
        Agents in the fleet.
    """
    shown = drawn_agents(n).size
    return f" ({shown} of {n} agents drawn)" if shown < n else ""


class FigureWarning(UserWarning):
    """A figure that could not be drawn; the result and the other figures are kept."""
