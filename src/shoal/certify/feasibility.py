"""Theorem 1, condition 1: whether the time-varying formation is achievable on a graph.

With delta_i = m_iv - d/dt m_ix (the part of the formation's velocity that its positions
do not explain), the formation is feasible when delta_i - delta_j -> 0 along every edge:
decided by algebra where delta_i is the same expression for every agent, else by sampling
the final window of the run.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy

from shoal.formation.base import Formation
from shoal.formation.core import ExpressionFormation, position_derivative
from shoal.graph.topology import Topology


@dataclass(frozen=True)
class FeasibilityReport:
    """Theorem 1, condition 1: delta_i - delta_j -> 0 along every edge.

    Attributes
    ----------
    feasible : bool
    max_residual : float
        Largest |delta_i - delta_j| over the final window, every edge and axis.
    worst : tuple (receiver, sender, axis) or None
        0-based; where ``max_residual`` occurs.
    method : str
        "symbolic" (delta_i identical for all agents by algebra) or "sampled".
    window : (float, float)
        The final window sampled.
    tolerance : float
        The residual below which a sampled check passes.
    peak_residual : float
        Largest |delta_i - delta_j| over the whole of [0, T] (evidence, not the test).
    """

    feasible: bool
    max_residual: float
    worst: tuple[int, int, int] | None
    method: str
    window: tuple[float, float]
    tolerance: float
    peak_residual: float = 0.0


def mismatch(formation: Formation, t: np.ndarray, velocity: np.ndarray | None = None) -> np.ndarray:
    """delta_i(t) = m_iv - d/dt m_ix, shaped (T, agent, axis) (Theorem 1).

    ``velocity`` is m_v at ``t`` when the caller has already evaluated it.

    Parameters
    ----------
    formation : Formation
        The formation checked.
    t : numpy.ndarray
        Times (s), shaped (T,).
    velocity : numpy.ndarray, optional
        m_v at ``t`` when already evaluated.
    """
    t = np.atleast_1d(np.asarray(t, dtype=float))
    if velocity is None:
        velocity = formation.evaluate(t).velocity
    return velocity - position_derivative(formation, t)


def feasibility(
    formation: Formation,
    topology: Topology,
    horizon: float,
    window_fraction: float = 0.25,
    samples: int = 2001,
    tolerance: float = 1e-6,
) -> FeasibilityReport:
    """Theorem 1, condition 1 (docs/theory.md §3), exact where algebra settles it, else sampled.

    Exact: when delta = m_v - m_x' of an expression formation simplifies to something free
    of the agent index, of per-agent parameters and of agent-dependent switches, every
    delta_i is the same function and every neighbour residual is identically zero.
    Otherwise |delta_i - delta_j| is sampled on the final window
    [horizon (1 - window_fraction), horizon] along every edge.

    Parameters
    ----------
    formation : Formation
    topology : Topology
        Receiver-row convention; only neighbour pairs (w_ij > 0) are compared.
    horizon : float
        T, the end of the time span of interest (s).
    window_fraction : float
        Share of [0, T] at its end that is sampled.
    samples : int
        Sample count on the window (reduced for very large graphs).
    tolerance : float
        Relative to max(1, max |m_v|): a sampled residual below it passes.
    """
    t0 = horizon * (1.0 - window_fraction)
    window = (float(t0), float(horizon))
    if isinstance(formation, ExpressionFormation) and _mismatch_is_common(formation):
        return FeasibilityReport(True, 0.0, None, "symbolic", window, tolerance)
    receivers, senders, _ = topology.edges
    n_axes = formation.dimension
    if receivers.size == 0:
        return FeasibilityReport(True, 0.0, None, "sampled", window, tolerance)
    samples = int(max(64, min(samples, 2e7 // max(receivers.size * n_axes, 1))))
    scale = 1.0

    def largest(t: np.ndarray) -> np.ndarray:
        nonlocal scale
        best = np.zeros((receivers.size, n_axes))
        for chunk in np.array_split(t, max(1, t.size // 256)):
            velocity = formation.evaluate(chunk).velocity
            delta = mismatch(formation, chunk, velocity)
            scale = max(scale, float(np.abs(velocity).max()))
            best = np.maximum(best, np.abs(delta[:, receivers] - delta[:, senders]).max(axis=0))
        return best

    best = largest(np.linspace(t0, horizon, samples))
    peak = float(largest(np.linspace(0.0, horizon, samples)).max())
    e, axis = np.unravel_index(int(np.argmax(best)), best.shape)
    worst_value = float(best[e, axis])
    tol = tolerance * scale
    return FeasibilityReport(
        worst_value <= tol,
        worst_value,
        (int(receivers[e]), int(senders[e]), int(axis)),
        "sampled",
        window,
        tol,
        max(peak, worst_value),
    )


#: Longest mismatch (in sympy operations) that the symbolic feasibility test simplifies.
MAX_SIMPLIFY_OPS = 400


def _mismatch_is_common(formation: ExpressionFormation) -> bool:
    dependent = formation.agent_dependent_symbols()
    for delta in formation.mismatch:
        if sympy.count_ops(delta) > MAX_SIMPLIFY_OPS:
            return False  # simplify() can take minutes on a long expression: sample instead
        simplified = sympy.simplify(delta)
        if simplified.free_symbols & dependent:
            return False
    return True
