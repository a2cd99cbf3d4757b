"""Where the safety filter acted, marked on a trajectory figure."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from shoal.output.figure_sampling import drawn_agents

#: At most this many marks on one figure.
MARKS = 2000


def mark_safety(ax: plt.Axes, active: np.ndarray, east: np.ndarray, north: np.ndarray) -> None:
    """Small black crosses where the filter changed a drawn vehicle's command.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The trajectory figure's axes.
    active : numpy.ndarray
        ``safety_active`` (time, agent).
    east, north : numpy.ndarray
        The positions drawn (time, agent).
    """
    agents = np.asarray(drawn_agents(active.shape[1]))
    times, which = np.nonzero(active[:, agents])
    if times.size == 0:
        return
    keep = np.linspace(0, times.size - 1, min(times.size, MARKS)).astype(int)
    k = agents[which[keep]]
    ax.plot(
        east[times[keep], k],
        north[times[keep], k],
        "x",
        color="k",
        ms=4,
        mew=0.8,
        linestyle="none",
        label="safety filter acted",
    )
