"""The design certificate: Theorem 1 and Theorem 2 applied to one scenario (paper §3).

``design(scenario)`` never raises for a failed condition: no spanning tree, an infeasible
formation or an unstable gain is a result, reported with its evidence. It raises
:class:`~shoal.errors.ScenarioError` only for input it cannot judge.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from shoal.blas import one_blas_thread
from shoal.channel_certificate import ChannelCertificate
from shoal.formation.building import check_formation_values
from shoal.formation_feasibility import FeasibilityReport, feasibility
from shoal.graph_spectrum import DENSE_SPECTRUM_LIMIT
from shoal.scenario import Scenario
from shoal.sim.integrators import integrator_named
from shoal.spectrum import SmallestRealPart
from shoal.stability_region import stable_over_region
from shoal.theory import (
    StabilityReport,
    Theorem2Gain,
    UnstableCenterWarning,
    center_matrix,
    center_modes,
    fastest_mode,
    lyapunov_margins,
    stability,
    theorem2_gain,
    warn_if_unstable,
)
from shoal.topology import SpanningTreeReport, Topology
from shoal.vehicles.capability import HOLDS_FRACTION, Capability, IdealPath, peak_gain


@dataclass(frozen=True)
class Design:
    """Everything shoal can say about a scenario before simulating it.

    Attributes
    ----------
    name : str
    n_agents, dimension : int
    tree : SpanningTreeReport
    eigenvalues : numpy.ndarray or None
        All Laplacian eigenvalues (None above the dense limit).
    re_lambda2 : float or None
        Re(lambda_2), or a certified lower bound on it when ``re_lambda2_is_bound``.
    re_lambda2_is_bound : bool
        True on large graphs (random digraphs) where lambda_2 itself is not proven and
        Theorem 2 used a certified lower bound (:meth:`shoal.graph.Topology.lambda2_real_part`).
    left_vector : numpy.ndarray or None
        u1~ (None without a spanning tree).
    K1, K2 : numpy.ndarray
        K2 is None when it could not be designed (no spanning tree and none given).
    K2_source : str
        "theorem2" or "given".
    modes : numpy.ndarray
        The centre's motion modes (eigenvalues of A).
    theorem2 : Theorem2Gain or None
        When K2 came from Theorem 2.
    lyapunov : numpy.ndarray or None
        Largest eigenvalue of A_i^H P + P A_i per non-zero eigenvalue (Theorem-2 gain only).
    feasibility : FeasibilityReport
    stability : StabilityReport or None
    warnings : list of str
    capability : Capability or None
        For fleets of hulls: what the formation demands against what the hull delivers.
    channel : ChannelCertificate or None
        Stability over the scenario's channel and its delay margin (None without K2).
    fastest_rate : float or None
        The largest |s| of the closed loop's modes (1/s), which bounds the step dt.
    reverse_has_tree : bool
        Without a spanning tree: whether the graph with its edges turned round has one.
    ideal_path : IdealPath or None
        The ideal fleet over ideal links the capability check simulated (rk4, the
        scenario's step), which ``simulate`` reuses as its ideal fleet when it can.
    """

    name: str
    n_agents: int
    dimension: int
    tree: SpanningTreeReport
    eigenvalues: np.ndarray | None
    re_lambda2: float | None
    re_lambda2_is_bound: bool
    left_vector: np.ndarray | None
    K1: np.ndarray
    K2: np.ndarray | None
    K2_source: str
    modes: np.ndarray
    theorem2: Theorem2Gain | None
    lyapunov: np.ndarray | None
    feasibility: FeasibilityReport
    stability: StabilityReport | None
    warnings: list[str] = field(default_factory=list)
    capability: Capability | None = None
    channel: ChannelCertificate | None = None
    fastest_rate: float | None = None
    reverse_has_tree: bool = False
    ideal_path: IdealPath | None = field(default=None, repr=False)

    @property
    def ok(self) -> bool:
        """Spanning tree, feasible and stable: the formation is achieved (Theorem 1)."""
        return bool(
            self.tree.has_spanning_tree
            and self.feasibility.feasible
            and self.stability is not None
            and self.stability.stable
            and (self.channel is None or self.channel.stable is not False)
        )

    @property
    def failures(self) -> list[str]:
        """One line per failed condition, with its evidence (agents 1-based)."""
        out = []
        if not self.tree.has_spanning_tree:
            out.append(
                self.tree.describe()
                + (
                    "; its reverse has one: was W written sender-row? shoal reads "
                    "W[i, j] > 0 as 'agent i hears agent j' (edges as [sender, receiver])"
                    if self.reverse_has_tree
                    else ""
                )
            )
        if not self.feasibility.feasible:
            r, s, a = self.feasibility.worst or (0, 0, 0)
            out.append(
                f"infeasible: neighbour residual |delta_i - delta_j| = {self.feasibility.max_residual:.4g} "
                f"(agent {r + 1} hears {s + 1}, axis {_axis_name(a)})"
            )
        if self.stability is not None and not self.stability.stable:
            k = self.stability.worst
            out.append(
                f"unstable: A - lambda B2 K2 has an eigenvalue with real part "
                f"{self.stability.max_real_part[k]:.4g} at lambda = {_fmt_complex(self.stability.eigenvalues[k])}"
            )
        c = self.channel
        stable_ideal = self.stability is not None and self.stability.stable
        if c is not None and c.stable is False and stable_ideal:
            if c.delay_margin is not None:
                out.append(
                    f"unstable over the channel: the delay {c.delay:g} s passes the delay margin "
                    f"{c.delay_margin:.6g} s (a root crosses at {c.crossing_frequency:.4g} rad/s)"
                )
            else:
                rho = c.extra.get("spectral_radius")
                why = c.extra.get("failure")
                if why is None and rho is not None:
                    why = (
                        f"the round's map grows errors by {rho:.4g}"
                        if rho >= 1.0
                        else "the estimate over the losses does not show the errors decaying"
                    )
                out.append(
                    f"unstable over the channel ({c.description})"
                    + ("" if why is None else f": {why}")
                )
        return out

    def to_dict(self) -> dict[str, Any]:
        """The certificate as JSON-ready data (agents 1-based, complex as [re, im])."""
        st = self.stability
        return {
            "name": self.name,
            "agents": self.n_agents,
            "dimension": self.dimension,
            "ok": self.ok,
            "failures": self.failures,
            "warnings": list(self.warnings),
            "topology": {
                "has_spanning_tree": self.tree.has_spanning_tree,
                "roots": [a + 1 for a in self.tree.roots],
                "root_components": [[a + 1 for a in c] for c in self.tree.root_components],
                "eigenvalues": None if self.eigenvalues is None else _pairs(self.eigenvalues),
                "re_lambda2": self.re_lambda2,
                "re_lambda2_is_lower_bound": self.re_lambda2_is_bound,
                "left_eigenvector": None if self.left_vector is None else self.left_vector.tolist(),
            },
            "gains": {
                "K1": self.K1.tolist(),
                "K2": None if self.K2 is None else self.K2.tolist(),
                "K2_source": self.K2_source,
                "center_modes": _pairs(self.modes),
                "riccati_P": None if self.theorem2 is None else self.theorem2.P.tolist(),
                "riccati_residual": None
                if self.theorem2 is None
                else self.theorem2.riccati_residual,
                "lyapunov_max_eigenvalue": None
                if self.lyapunov is None
                else float(self.lyapunov.max()),
            },
            "feasibility": {
                "feasible": self.feasibility.feasible,
                "max_residual": self.feasibility.max_residual,
                "peak_residual": self.feasibility.peak_residual,
                "worst": None
                if self.feasibility.worst is None
                else {
                    "receiver": self.feasibility.worst[0] + 1,
                    "sender": self.feasibility.worst[1] + 1,
                    "axis": _axis_name(self.feasibility.worst[2]),
                },
                "method": self.feasibility.method,
                "window": list(self.feasibility.window),
                "tolerance": self.feasibility.tolerance,
            },
            "channel": None if self.channel is None else self.channel.to_dict(),
            "capability": None if self.capability is None else self.capability.as_json(),
            "stability": {
                "stable": None if st is None else st.stable,
                "complete": None if st is None else st.complete,
                "max_real_part": None
                if st is None or not st.max_real_part.size
                else float(st.max_real_part.max()),
                "per_eigenvalue": []
                if st is None
                else [
                    {
                        "eigenvalue": [float(lam.real), float(lam.imag)],
                        "c1": float(c1),
                        "c2": float(c2),
                        "max_real_part": float(mr),
                        "hurwitz": bool(c1 > 0 and c2 > 0 and mr < 0),
                    }
                    for lam, c1, c2, mr in zip(
                        st.eigenvalues, st.c1, st.c2, st.max_real_part, strict=True
                    )
                ],
            },
        }


def _axis_name(k: int) -> str:
    return "xyz"[k] if k < 3 else str(k + 1)


def _pairs(values: np.ndarray) -> list[list[float]]:
    return [[float(z.real), float(z.imag)] for z in np.asarray(values, dtype=complex)]


def _fmt_complex(z: complex) -> str:
    return f"{z.real:.4g}{z.imag:+.4g}j"


def design(scenario: Scenario, capability: bool = True) -> Design:
    """Certify a scenario: spanning tree, Theorem 1 (feasibility, stability), Theorem 2.

    For a fleet of hulls it adds the capability check (:mod:`shoal.vehicles.capability`),
    which simulates the ideal fleet from the scenario's initial state.

    Parameters
    ----------
    scenario : Scenario
        The validated scenario.
    capability : bool
        Whether to run the capability check (a sweep, which reuses one design for runs that
        differ in their initial states only, leaves it out).

    Returns
    -------
    Design
        Failed conditions are reported in it (``Design.ok``, ``Design.failures``), not raised.

    Raises
    ------
    ScenarioError
        When the formation is not finite (or beyond the engine's range) on the simulated span.

    Examples
    --------
    >>> import shoal
    >>> cert = shoal.design(shoal.load_scenario("paper-sim1"))
    >>> cert.ok, cert.K2.round(4).tolist()
    (True, [0.3416, 0.733])
    """
    with one_blas_thread():
        check_formation_values(scenario.formation, scenario.simulation.duration)
        topology = scenario.topology
        notes: list[str] = []
        tree = topology.spanning_tree()
        n = topology.n_agents
        eigenvalues = topology.eigenvalues() if n <= DENSE_SPECTRUM_LIMIT else None
        re_lambda2 = None
        part = None
        left = None
        nonzero: np.ndarray | None = None
        if n >= 2:
            if tree.has_spanning_tree:
                part = topology.lambda2_real_part()
                re_lambda2 = part.lower_bound
                if eigenvalues is not None:
                    nonzero = topology.nonzero_eigenvalues()
                elif part.eigenvalue is not None:
                    nonzero = np.array([part.eigenvalue])
            elif eigenvalues is not None:
                nonzero = topology.nonzero_eigenvalues()
        if tree.has_spanning_tree:
            left = topology.left_null_vector()
        K1 = scenario.gains.K1
        modes = center_modes(K1)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", UnstableCenterWarning)
            warn_if_unstable(K1)
        notes += [str(w.message) for w in caught]
        gain2 = None
        K2 = scenario.gains.K2
        source = "given"
        if K2 is None:
            source = "theorem2"
            if re_lambda2 is not None and re_lambda2 > 0:
                gain2 = theorem2_gain(K1, re_lambda2)
                K2 = gain2.K2
            elif n == 1:
                notes.append("a single agent: K2 has no effect; set to [0, 0]")
                K2 = np.zeros(2)
            else:
                notes.append("K2 cannot be designed by Theorem 2 without a spanning tree")
        if part is not None and part.eigenvalue is None:
            nonzero = _at_the_bound(topology, part, K1, K2, gain2, notes)
        stab = None
        lyap = None
        if K2 is not None:
            if nonzero is not None:
                stab = stability(K1, K2, nonzero, complete=eigenvalues is not None)
                if not stab.complete and (part is None or part.eigenvalue is not None):
                    notes.append(
                        f"{n} agents: stability checked at lambda_2 only"
                        + (" (Theorem 2 covers every eigenvalue)" if gain2 is not None else "")
                    )
            else:
                stab = stability(K1, K2, np.empty(0))
            if gain2 is not None and nonzero is not None:
                lyap = lyapunov_margins(K1, K2, gain2.P, nonzero)
        fastest = None
        if K2 is not None and nonzero is not None:
            settings = scenario.simulation
            integrator = integrator_named(settings.integrator, settings.dt)
            fastest = fastest_mode(K1, K2, nonzero)
            warning = integrator.stability_warning(fastest)
            if warning is not None:
                notes.append(warning)
        feas = feasibility(scenario.formation, topology, scenario.simulation.duration)
        channel = None
        if K2 is not None:
            channel = scenario.channel.certify(
                np.asarray(K1, float), np.asarray(K2, float), topology,
                topology.nonzero_eigenvalues() if eigenvalues is not None else None,
                None if stab is None else stab.stable, formation=scenario.formation,
            )  # fmt: skip
            notes += [f"channel: {note}" for note in channel.notes]
        cap, ideal = _capability(scenario, K1, K2, left, stab) if capability else (None, None)
        if cap is not None:
            notes += cap.warnings()
        return Design(
            name=scenario.name,
            n_agents=n,
            dimension=scenario.dimension,
            tree=tree,
            eigenvalues=eigenvalues,
            re_lambda2=re_lambda2,
            re_lambda2_is_bound=part is not None and part.eigenvalue is None,
            left_vector=left,
            K1=np.asarray(K1, dtype=float),
            K2=None if K2 is None else np.asarray(K2, dtype=float),
            K2_source=source,
            modes=modes,
            theorem2=gain2,
            lyapunov=lyap,
            feasibility=feas,
            stability=stab,
            warnings=notes,
            capability=cap,
            channel=channel,
            fastest_rate=fastest,
            ideal_path=ideal,
            reverse_has_tree=not tree.has_spanning_tree
            and topology.reversed().spanning_tree().has_spanning_tree,
        )


def _at_the_bound(
    topology: Topology,
    part: SmallestRealPart,
    K1: np.ndarray,
    K2: np.ndarray | None,
    gain2: Theorem2Gain | None,
    notes: list[str],
) -> np.ndarray | None:
    """The eigenvalues to check stability at when only a bound on Re(lambda_2) is proven.

    Theorem 2's gain from the bound c stabilises every eigenvalue with ``Re(lambda) >= c``,
    all of them: checking at lambda = c stands for them. A given K2 is certified over the
    whole region the bound leaves (:func:`shoal.stability_region.stable_over_region`), or
    else checked at ARPACK's estimate of lambda_2, which the note says is not certified.
    """
    notes.append(
        f"Re(lambda_2) >= {part.lower_bound:.6g} is certified ({part.method}); lambda_2 "
        f"itself is not proven at {topology.n_agents} agents"
    )
    if gain2 is not None:
        notes.append(
            "Theorem 2's K2 uses that bound: it stabilises every eigenvalue, with a margin "
            "(a larger gain than the exact Re(lambda_2) would give)"
        )
        return np.array([complex(part.lower_bound)])
    if K2 is None:
        return None
    if stable_over_region(K1, K2, part.lower_bound, float(topology.in_degree.max())):
        notes.append(
            "the given K2 is stable at every lambda with Re(lambda) >= that bound in the "
            "Gershgorin disk (certified)"
        )
        return np.array([complex(part.lower_bound)])
    estimate = topology.lambda2()
    notes.append(
        f"the given K2 is checked at ARPACK's estimate lambda_2 = {_fmt_complex(estimate)}, "
        "which is not certified (the region the bound leaves meets the stability boundary)"
    )
    return np.array([estimate])


def _capability(
    scenario: Scenario,
    K1: np.ndarray,
    K2: np.ndarray | None,
    left: np.ndarray | None,
    stab: Any,
) -> tuple[Capability | None, IdealPath | None]:
    """The capability check of a fleet whose vehicles declare one, and the ideal path.

    The ideal fleet (double integrators over ideal links) is simulated with the design's
    gains; its path, the current and the formation loop's peak-to-peak gain go to the
    vehicle's ``capability`` (:mod:`shoal.vehicles.capability`). (None, None) for a
    vehicle without one, or without a K2 or a left eigenvector.
    """
    check = getattr(scenario.vehicle, "capability", None)
    if check is None or left is None or K2 is None:
        return None, None
    from shoal.sim.engine import run  # the edges may use the engine; the core may not

    sim = scenario.simulation
    step = max(sim.output_dt, sim.duration / 20_000)  # the run's own samples, 20,000 at most
    output = sim.dt * max(1, round(step / sim.dt))
    ideal = run(
        scenario.topology, scenario.formation, K1, K2, scenario.initial_position,
        scenario.initial_velocity, sim.duration, sim.dt, output,
    )  # fmt: skip
    t = ideal.times
    f = scenario.formation.evaluate(t)
    offset = ideal.position - f.position
    disagreement = offset - np.einsum("j,tjk->tk", left, offset)[:, None, :]
    spread = np.linalg.norm(disagreement, axis=-1).max(axis=1)
    m = f.position
    size = float(np.linalg.norm(m - m.mean(axis=1, keepdims=True), axis=-1).max())
    settled = spread <= max(0.01 * float(spread[0]), 1e-3 * size, 1e-9)
    unsettled = np.flatnonzero(~settled)  # settled from the sample after the last of these
    start = float(t[min(unsettled[-1] + 1, t.size - 1)]) if unsettled.size else 0.0
    slowest = float(np.max(center_modes(K1).real))
    if slowest < -1e-12:
        start = max(start, min(4.0 / abs(slowest), float(t[-1])))
    current = getattr(scenario.vehicle, "current_at", None)
    if current is not None:
        vc, ac = current(t, (t.size,))
    else:
        vc = ac = np.zeros((t.size, 2))
    shape, centre = _drift_gains(scenario, K1, K2, stab, left)
    path = IdealPath(
        t, ideal.position, ideal.velocity, ideal.control, vc, ac, start,
        HOLDS_FRACTION * max(size, 1e-9), shape, centre, np.asarray(left, dtype=float),
    )  # fmt: skip
    return check(path), path


#: The formation loop's peak-to-peak gain is computed up to this many agents.
DRIFT_GAIN_MAX_AGENTS = 60


def _drift_gains(
    scenario: Scenario, K1: np.ndarray, K2: np.ndarray, stab: Any, left: np.ndarray
) -> tuple[float | None, float | None]:
    """Peak-to-peak gains of the formation loop: to the shape, and to the centre.

    From a per-vehicle acceleration disturbance to the shape error (the positions' part
    off the weighted centre), and from a common one to the centre
    (:func:`shoal.vehicles.capability.peak_gain`). Each is None when its modes do not
    decay, and the shape's when the fleet has more than DRIFT_GAIN_MAX_AGENTS vehicles.
    """
    n = scenario.n_agents
    centre_modes_ = center_modes(K1).real
    centre = None
    if centre_modes_.max() < -1e-9:
        centre = peak_gain(
            center_matrix(K1), np.array([[0.0], [1.0]]), np.array([[1.0, 0.0]]),
            12.0 / abs(centre_modes_.max()),
        )  # fmt: skip
    if stab is None or not stab.stable or n > DRIFT_GAIN_MAX_AGENTS or n < 2:
        return None, centre
    L = scenario.topology.laplacian().toarray()
    A = np.kron(np.eye(n), center_matrix(K1)) - np.kron(L, np.array([[0.0, 0.0], list(K2)]))
    slowest = float(np.max(stab.max_real_part)) if stab.max_real_part.size else -1.0
    B = np.zeros((2 * n, n))
    B[1::2, :] = np.eye(n)
    C = np.zeros((n, 2 * n))
    C[:, 0::2] = np.eye(n)
    projection = np.eye(n) - np.outer(np.ones(n), left)
    return peak_gain(A, B, projection @ C, 12.0 / max(abs(slowest), 1e-3)), centre
