"""The closest approach of two agents over a run: pairwise for small fleets, a k-d tree above.

The pairwise route holds an N x N matrix per output time; above :data:`PAIRWISE_AGENTS`
agents a k-d tree per time answers in O(N log N) memory and time (a 10^5-agent fleet needed
80 GB pairwise).
"""

from __future__ import annotations

import numpy as np

#: Largest fleet whose distances are taken pair by pair.
PAIRWISE_AGENTS = 200


def minimum_distance(position: np.ndarray) -> tuple[float, int, tuple[int, int]]:
    """Smallest distance between any two agents over (time, agent, axis): value, time index, pair.

    The pair is 0-based. Pairwise time by time for small fleets (memory N^2 per output
    time); above 200 agents a k-d tree per time (O(N log N), as :func:`minimum_distances`).

    Parameters
    ----------
    position : numpy.ndarray
        Positions shaped (time, agent, axis).
    """
    n = position.shape[1]
    if n < 2:
        return float("inf"), 0, (0, 0)
    best, when, pair = np.inf, 0, (0, 1)
    if n > PAIRWISE_AGENTS:
        from scipy.spatial import cKDTree

        for k in range(position.shape[0]):
            finite = np.all(np.isfinite(position[k]), axis=-1)
            if finite.sum() < 2:
                continue
            rows = np.flatnonzero(finite)
            d, nearest = cKDTree(position[k, rows]).query(position[k, rows], k=2)
            j = int(np.argmin(d[:, 1]))
            if d[j, 1] < best:
                a, b = int(rows[j]), int(rows[nearest[j, 1]])
                best, when, pair = float(d[j, 1]), k, (min(a, b), max(a, b))
        return best, when, pair
    iu = np.triu_indices(n, 1)
    for k in range(position.shape[0]):
        d = np.linalg.norm(position[k][:, None, :] - position[k][None, :, :], axis=-1)[iu]
        d[np.isnan(d)] = np.inf  # a vehicle that left the fleet (NaN) is nobody's neighbour
        j = int(np.argmin(d))
        if d[j] < best:
            best, when, pair = float(d[j]), k, (int(iu[0][j]), int(iu[1][j]))
    return best, when, pair


def minimum_distances(position: np.ndarray) -> np.ndarray:
    """Per run, the smallest distance between two agents over (time, run, agent, axis).

    Pairwise for small fleets; a k-d tree per time and run above 200 agents.

    Parameters
    ----------
    position : numpy.ndarray
        Positions shaped (time, run, agent, axis).
    """
    n_times, n_runs, n = position.shape[:3]
    if n < 2:
        return np.full(n_runs, np.inf)
    if n > PAIRWISE_AGENTS:
        from scipy.spatial import cKDTree

        out = np.full(n_runs, np.inf)
        for k in range(n_times):
            for b in range(n_runs):
                here = position[k, b][np.all(np.isfinite(position[k, b]), axis=-1)]
                if here.shape[0] >= 2:
                    d, _ = cKDTree(here).query(here, k=2)
                    out[b] = min(out[b], float(d[:, 1].min()))
        return out
    best = np.full(n_runs, np.inf)  # squared distances; the root of the least at the end
    chunk = max(1, 4_000_000 // (n_runs * n * position.shape[-1]))  # times per block
    for lo in range(0, n_times, chunk):
        p = position[lo : lo + chunk]
        for i in range(n - 1):
            # agent i against every later agent, over the block's times and runs at once
            diff = p[:, :, i + 1 :, :] - p[:, :, i : i + 1, :]
            d2 = np.einsum("trjk,trjk->trj", diff, diff)
            best = np.fmin(best, np.fmin.reduce(d2, axis=(0, 2)))  # NaN: a vehicle lost
    return np.sqrt(best)


__all__ = ["PAIRWISE_AGENTS", "minimum_distance", "minimum_distances"]
