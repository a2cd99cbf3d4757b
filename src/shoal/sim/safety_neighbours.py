"""Who is near whom: neighbour lists from a uniform grid, O(N) per build, not O(N^2).

Each run's agents are counted into square cells of side at least the cutoff (a counting
sort), and each agent's list holds the agents of its 3 x 3 block of cells within the
cutoff. The grid covers the fleet's bounding box; when that box would need more than
:data:`CELLS_PER_AGENT` cells per agent (a fleet spread thin) the cells grow, which keeps
the memory O(N) and the lists exact (a larger cell only adds candidates the distance test
drops).

The filter builds its lists with a skin (Verlet lists): built at cutoff = range + skin,
they hold every pair within range until some agent has moved skin / 2 from where it was at
the build (:func:`moved_beyond`), so a build serves many RK4 stages.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: At most this many grid cells per agent.
CELLS_PER_AGENT = 4


@njit(cache=True, nogil=True)
def build_lists(position, cutoff, reference):
    """Every agent's neighbours within ``cutoff``, per run: (start, items).

    Agent i of run b has neighbours ``items[start[b, i]:start[b, i + 1]]`` (0-based agent
    numbers of the same run). Agents with a non-finite position have none and are nobody's.
    ``reference`` (B, N, 2) receives the positions the lists were built at.

    Parameters
    ----------
    position : (B, N, 2)
        The agents' positions (m).
    cutoff : float
        The list's radius (m).
    reference : (B, N, 2)
        Receives a copy of ``position``.
    """
    n_batch, n = position.shape[0], position.shape[1]
    start = np.zeros((n_batch, n + 1), dtype=np.int64)
    capacity = max(16, 8 * n * n_batch)
    items = np.empty(capacity, dtype=np.int64)
    used = 0
    cutoff2 = cutoff * cutoff
    for b in range(n_batch):
        x0 = np.inf
        y0 = np.inf
        x1 = -np.inf
        y1 = -np.inf
        for i in range(n):
            reference[b, i, 0] = position[b, i, 0]
            reference[b, i, 1] = position[b, i, 1]
            x, y = position[b, i, 0], position[b, i, 1]
            if math.isfinite(x) and math.isfinite(y):
                x0, x1 = min(x0, x), max(x1, x)
                y0, y1 = min(y0, y), max(y1, y)
        if not x0 <= x1:
            for i in range(n + 1):
                start[b, i] = used
            continue
        cell = max(cutoff, 1e-300)
        while ((x1 - x0) / cell + 1.0) * ((y1 - y0) / cell + 1.0) > CELLS_PER_AGENT * n + 16:
            cell *= 2.0
        nx = int((x1 - x0) / cell) + 1
        ny = int((y1 - y0) / cell) + 1
        count = np.zeros(nx * ny + 1, dtype=np.int64)
        where = np.full(n, -1, dtype=np.int64)
        for i in range(n):
            x, y = position[b, i, 0], position[b, i, 1]
            if math.isfinite(x) and math.isfinite(y):
                where[i] = min(int((x - x0) / cell), nx - 1) * ny + min(
                    int((y - y0) / cell), ny - 1
                )
                count[where[i] + 1] += 1
        for c in range(nx * ny):
            count[c + 1] += count[c]
        order = np.empty(n, dtype=np.int64)
        fill = count[:-1].copy()
        for i in range(n):
            if where[i] >= 0:
                order[fill[where[i]]] = i
                fill[where[i]] += 1
        for i in range(n):
            start[b, i] = used
            if where[i] < 0:
                continue
            cx, cy = where[i] // ny, where[i] % ny
            for gx in range(max(cx - 1, 0), min(cx + 2, nx)):
                for gy in range(max(cy - 1, 0), min(cy + 2, ny)):
                    c = gx * ny + gy
                    for slot in range(count[c], count[c + 1]):
                        j = order[slot]
                        if j == i:
                            continue
                        dx = position[b, i, 0] - position[b, j, 0]
                        dy = position[b, i, 1] - position[b, j, 1]
                        if dx * dx + dy * dy > cutoff2:
                            continue
                        if used == items.size:
                            grown = np.empty(2 * items.size, dtype=np.int64)
                            grown[:used] = items[:used]
                            items = grown
                        items[used] = j
                        used += 1
        start[b, n] = used
    return start, items[:used]


@njit(cache=True, nogil=True)
def moved_beyond(position, reference, reach):
    """Whether any agent is farther than ``reach`` from its reference position.

    A non-finite position counts as not moved (its run has diverged and is frozen).

    Parameters
    ----------
    position, reference : (B, N, 2)
        Now, and at the lists' build.
    reach : float
        Half the lists' skin (m).
    """
    reach2 = reach * reach
    for b in range(position.shape[0]):
        for i in range(position.shape[1]):
            dx = position[b, i, 0] - reference[b, i, 0]
            dy = position[b, i, 1] - reference[b, i, 1]
            if dx * dx + dy * dy > reach2:
                return True
    return False


__all__ = ["CELLS_PER_AGENT", "build_lists", "moved_beyond"]
