"""The steps of a gain search over any rate function: grid, Nelder-Mead, longest slot.

:mod:`shoal.certify.gain_search` gives them the certified convergence rate over a channel (TDMA
monodromies or delay roots) as ``rate(k2, slot_or_delay)``; they only evaluate it, and
their evaluations are counted up front against the search's time bound.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import scipy.optimize

from shoal.errors import ScenarioError

#: Grid factors around the starting gain, per component: at most ten times larger (a
#: larger gain asks more of the actuators than the design was made for; start from a
#: larger K2 to search higher).
GRID = np.logspace(-2, 1, 13)
#: The search's bounds, as factors of the starting gain.
BOUNDS = (GRID[0], GRID[-1])
#: Evaluations of a search, counted before it starts: the grid, Nelder-Mead's at most 300,
#: the start and the result.
SEARCH_EVALUATIONS = 13 * 13 + 300 + 2
#: Evaluations of the search for the longest slot or delay when no gain converges: the grid
#: at each of about 13 bisection steps.
LONGEST_EVALUATIONS = 14 * 13 * 13


def refuse_past(seconds: float, needed: float, what: str) -> None:
    """Refuse a search whose counted time passes its bound (ScenarioError, --search-gains).

    Parameters
    ----------
    seconds : float
        The bound (s).
    needed : float
        The counted time (s).
    what : str
        What is counted, for the message.
    """
    if needed > seconds:
        raise ScenarioError(
            "--search-gains",
            f"the search needs about {needed:.3g} s ({what}), more than its bound of "
            f"{seconds:.3g} s: use a smaller fleet (fewer agents or edges)",
        )


def polish(rate: Any, start: np.ndarray, best_k2: np.ndarray, best: float, at: float) -> np.ndarray:
    """Nelder-Mead in log coordinates from the best grid gain, within the grid's bounds.

    Parameters
    ----------
    rate : callable
        (k2, slot or delay) -> the certified convergence rate (1/s; -inf where Theorem 1
        fails).
    start : numpy.ndarray
        The starting gain (the grid's centre).
    best_k2 : numpy.ndarray
        The best grid gain.
    best : float
        Its rate.
    at : float
        The slot or delay (s).
    """
    low, high = np.log(start * BOUNDS[0]), np.log(start * BOUNDS[1])

    def cost(logk: np.ndarray) -> float:
        if np.any(logk < low - 1e-12) or np.any(logk > high + 1e-12):
            return 1e6
        value = rate(np.exp(logk), at)
        return 1e6 if not math.isfinite(value) else -value

    found = scipy.optimize.minimize(
        cost,
        np.log(best_k2),
        method="Nelder-Mead",
        options={"xatol": 1e-4, "fatol": 1e-7, "maxfev": 300},
    )
    k2 = np.exp(found.x)
    return k2 if rate(k2, at) > best else best_k2


def grid_best(rate: Any, start: np.ndarray, slot: float) -> tuple[np.ndarray, float]:
    """The best gain of the grid around ``start``, and its rate.

    Parameters
    ----------
    rate : callable
        (k2, slot or delay) -> the certified convergence rate (1/s; -inf where Theorem 1
        fails).
    start : numpy.ndarray
        The starting gain (the grid's centre).
    slot : float
        The slot or delay (s).
    """
    best_k2, best = start, -math.inf
    for a in GRID:
        for b in GRID:
            k2 = start * np.array([a, b])
            value = rate(k2, slot)
            if value > best:
                best_k2, best = k2, value
    return best_k2, best


def longest_round(rate: Any, start: np.ndarray, slot: float, n: int) -> float | None:
    """Bisect the slot for the longest at which some grid gain converges (None: none).

    Parameters
    ----------
    rate : callable
        (k2, slot or delay) -> the certified convergence rate (1/s; -inf where Theorem 1
        fails).
    start : numpy.ndarray
        The starting gain (the grid's centre).
    slot : float
        The channel's slot (s), the bisection's upper end.
    n : int
        Slots per round: the result is a round (s).
    """
    longest = longest_converging(rate, start, slot)
    return None if longest is None else n * longest


def longest_converging(rate: Any, start: np.ndarray, high: float) -> float | None:
    """The longest slot or delay in (0, ``high``] at which some grid gain converges.

    Bisected to 0.1 %; None when none converges at 1 ms.

    Parameters
    ----------
    rate : callable
        (k2, slot or delay) -> the certified convergence rate (1/s; -inf where Theorem 1
        fails).
    start : numpy.ndarray
        The starting gain (the grid's centre).
    high : float
        The bisection's upper end (s).
    """
    low = 1e-3
    if grid_best(rate, start, low)[1] <= 0:
        return None
    while high - low > 1e-3 * high:
        mid = math.sqrt(low * high)
        if grid_best(rate, start, mid)[1] > 0:
            low = mid
        else:
            high = mid
    return low


__all__ = [
    "BOUNDS",
    "GRID",
    "LONGEST_EVALUATIONS",
    "SEARCH_EVALUATIONS",
    "grid_best",
    "longest_converging",
    "longest_round",
    "polish",
    "refuse_past",
]
