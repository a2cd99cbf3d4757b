"""The design's switching block: graphs held in turn, the dwell time proven, the worst found.

A scenario's ``[switching]`` lists graphs over the topology's links and the dwell each is held
(docs/resilience.md). The certificate (:mod:`shoal.certify.switching`) gives a common
quadratic Lyapunov function (any switching is stable) or the shortest dwell time proven by
multiple Lyapunov functions; the search (:mod:`shoal.certify.switching_search`) gives the
fastest-growing periodic switching at the scenario's dwell, and, scanning down from the
proven dwell, the longest dwell at which it finds a diverging one (how conservative the
bound is). A dwell below the proven one, or one at which the search finds divergence, is a
failure of the design.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from shoal.certify.resilience import reduced_graph
from shoal.certify.switching import SwitchingCertificate, certify_switching, disagreement_matrix
from shoal.certify.switching_search import WorstSwitching, first_divergence, worst_switching
from shoal.channels.ideal import Ideal
from shoal.graph.events import topology_links
from shoal.graph.topology import Topology
from shoal.scenario.load import Scenario


@dataclass(frozen=True)
class SwitchingDesign:
    """``shoal design --json`` ``switching``.

    Attributes
    ----------
    dwell_time : float
        The scenario's dwell (s).
    certificate : SwitchingCertificate
    at_dwell : WorstSwitching
        The fastest-growing periodic switching found at the scenario's dwell.
    first_divergence : WorstSwitching or None
        The longest dwell, scanning down from the proven one (or the scenario's), at which
        the search finds a diverging sequence.
    trees : tuple of bool
        Whether each graph alone has a spanning tree.
    notes : tuple of str
        What the block does not cover (the design's warnings).
    """

    dwell_time: float
    certificate: SwitchingCertificate
    at_dwell: WorstSwitching
    first_divergence: WorstSwitching | None
    trees: tuple[bool, ...]
    notes: tuple[str, ...] = ()

    @property
    def failures(self) -> list[str]:
        """Why switching at the scenario's dwell is not certified (one line each)."""
        c = self.certificate
        if c.dwell_time is None:
            unstable = [str(k + 1) for k, ok in enumerate(c.each_stable) if not ok]
            return [
                f"switching: graph {', '.join(unstable)} alone does not reach the formation "
                f"with these gains (no dwell time is proven)"
                if unstable
                else "switching: no Lyapunov certificate found for any dwell time"
            ]
        out = []
        if self.at_dwell.growth > 0:
            out.append(
                f"switching every {self.dwell_time:g} s diverges: graphs "
                f"{_seq(self.at_dwell.sequence)} held {_holds(self.at_dwell.holds)} s grow the "
                f"disagreement at {self.at_dwell.growth:.3g} 1/s"
            )
        elif self.dwell_time < c.dwell_time:
            out.append(
                f"switching every {self.dwell_time:g} s is not proven: the shortest dwell proven "
                f"is {c.dwell_time:.4g} s (the search found no diverging sequence at "
                f"{self.dwell_time:g} s, which is not a proof)"
            )
        return out

    def as_json(self) -> dict[str, Any]:
        """The block, graphs numbered from 1."""
        c = self.certificate
        first = self.first_divergence
        return {
            "dwell_time": self.dwell_time,
            "graphs": len(self.trees),
            "spanning_trees": list(self.trees),
            "each_stable": list(c.each_stable),
            "decay_rates": list(c.decay_rates),
            "common_lyapunov": c.common_lyapunov,
            "common_decay_rate": c.common_decay,
            "proven_dwell_time": c.dwell_time,
            "mu": c.mu,
            "lambda_0": c.lambda_0,
            "method": c.method,
            "certified": not self.failures,
            "worst_at_dwell": _worst(self.at_dwell),
            "first_diverging_dwell": None if first is None else _worst(first),
            "conservatism": None
            if first is None or not c.dwell_time
            else c.dwell_time / first.dwell,
        }


def switching_topologies(topology: Topology, graphs: tuple) -> list[Topology]:
    """Each graph as a topology over every vehicle: the topology's links it keeps.

    Parameters
    ----------
    topology : Topology
        Every link, with its weight.
    graphs : tuple of tuple of (int, int)
        Each graph's live links (sender, receiver), 0-based.
    """
    links = topology_links(topology)
    return [reduced_graph(topology, cut=sorted(links - set(g))).topology for g in graphs]


def design_switching(
    scenario: Scenario, K1: np.ndarray, K2: np.ndarray | None, union_stable: bool
) -> SwitchingDesign | None:
    """The switching block of a scenario with ``[switching]`` (None without, or without K2).

    Parameters
    ----------
    scenario : Scenario
    K1, K2 : numpy.ndarray
        The design's gains.
    union_stable : bool
        Theorem 1 on the [topology] itself (every link at once).
    """
    plan = scenario.switching
    if plan is None or K2 is None:
        return None
    tops = switching_topologies(scenario.topology, plan.graphs)
    cert = certify_switching(K1, K2, tops)
    ms = [disagreement_matrix(K1, K2, t) for t in tops]
    at_dwell = worst_switching(ms, plan.dwell_time)
    start = cert.dwell_time if cert.dwell_time else plan.dwell_time
    first = first_divergence(ms, start) if cert.dwell_time != 0.0 else None
    trees = tuple(t.spanning_tree().has_spanning_tree for t in tops)
    notes = []
    if not union_stable:
        notes.append(
            "the [topology] with every link at once is unstable with these gains; it is never "
            "live under [switching], whose block judges each graph"
        )
    if not isinstance(scenario.channel, Ideal):
        notes.append(
            "the switching certificate is for ideal links: the channel's own certificate is of "
            "the [topology] with every link at once, not of the switching fleet"
        )
    return SwitchingDesign(plan.dwell_time, cert, at_dwell, first, trees, tuple(notes))


def _worst(w: WorstSwitching) -> dict[str, Any]:
    return {
        "dwell": w.dwell,
        "growth_rate": w.growth,
        "sequence": [g + 1 for g in w.sequence],
        "holds": list(w.holds),
    }


def _seq(sequence: tuple[int, ...]) -> str:
    return " -> ".join(str(g + 1) for g in sequence)


def _holds(holds: tuple[float, ...]) -> str:
    return ", ".join(f"{h:g}" for h in holds)
