"""What a certificate's computation costs, counted before any of it is done.

**Delay roots.**
One evaluation of the rightmost real part (:func:`shoal.certify.delay_spectrum.rightmost_real_part`)
solves, per system of n states, a dense eigenvalue problem of n (m + 1) unknowns
(m = max(COLLOCATION_POINTS, 2 n) Chebyshev intervals) and refines REFINED_ROOTS n of its
eigenvalues by Newton's method. Its time is modelled as

    t = sum over systems of  A k^3 + B n + C,   k = n (m + 1),

with A, B, C measured on a 2-core machine (one evaluation: 3.1 ms per 2 x 2 shape mode,
31 ms for the whole system of 4 agents, 68 ms at 6, 190 ms at 8; the model gives 5.2, 24,
55 and 216 ms). The margin's scan and the gain search count their evaluations against a
budget before they start, and what would not fit is refused with the figure.

**The age bound** (:mod:`shoal.certify.age_tolerance`) is an H-infinity norm of 2N states and 2E
inputs: its SVDs of 2E x 2E count the edges (:func:`age_seconds`).

**TDMA rounds.** One round's monodromy (:func:`shoal.certify.tdma_monodromy.round_monodromy`) is
a matrix exponential and one product per slot of d x d matrices, d = 4 N for messages and
2 N + 2 E for relative information (one held value per edge: the edges count, not only
the agents); its spectrum is one more eigenvalue problem of d. Modelled as
(N + 30) D d^3 + A d^3, measured at 0.5 s for a complete graph of 20 agents (d = 800; the
model: 1.9 s) and 0.26 s for a cycle of 100 on messages (d = 400; the model: 0.9 s). A
complete graph of 40 on relative information (d = 3200) needs about 160 s per round, of
150 about 10^6 s and 16 GB per matrix: refused.

**The loss estimate** (:mod:`shoal.certify.loss_estimate`) steps R realisations of the same
2 N + 2 E states through every slot of every round: one product of d x d by d x R per
slot, and a few array operations per slot and sender (measured: a complete graph of 20
agents, d = 800, 2000 slots of 200 realisations, 8.6 s, the model 14 s; a ring of 40, d =
160, 1.1-1.7 s, the model 2.0 s). A complete graph of 40 needs about 450 s: refused.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from shoal.certify.links import Information

#: Seconds per cubed unknown of one collocation eigenvalue problem.
SECONDS_PER_CUBE = 1.3e-9
#: Seconds per state of Newton's refinement (REFINED_ROOTS n candidates, stepped together).
SECONDS_PER_STATE = 5e-4
#: Seconds per system of fixed overhead.
SECONDS_PER_SYSTEM = 2e-3
#: Seconds per d^3 of one dense product of the monodromy.
SECONDS_PER_PRODUCT = 5e-11
#: Products' worth of one matrix exponential.
EXPONENTIAL_PRODUCTS = 30
#: The TDMA verdict (its monodromies, and the slot scan of small fleets) may take this long (s).
ROUND_SECONDS = 30.0
#: The age bound's H-infinity norm may take this long (s).
AGE_SECONDS = 20.0
#: Seconds per cubed size of one complex SVD (the norm's lower bound per frequency).
SECONDS_PER_SVD_CUBE = 2.5e-9
#: Bisection steps of the norm, counted (doubling up, then to NORM_TOLERANCE).
NORM_STEPS = 40
#: The loss estimate may take this long (s).
LOSS_SECONDS = 20.0
#: Seconds of fixed array work per slot of the loss estimate (loss draws, the held values).
SECONDS_PER_SLOT = 2.5e-4
#: The scan for a delay margin may take this long (s).
SCAN_SECONDS = 60.0
#: A gain search over a delay may take this long (s).
SEARCH_SECONDS = 120.0

DelaySystem = Callable[[float], tuple[np.ndarray, np.ndarray]]


def evaluation_seconds(systems: Sequence[DelaySystem], collocation_points: int) -> float:
    """The modelled time of one rightmost-real-part evaluation of ``systems`` (s).

    Parameters
    ----------
    systems : sequence of callables
        tau -> (M0, M1) (:func:`shoal.certify.delay_spectrum.delay_systems`).
    collocation_points : int
        The collocation's least number of Chebyshev intervals.
    """
    total = 0.0
    for system in systems:
        n = system(0.0)[0].shape[0]
        k = n * (max(collocation_points, 2 * n) + 1)
        total += SECONDS_PER_CUBE * k**3 + SECONDS_PER_STATE * n + SECONDS_PER_SYSTEM
    return total


def monodromy_size(n_agents: int, n_edges: int, information: Information) -> int:
    """d, the side of a round's monodromy: 4 N (messages) or 2 N + 2 E (relative).

    Parameters
    ----------
    n_agents, n_edges : int
        The graph's agents and edges.
    information : Information
        ``messages`` or ``relative``.
    """
    return 4 * n_agents if information == Information.MESSAGES else 2 * n_agents + 2 * n_edges


def round_seconds(n_agents: int, n_edges: int, information: Information) -> float:
    """The modelled time of one round's monodromy and its spectrum (s).

    Parameters
    ----------
    n_agents, n_edges : int
        The graph's agents and edges.
    information : Information
        ``messages`` or ``relative``.
    """
    d = float(monodromy_size(n_agents, n_edges, information))
    return (n_agents + EXPONENTIAL_PRODUCTS) * SECONDS_PER_PRODUCT * d**3 + SECONDS_PER_CUBE * d**3


def age_seconds(n_agents: int, n_edges: int) -> float:
    """The modelled time of the age bound's H-infinity norm (s).

    The system has 2N states and 2E inputs and outputs: a 2E x 2E SVD at each of 2N + 1
    frequencies, then per bisection step an inverse of 2E x 2E and the eigenvalues of the
    4N x 4N Hamiltonian (measured: a 760 x 760 SVD 0.75 s, a 1500 x 1500 one 8.3 s).

    Parameters
    ----------
    n_agents, n_edges : int
        The graph's agents and edges.
    """
    k, h = 2.0 * n_edges, 4.0 * n_agents
    per_step = 2 * SECONDS_PER_CUBE * k**3 + SECONDS_PER_CUBE * h**3
    return (2 * n_agents + 1) * SECONDS_PER_SVD_CUBE * k**3 + NORM_STEPS * per_step


def loss_estimate_seconds(n_agents: int, n_edges: int, slots: int, runs: int, rounds: int) -> float:
    """The modelled time of the Monte Carlo loss estimate (s).

    Parameters
    ----------
    n_agents, n_edges : int
        The graph's agents and edges (the state is 2 N + 2 E per axis).
    slots : int
        Slots per round.
    runs, rounds : int
        Realisations, and rounds in each.
    """
    d = 2.0 * n_agents + 2.0 * n_edges
    per_slot = SECONDS_PER_PRODUCT * d * d * runs + SECONDS_PER_SLOT
    return rounds * slots * per_slot + EXPONENTIAL_PRODUCTS * SECONDS_PER_PRODUCT * d**3


def describe_cost(systems: Sequence[DelaySystem], collocation_points: int) -> str:
    """``39 systems of 2 states`` or ``1 system of 24 states (1176 unknowns)``: the size.

    Parameters
    ----------
    systems : sequence of callables
        tau -> (M0, M1).
    collocation_points : int
        The collocation's least number of Chebyshev intervals.
    """
    sizes = [system(0.0)[0].shape[0] for system in systems]
    n = max(sizes)
    k = n * (max(collocation_points, 2 * n) + 1)
    count = len(sizes)
    return f"{count} system{'s' if count != 1 else ''} of {n} states ({k} unknowns each)"


__all__ = [
    "AGE_SECONDS",
    "LOSS_SECONDS",
    "ROUND_SECONDS",
    "SCAN_SECONDS",
    "SEARCH_SECONDS",
    "DelaySystem",
    "age_seconds",
    "describe_cost",
    "evaluation_seconds",
    "loss_estimate_seconds",
    "monodromy_size",
    "round_seconds",
]
