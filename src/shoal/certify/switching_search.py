"""The worst switching found by search: periodic sequences of graphs, each held a dwell.

A periodic switching sequence (graph sigma_k held tau_k, k = 1..L, then again) maps the
disagreement over one period by the product of the pieces' exponentials; the sequence
diverges iff that monodromy's spectral radius exceeds 1. Its growth rate is
ln(rho) / period (1/s; negative: it converges). The search tries every cyclic sequence of up
to :data:`SEARCH_LENGTH` pieces with no graph twice in a row, each held one or two dwells,
and returns the fastest-growing. It is a search, not a proof: a converging answer says that
no sequence it tried diverges; a diverging one is an exact counterexample (docs/resilience.md).
"""

from __future__ import annotations

import functools
import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

#: Longest periodic sequence tried (pieces per period).
SEARCH_LENGTH = 4
#: Each piece is held this many dwells.
HOLD_MULTIPLES = (1, 2)
#: Most monodromies one search may form.
MAX_PRODUCTS = 200_000
#: The dwell scan's step down (a factor) and its floor (a share of the start).
SCAN_FACTOR = 0.9
SCAN_FLOOR = 1e-3


@dataclass(frozen=True)
class WorstSwitching:
    """The fastest-growing periodic sequence the search found at one dwell.

    Attributes
    ----------
    dwell : float
        The least hold (s).
    growth : float
        ln(spectral radius of the period's map) / period (1/s): > 0 diverges.
    sequence : tuple of int
        The graphs of one period, 0-based.
    holds : tuple of float
        How long each is held (s).
    """

    dwell: float
    growth: float
    sequence: tuple[int, ...]
    holds: tuple[float, ...]


@functools.cache
def sequences(n_graphs: int) -> tuple[tuple[tuple[int, ...], tuple[int, ...]], ...]:
    """Every cyclic sequence and hold pattern the search tries (built once per count).

    Parameters
    ----------
    n_graphs : int
    """
    out = []
    for length in range(2, SEARCH_LENGTH + 1):
        for seq in itertools.product(range(n_graphs), repeat=length):
            if any(seq[k] == seq[(k + 1) % length] for k in range(length)) or seq[0] != min(seq):
                continue
            for holds in itertools.product(HOLD_MULTIPLES, repeat=length):
                out.append((seq, holds))
    if len(out) > MAX_PRODUCTS:
        raise ValueError(f"{len(out)} sequences to try, past {MAX_PRODUCTS}")
    return tuple(out)


def worst_switching(ms: Sequence[np.ndarray], dwell: float) -> WorstSwitching:
    """The fastest-growing periodic switching the search finds at ``dwell``.

    Parameters
    ----------
    ms : sequence of numpy.ndarray
        Each graph's disagreement matrix (:func:`shoal.certify.switching.disagreement_matrix`).
    dwell : float
        The least time a graph is held (s), > 0.
    """
    pieces = {(g, k): sla.expm(m * (k * dwell)) for g, m in enumerate(ms) for k in HOLD_MULTIPLES}
    best = None
    for seq, holds in sequences(len(ms)):
        step = np.eye(ms[0].shape[0])
        for g, k in zip(seq, holds, strict=True):
            step = pieces[(g, k)] @ step
        radius = float(np.abs(np.linalg.eigvals(step)).max())
        period = dwell * sum(holds)
        growth = float(np.log(radius) / period) if radius > 0 else -np.inf
        if best is None or growth > best.growth + 1e-12:  # the shortest of equal ones
            best = WorstSwitching(dwell, growth, seq, tuple(dwell * k for k in holds))
    assert best is not None
    return best


#: Bisection steps between the last converging and the first diverging dwell of the scan.
REFINE_STEPS = 12


def first_divergence(ms: Sequence[np.ndarray], start: float) -> WorstSwitching | None:
    """Scanning down from ``start`` (s), the longest dwell at which the search finds divergence.

    Down by SCAN_FACTOR until a sequence diverges, then bisected to 0.1 % between the two
    last dwells. None when no dwell down to SCAN_FLOOR x start diverges.

    Parameters
    ----------
    ms : sequence of numpy.ndarray
    start : float
        The dwell to scan down from (the proven one), > 0.
    """
    above, dwell = start, start
    while dwell >= SCAN_FLOOR * start:
        worst = worst_switching(ms, dwell)
        if worst.growth > 0:
            for _ in range(REFINE_STEPS):  # the boundary of what the search finds
                mid = 0.5 * (dwell + above)
                trial = worst_switching(ms, mid)
                if trial.growth > 0:
                    dwell, worst = mid, trial
                else:
                    above = mid
            return worst
        above, dwell = dwell, dwell * SCAN_FACTOR
    return None
