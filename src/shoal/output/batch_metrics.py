"""A sweep batch's metrics in one compiled pass over its arrays (no per-run objects).

For a batch of finished runs (every sample finite, no fleet events) the formation error
E(t) of every run, its closest approach, its peak |u| and its control energy come from one
pass over the position, velocity and control arrays, in memory order, instead of a
dozen numpy passes with their temporaries (:func:`shoal.output.metrics.run_metrics`, which
stays the reference and the route for everything else: the tests hold the two equal to
1e-12 relative).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from shoal.output.closest_approach import PAIRWISE_AGENTS, minimum_distances
from shoal.output.metrics import settling_times


@njit(cache=True, nogil=True)
def _pass(time, position, velocity, control, fx, fv, cx, cv, pairwise, run_major):
    """E (T, B), and per run the least squared distance, the peak |u|^2 and the energy.

    The arrays are indexed (T, B, N, n); ``run_major`` says that they lie in memory run by
    run (a transposed view, as superposition makes them) rather than time by time. The
    pass walks them in memory order either way (the other order strides across samples:
    4x slower at 256 runs); each run's sums are taken in the same order in both.
    """
    n_times, n_runs, n_agents, n_axes = position.shape
    error = np.empty((n_times, n_runs))
    closest = np.full(n_runs, np.inf)
    peak = np.zeros(n_runs)
    energy = np.zeros(n_runs)
    previous = np.zeros(n_runs)
    own = 1 if fx.shape[1] > 1 else 0  # one formation per run, or one for all
    outer, inner = (n_runs, n_times) if run_major else (n_times, n_runs)
    for first in range(outer):
        for second in range(inner):
            k, b = (second, first) if run_major else (first, second)
            fb = b * own
            worst = 0.0
            power = 0.0
            for i in range(n_agents):
                squared = 0.0
                for a in range(n_axes):
                    ex = position[k, b, i, a] - fx[k, fb, i, a] - cx[k, b, a]
                    ev = velocity[k, b, i, a] - fv[k, fb, i, a] - cv[k, b, a]
                    squared += ex * ex + ev * ev
                worst = max(worst, squared)
                u2 = 0.0
                for a in range(n_axes):
                    u2 += control[k, b, i, a] * control[k, b, i, a]
                peak[b] = max(peak[b], u2)
                power += u2
                if pairwise:
                    for j in range(i + 1, n_agents):
                        d2 = 0.0
                        for a in range(n_axes):
                            d = position[k, b, j, a] - position[k, b, i, a]
                            d2 += d * d
                        closest[b] = min(closest[b], d2)
            error[k, b] = math.sqrt(worst)
            if k > 0:
                energy[b] += 0.5 * (time[k] - time[k - 1]) * (previous[b] + power)
            previous[b] = power
    return error, closest, peak, energy


def batch_metrics(
    time: np.ndarray,
    position: np.ndarray,
    velocity: np.ndarray,
    control: np.ndarray,
    formation: tuple[np.ndarray, np.ndarray],
    centre: tuple[np.ndarray, np.ndarray],
) -> dict[str, np.ndarray]:
    """The sweep metrics of a batch of finished runs, one value per run, and E(t).

    Parameters
    ----------
    time : numpy.ndarray
        (T,) output times (s).
    position, velocity, control : numpy.ndarray
        (T, run, agent, axis), every sample finite.
    formation : tuple of numpy.ndarray
        m_x, m_v: (T, run or 1, agent, axis).
    centre : tuple of numpy.ndarray
        c_x, c_v: (T, run, axis).

    Returns
    -------
    dict
        ``error`` (T, run) and, per run, final_error, settling_time_1pct,
        settling_time_1e-3, min_distance, peak_control and control_energy, as
        :func:`shoal.output.metrics.run_metrics` defines them.
    """
    t = np.ascontiguousarray(time, dtype=float)
    pairwise = position.shape[2] <= PAIRWISE_AGENTS
    position, velocity, control = (
        np.asarray(values, dtype=float) for values in (position, velocity, control)
    )
    error, closest, peak, energy = _pass(
        t,
        position,
        velocity,
        control,
        np.ascontiguousarray(formation[0], dtype=float),
        np.ascontiguousarray(formation[1], dtype=float),
        np.ascontiguousarray(centre[0], dtype=float),
        np.ascontiguousarray(centre[1], dtype=float),
        pairwise,
        position.strides[1] > position.strides[0],
    )
    e0 = error[0]
    runs = error.shape[1]
    return {
        "error": error,
        "final_error": error[-1].copy(),
        "settling_time_1pct": np.where(e0 > 0, settling_times(t, error, 0.01 * e0), 0.0),
        "settling_time_1e-3": settling_times(t, error, np.full(runs, 1e-3)),
        "min_distance": np.sqrt(closest) if pairwise else minimum_distances(position),
        "peak_control": np.sqrt(peak),
        "control_energy": energy if t.size > 1 else np.zeros(runs),
    }


__all__ = ["batch_metrics"]
