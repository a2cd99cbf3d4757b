"""The certificate :func:`shoal.mission.design.design` returns: what holds, what fails, and why.

:class:`Design` holds every figure of the certificate (the spanning tree, Theorem 1's
feasibility and stability, Theorem 2's gains, the centre, the channel and the capability
check) and says it three ways: ``ok`` and ``failures``, a dictionary for
``shoal design --json``, and the notes a person reads.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from shoal.certify.channel import ChannelCertificate
from shoal.certify.feasibility import FeasibilityReport
from shoal.certify.sampled import SampledCertificate
from shoal.certify.theory import StabilityReport, Theorem2Gain
from shoal.graph.topology import SpanningTreeReport
from shoal.mission.design_resilience import Resilience
from shoal.mission.design_safety import SafetyDesign
from shoal.mission.design_switching import SwitchingDesign
from shoal.vehicles.capability import Capability, IdealPath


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
        scenario's step), which ``simulate`` reuses as its ideal fleet when it can (with
        a safety filter, the filtered fleet).
    safety : SafetyDesign or None
        The ``[safety]`` block: the filter, the formation's clearance and barrier slack,
        and what the guarantee assumes (:mod:`shoal.mission.design_safety`).
    resilience : Resilience or None
        What each single loss and each of the scenario's events does to the fleet
        (:mod:`shoal.mission.design_resilience`).
    switching : SwitchingDesign or None
        The ``[switching]`` block: the dwell proven, the worst switching found
        (:mod:`shoal.mission.design_switching`).
    controller : SampledCertificate or None
        ``[controller]``: the sampled-data loop's stability at its period and the longest
        period the gains tolerate (:mod:`shoal.certify.sampled`).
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
    safety: SafetyDesign | None = None
    resilience: Resilience | None = None
    switching: SwitchingDesign | None = None
    controller: SampledCertificate | None = None

    @property
    def ok(self) -> bool:
        """Spanning tree, feasible and stable: the formation is achieved (Theorem 1).

        With a safety filter, also a formation the filter can leave alone; with fleet
        events, a fleet each event leaves certified; with ``[switching]``, a certified
        dwell (the topology, every link at once, is never live: its stability is the
        switching block's, graph by graph).
        """
        return bool(
            self.tree.has_spanning_tree
            and self.feasibility.feasible
            and self.stability is not None
            and (self.stability.stable or self.switching is not None)
            and (
                self.channel is None
                or self.channel.stable is not False
                or self.switching is not None
            )
            and (self.safety is None or self.safety.guaranteed)
            and (self.resilience is None or not self.resilience.failures)
            and (self.switching is None or not self.switching.failures)
            and (self.controller is None or self.controller.stable)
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
        if self.stability is not None and not self.stability.stable and self.switching is None:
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
        if self.safety is not None:
            out += list(self.safety.refusals)
        if self.resilience is not None:
            out += self.resilience.failures
        if self.switching is not None:
            out += self.switching.failures
        c = self.controller
        if c is not None and not c.stable:
            longest = "" if c.longest_period is None else f" {c.longest_period:.4g} s"
            out.append(
                f"unstable with the controller's period {c.period:g} s: a mode's map grows "
                f"errors by {c.radius:.4g} a tick (the gains tolerate periods up to{longest})"
            )
        return out

    def to_dict(self) -> dict[str, Any]:
        """The certificate as JSON-ready data (agents 1-based, complex as [re, im]).

        A ``safety`` block only for a scenario with ``[safety]``.
        """
        out = self._theorem_dict()
        if self.safety is not None:
            out["safety"] = self.safety.as_json()
        if self.resilience is not None:
            out["resilience"] = self.resilience.as_json()
        if self.switching is not None:
            out["switching"] = self.switching.as_json()
        if self.controller is not None:
            c = self.controller
            out["controller"] = {
                "period": c.period,
                "stable": c.stable,
                "spectral_radius": c.radius,
                "longest_period": c.longest_period,
            }
        return out

    def _theorem_dict(self) -> dict[str, Any]:
        """The certificate's blocks of every scenario."""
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
