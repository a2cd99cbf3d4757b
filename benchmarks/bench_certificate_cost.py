"""Benchmark: the certificates' counted cost against the time they take.

Each certificate bound in :mod:`shoal.certify.cost` refuses work from a model of its
time, counted before the work starts. This measures, in the same run, one evaluation of the
delay roots (per mode and whole system), one TDMA round's monodromy and its spectrum, the
age bound's norm and the Monte Carlo loss estimate, each beside the model's figure.
Measured on the 2-core machine (2026-12-19): ratios measured / modelled of 0.33 to 1.6 (the
small monodromies' per-slot Python overhead is above the model, the large ones below it;
the loss estimate 0.52-0.53); a graph whose norm ends early (a cycle of 60: 3 ms) is far
below it. A bound set from the model is then right within a factor of about two.
Usage: python benchmarks/bench_certificate_cost.py
"""

from __future__ import annotations

import json
import time

import numpy as np

from shoal import graph
from shoal.certify.age_tolerance import age_tolerance
from shoal.certify.cost import (
    age_seconds,
    evaluation_seconds,
    loss_estimate_seconds,
    round_seconds,
)
from shoal.certify.delay_margin import dense_edges
from shoal.certify.delay_roots import COLLOCATION_POINTS
from shoal.certify.delay_spectrum import delay_systems, rightmost_real_part
from shoal.certify.loss_estimate import ROUNDS, RUNS, estimate_loss
from shoal.certify.tdma_monodromy import round_monodromy
from shoal.channels.packet_loss import LossModel

K1 = np.array([-0.04, -0.4])
K2 = np.array([1.0, 1.5])


def timed(work, repeat: int = 3) -> float:
    """The least time of ``repeat`` calls (s)."""
    best = np.inf
    for _ in range(repeat):
        start = time.perf_counter()
        work()
        best = min(best, time.perf_counter() - start)
    return best


def edges_of(laplacian: np.ndarray) -> int:
    return dense_edges(laplacian)[0].size


def main() -> None:
    rows = []
    for label, topology, information in (
        ("roots, 10 agents per mode", graph.random(10, 2.0, seed=1), "relative"),
        ("roots, 4 agents whole", graph.random(4, 2.0, seed=1), "messages"),
        ("roots, 8 agents whole", graph.random(8, 2.0, seed=1), "messages"),
    ):
        L = topology.laplacian().toarray()
        systems, _ = delay_systems(K1, K2, L, information, "first-order", 12)
        measured = timed(lambda s=systems: rightmost_real_part(s, 0.3))
        rows.append((label, measured, evaluation_seconds(systems, COLLOCATION_POINTS)))
    for label, topology, information in (
        ("round, complete 12 relative", graph.complete(12), "relative"),
        ("round, complete 20 relative", graph.complete(20), "relative"),
        ("round, cycle 100 messages", graph.cycle(100), "messages"),
    ):
        L = topology.laplacian().toarray()
        n = L.shape[0]

        def one_round(L=L, n=n, information=information) -> None:
            np.linalg.eigvals(round_monodromy(K1, K2, L, 0.5, list(range(n)), information))

        measured = timed(one_round, 1)
        rows.append((label, measured, round_seconds(n, edges_of(L), information)))
    for label, topology in (
        ("age bound, complete 10", graph.complete(10)),
        ("age bound, cycle 60", graph.cycle(60)),
    ):
        L = topology.laplacian().toarray()
        measured = timed(lambda L=L: age_tolerance(K1, K2, L, "messages"), 1)
        rows.append((label, measured, age_seconds(L.shape[0], edges_of(L))))
    for label, topology in (
        ("loss estimate, complete 20", graph.complete(20)),
        ("loss estimate, cycle 40", graph.cycle(40)),
    ):
        L = topology.laplacian().toarray()
        n = L.shape[0]
        loss = LossModel(kind="independent", probability=0.1, seed=1)

        def estimate(L=L, n=n, loss=loss) -> None:
            estimate_loss(K1, K2, L, 0.05, list(range(n)), "messages", "zero-order", loss)

        measured = timed(estimate, 1)
        rows.append((label, measured, loss_estimate_seconds(n, edges_of(L), n, RUNS, ROUNDS)))
    print(f"{'computation':32s} {'measured s':>11s} {'model s':>9s} {'ratio':>6s}")
    for label, measured, model in rows:
        print(f"{label:32s} {measured:11.4f} {model:9.4f} {measured / model:6.2f}")
    print(json.dumps({label: {"measured": m, "model": c} for label, m, c in rows}))


if __name__ == "__main__":
    main()
