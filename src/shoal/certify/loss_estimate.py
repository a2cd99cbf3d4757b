"""A Monte Carlo estimate of the convergence over lossy TDMA links (labelled an estimate).

Losses are random, so no single monodromy decides them. Per axis the state [e; h] (e the
formation errors, 2N; h what each edge's receiver holds, 2E) flows between slot starts by
the exact matrix exponential Phi = exp(F T_s) (:func:`shoal.certify.tdma_monodromy.edge_flow`), and in
the slot of sender j each of j's edges that gets the packet jumps (h_e <- e_j, or
e_j - e_i for ``relative``). A realisation of the loss process (the channel's own
:class:`~shoal.channels.packet_loss.LossModel`, with its seed) gives a product of such maps; its
growth rate per second is the realisation's convergence rate (the top Lyapunov exponent as
the number of rounds grows). The estimate runs ``runs`` independent realisations from random
initial states and reports

- the mean rate with a 95 % confidence interval (normal, 1.96 standard errors),
- the fraction of realisations that converge (rate > 0), with a 95 % Wilson interval.

Range-dependent losses depend on where the fleet is. Given the formation, the estimate
draws them at each packet from the nominal distance |m_j(t) - m_i(t)| between the
receiver's and the sender's formation positions at the packet's time (the errors, which
the estimate normalises and which decay when the fleet converges, are left out); without
it they are left to the simulation, whose Dataset counts every packet.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg

from shoal.certify.links import Hold, Information
from shoal.certify.tdma_monodromy import edge_flow
from shoal.channels.packet_loss import LossKind, LossModel

#: Realisations of the estimate.
RUNS = 200
#: Rounds per realisation (the first fifth is discarded as the transient).
ROUNDS = 100
#: z of a two-sided 95 % interval.
Z95 = 1.959963984540054


@dataclass(frozen=True)
class LossEstimate:
    """The Monte Carlo estimate (module docstring).

    Attributes
    ----------
    rate : float
        Mean convergence rate (1/s) over the realisations.
    rate_interval : tuple of float
        Its 95 % confidence interval.
    converging : float
        Fraction of realisations with a positive rate.
    converging_interval : tuple of float
        Its 95 % Wilson interval.
    runs, rounds : int
        Realisations and rounds per realisation.
    delivered : float
        Fraction of the packets sent over the edges that arrived (0: the links carry
        nothing, whatever the rates say).
    """

    rate: float
    rate_interval: tuple[float, float]
    converging: float
    converging_interval: tuple[float, float]
    runs: int
    rounds: int
    delivered: float = 1.0

    def to_dict(self) -> dict[str, object]:
        """The ``loss_estimate`` object of ``shoal design --json``."""
        return {
            "label": "Monte Carlo estimate, not a proof",
            "convergence_rate": self.rate,
            "convergence_rate_95": list(self.rate_interval),
            "converging_fraction": self.converging,
            "converging_fraction_95": list(self.converging_interval),
            "runs": self.runs,
            "rounds": self.rounds,
            "delivered_fraction": self.delivered,
        }


def estimate_loss(
    K1: Sequence[float],
    K2: Sequence[float],
    laplacian: np.ndarray,
    slot: float,
    order: Sequence[int],
    information: Information,
    hold: Hold,
    loss: LossModel,
    runs: int = RUNS,
    rounds: int = ROUNDS,
    formation: Any = None,
) -> LossEstimate:
    """Estimate the convergence over lossy slots (module docstring).

    Parameters
    ----------
    K1, K2 : two numbers each
        The gains.
    laplacian : numpy.ndarray
        L, dense (N, N).
    slot : float
        T_s (s).
    order : sequence of int
        The slots' senders (0-based).
    information, hold : Information, Hold
        The channel's information model and hold.
    loss : LossModel
        The loss process (its seed seeds the realisations).
    runs, rounds : int
        Realisations, and rounds in each.
    formation : Formation, optional
        For a range limit: the packets' nominal distances (module docstring); without it
        the range limit is ignored.
    """
    flow, receivers, senders = edge_flow(K1, K2, laplacian, information, hold)
    phi = scipy.linalg.expm(flow * slot)
    n = 2 * laplacian.shape[0]
    state = np.random.default_rng(loss.seed).normal(size=(flow.shape[0], runs))
    state /= np.linalg.norm(state, axis=0)
    run_index = np.arange(runs)[:, None]
    burst = (
        np.zeros((runs, receivers.size), dtype=bool)
        if loss.kind == LossKind.GILBERT_ELLIOTT
        else None
    )
    by_sender = {j: np.flatnonzero(senders == j) for j in set(order)}
    sent = dict.fromkeys(order, 0)
    arrived = offered = 0
    spacing = None
    if loss.range_model is not None and formation is not None:
        # order[k] sends at k T_s of each round, as in the simulation (where the first
        # "packet", at t = 0, is the initial state every receiver holds)
        times = slot * np.arange(rounds * len(order))
        nominal = formation.evaluate(times).position  # (time, agent, axis)
        spacing = np.linalg.norm(nominal[:, senders] - nominal[:, receivers], axis=-1)
    burn = rounds // 5
    growth = np.zeros(runs)
    for r in range(rounds):
        for k, j in enumerate(order):
            edges = by_sender[j]
            if edges.size:
                distance = None if spacing is None else spacing[r * len(order) + k, edges]
                got = loss.received(run_index, edges, sent[j], burst, distance)  # (runs, E_j)
                arrived += int(np.count_nonzero(got))
                offered += runs * edges.size
                for c in (0, 1):
                    rows = n + 2 * edges + c
                    fresh = state[2 * j + c][None, :] - (
                        state[2 * receivers[edges] + c]
                        if information == Information.RELATIVE
                        else 0.0
                    )
                    fresh = np.broadcast_to(fresh, (edges.size, runs))
                    state[rows] = np.where(got.T, fresh, state[rows])
            sent[j] += 1
            state = phi @ state
        size = np.linalg.norm(state, axis=0)
        if r >= burn:
            growth += np.log(size)
        state /= size
    seconds = (rounds - burn) * len(order) * slot
    rates = -growth / seconds
    mean = float(rates.mean())
    half = Z95 * float(rates.std(ddof=1)) / math.sqrt(runs) if runs > 1 else math.inf
    converging = float(np.mean(rates > 0))
    return LossEstimate(
        mean,
        (mean - half, mean + half),
        converging,
        wilson(converging, runs),
        runs,
        rounds,
        arrived / offered if offered else 0.0,
    )


def wilson(fraction: float, count: int) -> tuple[float, float]:
    """The 95 % Wilson score interval of a binomial fraction.

    Parameters
    ----------
    fraction : float
        The observed fraction.
    count : int
        Trials.
    """
    z2 = Z95**2
    centre = (fraction + z2 / (2 * count)) / (1 + z2 / count)
    half = (
        Z95 * math.sqrt(fraction * (1 - fraction) / count + z2 / (4 * count**2)) / (1 + z2 / count)
    )
    return max(0.0, centre - half), min(1.0, centre + half)
