"""Graphs that switch: stability under switching, and the shortest dwell time proven.

The disagreement of the fleet, xi = (Q^T (x) I_2)(theta - m) with Q an orthonormal basis of
1^perp (N x (N-1)), obeys on graph sigma (docs/resilience.md)

    xi' = M_sigma xi,   M_sigma = I_{N-1} (x) (A + B2 K1) - (Q^T L_sigma Q) (x) (B2 K2),

because L 1 = 0 for every graph (so Q^T L Q carries L's non-zero eigenvalues, and the centre
direction 1 never feeds the disagreement). The formation is reached under switching iff xi
decays. Each M_sigma is Hurwitz iff Theorem 1 holds on graph sigma.

Two certificates, each checked again in numpy on the matrices the solver returned (the proof
is the verified P, not the solver's word):

* a common quadratic Lyapunov function P > 0 with M^T P + P M < 0 for every graph (an LMI,
  cvxpy with clarabel): stable under arbitrary switching, dwell time 0;
* else multiple Lyapunov functions P_sigma with M^T P + P M <= -2 lambda_0 P and
  P_sigma <= mu P_rho: every dwell longer than ln(mu) / (2 lambda_0) is stable (V falls by
  e^{-2 lambda_0 tau} on a piece and grows by at most mu at a switch). lambda_0 is scanned and
  mu minimised at each by bisection; the shortest dwell proven is reported.

Work is bounded: a system of n = 2 (N - 1) states per graph, at most :data:`MAX_STATES` and
:data:`MAX_GRAPHS` graphs.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from shoal.certify.theory import center_matrix
from shoal.errors import ScenarioError
from shoal.graph.topology import Topology

#: Largest disagreement system per graph, 2 (N - 1) states (the LMIs grow as n^2 per graph).
MAX_STATES = 40
#: Most graphs one certificate switches between.
MAX_GRAPHS = 8
#: Margin the verified inequalities must hold by (relative to the matrices' scale).
VERIFY_MARGIN = 1e-9
#: Shares of the slowest graph's decay rate tried as lambda_0.
LAMBDA_SHARES = (0.15, 0.3, 0.5, 0.7, 0.85)
#: Bisection steps on ln(mu) over [0, 30] (0.03 in ln(mu): 3 % of the dwell at mu = 2).
MU_STEPS = 10


def disagreement_matrix(K1: np.ndarray, K2: np.ndarray, topology: Topology) -> np.ndarray:
    """M_sigma of one graph: the disagreement dynamics, 2 (N - 1) states.

    Parameters
    ----------
    K1, K2 : numpy.ndarray
        The gains.
    topology : Topology
        Receiver-row weights.
    """
    n = topology.n_agents
    basis = _orthonormal_complement(n)
    reduced = basis.T @ topology.laplacian().toarray() @ basis
    a = center_matrix(K1)
    bk2 = np.array([[0.0, 0.0], [K2[0], K2[1]]])
    return np.kron(np.eye(n - 1), a) - np.kron(reduced, bk2)


def _orthonormal_complement(n: int) -> np.ndarray:
    """An orthonormal basis of the vectors orthogonal to 1 (N x (N-1))."""
    q, _ = np.linalg.qr(np.column_stack([np.ones(n), np.eye(n)[:, : n - 1]]))
    return q[:, 1:]


@dataclass(frozen=True)
class SwitchingCertificate:
    """What is proven about switching between graphs with one pair of gains.

    Attributes
    ----------
    each_stable : tuple of bool
        Theorem 1 on each graph alone (M_sigma Hurwitz).
    decay_rates : tuple of float
        -max Re(eig M_sigma) of each graph (1/s).
    common_lyapunov : bool
        A common quadratic Lyapunov function exists and was verified.
    common_decay : float or None
        With one: the rate lambda with V' <= -2 lambda V on every graph (1/s).
    dwell_time : float or None
        The shortest dwell time proven (s): 0 with a common function, ln(mu)/(2 lambda_0)
        otherwise, None when some graph alone is unstable (no dwell time helps then).
    mu, lambda_0 : float or None
        The multiple functions' jump bound and decay rate behind ``dwell_time``.
    method : str
    """

    each_stable: tuple[bool, ...]
    decay_rates: tuple[float, ...]
    common_lyapunov: bool
    common_decay: float | None
    dwell_time: float | None
    mu: float | None
    lambda_0: float | None
    method: str


def certify_switching(
    K1: np.ndarray, K2: np.ndarray, topologies: Sequence[Topology]
) -> SwitchingCertificate:
    """The switching certificate of ``topologies`` (same vehicles) under gains K1, K2.

    Parameters
    ----------
    K1, K2 : numpy.ndarray
    topologies : sequence of Topology
        The graphs switched between, over the same N vehicles.

    Raises
    ------
    ScenarioError
        Past :data:`MAX_GRAPHS` graphs or :data:`MAX_STATES` states, or graphs of
        different sizes.
    """
    _check_sizes(topologies)
    ms = [disagreement_matrix(K1, K2, t) for t in topologies]
    rates = tuple(float(-np.linalg.eigvals(m).real.max()) for m in ms)
    stable = tuple(r > 0 for r in rates)
    if not all(stable):
        return SwitchingCertificate(
            stable, rates, False, None, None, None, None, "a graph alone is unstable"
        )
    common = _common_lyapunov(ms)
    if common is not None:
        return SwitchingCertificate(
            stable, rates, True, common, 0.0, 1.0, common, "common quadratic Lyapunov function"
        )
    best = None
    for share in LAMBDA_SHARES:
        found = _multiple_lyapunov(ms, share * min(rates))
        if found is not None and (best is None or found[0] < best[0]):
            best = found
    if best is None:
        return SwitchingCertificate(stable, rates, False, None, None, None, None, "none found")
    dwell, mu, lam = best
    return SwitchingCertificate(
        stable, rates, False, None, dwell, mu, lam, "multiple Lyapunov functions (dwell time)"
    )


def _check_sizes(topologies: Sequence[Topology]) -> None:
    if not 2 <= len(topologies) <= MAX_GRAPHS:
        raise ScenarioError(
            "switching.graphs", f"give 2 to {MAX_GRAPHS} graphs, not {len(topologies)}"
        )
    sizes = {t.n_agents for t in topologies}
    if len(sizes) != 1:
        raise ScenarioError("switching.graphs", f"the graphs have different sizes {sorted(sizes)}")
    states = 2 * (sizes.pop() - 1)
    if states > MAX_STATES:
        raise ScenarioError(
            "switching.graphs",
            f"{states} disagreement states per graph; the LMIs are bounded at {MAX_STATES}",
        )


def _solve(constraints: list, variables: list) -> bool:
    """Whether clarabel finds the LMI feasible (the answer is verified by the caller)."""
    import cvxpy as cp  # 0.5 s to import: only for a switching certificate

    problem = cp.Problem(cp.Minimize(0), constraints)
    try:
        with warnings.catch_warnings():  # an inaccurate answer is verified like any other
            warnings.simplefilter("ignore")
            problem.solve(solver=cp.CLARABEL)
    except cp.SolverError:
        return False
    return problem.status in ("optimal", "optimal_inaccurate") and all(
        v.value is not None for v in variables
    )


def _common_lyapunov(ms: list[np.ndarray]) -> float | None:
    """A verified common P: the decay rate it proves, or None."""
    import cvxpy as cp

    n = ms[0].shape[0]
    p = cp.Variable((n, n), symmetric=True)
    constraints = [p >> np.eye(n)] + [m.T @ p + p @ m << -np.eye(n) for m in ms]
    if not _solve(constraints, [p]):
        return None
    return _verified_rate(ms, _symmetric(p.value))


def _multiple_lyapunov(ms: list[np.ndarray], lam: float) -> tuple[float, float, float] | None:
    """The least mu at decay rate ``lam``, verified: (dwell, mu, lambda_0) or None."""
    import cvxpy as cp

    n = ms[0].shape[0]
    shifted = [m + lam * np.eye(n) for m in ms]
    ps = [cp.Variable((n, n), symmetric=True) for _ in ms]
    base = [p >> np.eye(n) for p in ps] + [
        s.T @ p + p @ s << 0 for s, p in zip(shifted, ps, strict=True)
    ]
    lo, hi = 0.0, 30.0  # ln(mu)
    found = None
    for _ in range(MU_STEPS):
        mid = 0.5 * (lo + hi)
        mu = float(np.exp(mid))
        jumps = [ps[a] << mu * ps[b] for a in range(len(ps)) for b in range(len(ps)) if a != b]
        if _solve(base + jumps, ps):
            hi, found = mid, [_symmetric(p.value) for p in ps]
        else:
            lo = mid
    if found is None:
        return None
    # the proof: the rates and the jump bound of the matrices found, measured again
    rates = [_verified_rate([m], p) for m, p in zip(ms, found, strict=True)]
    if any(r is None or r <= 0 for r in rates):
        return None
    lam0 = float(min(r for r in rates if r is not None))
    mu0 = max(
        float(sla.eigh(found[a], found[b], eigvals_only=True).max())
        for a in range(len(found))
        for b in range(len(found))
        if a != b
    )
    mu0 = max(mu0, 1.0)
    return float(np.log(mu0) / (2.0 * lam0)), mu0, lam0


def _verified_rate(ms: list[np.ndarray], p: np.ndarray) -> float | None:
    """The rate lambda with M^T P + P M <= -2 lambda P for every M, or None (not proven).

    Measured from P itself: P must be positive definite, and lambda is the least over the
    matrices of -lambda_max(M^T P + P M, P) / 2 (a generalised symmetric eigenproblem).
    """
    scale = float(np.abs(p).max())
    if np.linalg.eigvalsh(p).min() <= VERIFY_MARGIN * scale:
        return None
    worst = max(float(sla.eigh(m.T @ p + p @ m, p, eigvals_only=True).max()) for m in ms)
    if worst >= -VERIFY_MARGIN:
        return None
    return -0.5 * worst


def _symmetric(p: np.ndarray) -> np.ndarray:
    return 0.5 * (p + p.T)
