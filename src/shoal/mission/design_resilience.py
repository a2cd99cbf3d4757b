"""The design's resilience block: what each single loss does, and what the scenario's events do.

Every design judges each single vehicle loss again (Lemma 1 and Theorem 1 on the graph that
is left, with the same gains; the centre's new u1~ by Lemma 5), names the vehicles and links
whose single loss breaks the spanning tree, and gives the loss tolerance: the fewest vehicles
whose loss breaks it (:mod:`shoal.certify.resilience`). Each of the scenario's events is
judged on the graph after it; the centre from then on is Lemma 5 restarted at the event time
from the state the ideal fleet (double integrators over ideal links) reaches there. An event
that leaves the fleet without a spanning tree, or unstable, is a failure of the design.
Every part is counted before it runs and left out, with a note, past its bound.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from shoal.certify.center import formation_center
from shoal.certify.feasibility import feasibility
from shoal.certify.resilience import (
    GRAPH_PASS_BUDGET,
    SPECTRUM_AGENTS,
    SUBSET_BUDGET,
    VehicleLoss,
    critical_links,
    critical_vehicles,
    judge,
    loss_tolerance,
    reduced_graph,
    single_loss_visits,
    tolerance_cost,
    vehicle_losses,
)
from shoal.formation.reformed import AgentSubset
from shoal.graph.events import FleetEvent
from shoal.scenario.load import Scenario
from shoal.sim.engine import run
from shoal.vehicles import IDEAL_VEHICLE


@dataclass(frozen=True)
class EventVerdict:
    """The graph after one of the scenario's events (with every event at the same time).

    Attributes
    ----------
    event : FleetEvent
    spanning_tree : bool
    stable : bool or None
        Theorem 1 with the design's gains (None: not checked, see the notes).
    roots : tuple of int
        0-based.
    centre_weights : numpy.ndarray or None
        u1~ of the graph after the event, zero for the vehicles lost.
    centre_at_event, centre_at_end : numpy.ndarray or None
        The predicted centre's position and velocity (2, axis) at the event time and at the
        run's end, from the ideal fleet's state at the event (None without a centre).
    formation_feasible : bool
        Theorem 1's feasibility of the formation the vehicles left fly (re-formed or not),
        on the graph after the event, over the run's last quarter.
    """

    event: FleetEvent
    spanning_tree: bool
    stable: bool | None
    roots: tuple[int, ...]
    centre_weights: np.ndarray | None
    centre_at_event: np.ndarray | None
    centre_at_end: np.ndarray | None
    formation_feasible: bool = True

    @property
    def failure(self) -> str | None:
        """Why the fleet after this event is not certified (None when it is)."""
        if not self.spanning_tree:
            return f"{self.event.describe()}: the fleet left has no spanning tree"
        if self.stable is False:
            return f"{self.event.describe()}: the fleet left is unstable with the same gains"
        if not self.formation_feasible:
            return f"{self.event.describe()}: the formation left is infeasible on its graph"
        return None


@dataclass(frozen=True)
class Resilience:
    """``shoal design --json`` ``resilience``.

    Attributes
    ----------
    vehicle_losses : list of VehicleLoss or None
        Every single vehicle loss (None past :data:`GRAPH_PASS_BUDGET`).
    critical_vehicles : list of int or None
    critical_links : list of (int, int) or None
        (sender, receiver), 0-based.
    loss_tolerance : int or None
        The fewest losses that break the tree (None: no set does, or not computed; see
        ``tolerance_computed``).
    tolerance_computed : bool
    events : list of EventVerdict
    notes : list of str
    """

    vehicle_losses: list[VehicleLoss] | None
    critical_vehicles: list[int] | None
    critical_links: list[tuple[int, int]] | None
    loss_tolerance: int | None
    tolerance_computed: bool
    events: list[EventVerdict]
    notes: list[str]

    @property
    def failures(self) -> list[str]:
        """One line per scenario event that leaves the fleet uncertified."""
        return [v.failure for v in self.events if v.failure is not None]

    def as_json(self) -> dict[str, Any]:
        """The block, vehicles numbered from 1."""
        losses = None
        if self.vehicle_losses is not None:
            losses = [
                {
                    "vehicle": loss.vehicle + 1,
                    "spanning_tree": loss.spanning_tree,
                    "stable": loss.stable,
                    "roots": [r + 1 for r in loss.roots],
                    "centre_weights": _listed(loss.centre_weights),
                }
                for loss in self.vehicle_losses
            ]
        return {
            "vehicle_losses": losses,
            "critical_vehicles": None
            if self.critical_vehicles is None
            else [v + 1 for v in self.critical_vehicles],
            "critical_links": None
            if self.critical_links is None
            else [[s + 1, r + 1] for s, r in self.critical_links],
            "loss_tolerance": self.loss_tolerance,
            "loss_tolerance_computed": self.tolerance_computed,
            "events": [
                {
                    "event": v.event.describe(),
                    "time": v.event.time,
                    "spanning_tree": v.spanning_tree,
                    "stable": v.stable,
                    "roots": [r + 1 for r in v.roots],
                    "centre_weights": _listed(v.centre_weights),
                    "centre_at_event": _listed(v.centre_at_event),
                    "centre_at_end": _listed(v.centre_at_end),
                    "reform": v.event.reform if v.event.kind == "lose" else None,
                    "formation_feasible": v.formation_feasible,
                }
                for v in self.events
            ],
            "notes": list(self.notes),
        }


def design_resilience(
    scenario: Scenario,
    K1: np.ndarray,
    K2: np.ndarray | None,
    stable: bool,
    single_losses: bool = True,
) -> Resilience:
    """The resilience block of a scenario's design.

    Parameters
    ----------
    scenario : Scenario
    K1, K2 : numpy.ndarray
        The design's gains (K2 None when none was designed).
    stable : bool
        Whether the design itself is stable (the ideal fleet is flown for the events'
        centres only then).
    single_losses : bool
        Whether to judge every single loss and the loss tolerance (the events always are).
    """
    topology = scenario.topology
    notes: list[str] = []
    if not single_losses:
        events = _event_verdicts(scenario, K1, K2, stable)
        return Resilience(None, None, None, None, False, events, ["single losses not asked for"])
    losses = vehicles = links = None
    visits = single_loss_visits(topology)
    if visits <= GRAPH_PASS_BUDGET:
        losses = vehicle_losses(topology, K1, K2)
        vehicles = critical_vehicles(losses)
        links = critical_links(topology)
    else:
        notes.append(
            f"single losses not judged: {visits:.3g} edge visits, past the bound "
            f"{GRAPH_PASS_BUDGET:.3g}"
        )
    if topology.n_agents > SPECTRUM_AGENTS:
        notes.append(
            f"stability and the centre after a loss not judged past {SPECTRUM_AGENTS} agents "
            f"(a dense spectrum and a u1~ per loss): the spanning tree alone is"
        )
    passes, bound = tolerance_cost(topology)
    computed = passes <= SUBSET_BUDGET
    if vehicles and topology.spanning_tree().has_spanning_tree:
        tolerance, computed = 1, True  # a critical vehicle: one loss breaks it
    else:
        tolerance = loss_tolerance(topology, bound) if computed else None
    if not computed:
        notes.append(
            f"loss tolerance not computed: it needs more than {SUBSET_BUDGET:.3g} graph "
            f"visits (the subsets of vehicles below its bound, each a strong-components pass)"
        )
    events = _event_verdicts(scenario, K1, K2, stable)
    return Resilience(losses, vehicles, links, tolerance, computed, events, notes)


def _event_verdicts(
    scenario: Scenario, K1: np.ndarray, K2: np.ndarray | None, stable: bool
) -> list[EventVerdict]:
    """Each event judged on the graph after its time; the centre from the ideal fleet."""
    events = scenario.events
    if not events.events or scenario.switching is not None:  # its own block judges those
        return []
    pieces = events.pieces()[1:]
    states: dict[float, tuple[np.ndarray, np.ndarray]] = {}
    if K2 is not None and stable:
        sim = scenario.simulation
        ideal = run(
            scenario.fleet(K1, K2, IDEAL_VEHICLE),
            scenario.formation,
            duration=sim.duration,
            dt=sim.dt,
            # the states at the events are kept whatever the outputs: two samples suffice
            output_dt=sim.dt * max(1, math.floor(sim.duration / sim.dt * (1 - 1e-12))),
            events=events,
        )
        states = {t: (p, v) for t, p, v in ideal.event_states}
    verdicts = []
    times = list(events.times)
    for event in events.events:
        piece = pieces[times.index(event.time)]
        reduced = reduced_graph(scenario.topology, piece.lost, piece.cut)
        weights = reduced.centre_weights()
        at_event = at_end = None
        start = _nearest(states, event.time)
        if weights is not None and start is not None:
            t = np.array([event.time, scenario.simulation.duration])
            cx, cv = formation_center(
                t, start[0], start[1], scenario.formation, K1, weights, start=event.time
            )
            at_event, at_end = np.stack([cx[0], cv[0]]), np.stack([cx[1], cv[1]])
        left = AgentSubset(scenario.formation, tuple(int(k) for k in reduced.remaining))
        feasible = feasibility(left, reduced.topology, scenario.simulation.duration).feasible
        verdicts.append(
            EventVerdict(
                event,
                weights is not None,
                judge(reduced, K1, K2),
                reduced.roots(),
                weights,
                at_event,
                at_end,
                feasible,
            )
        )
    return verdicts


def _nearest(
    states: dict[float, tuple[np.ndarray, np.ndarray]], t: float
) -> tuple[np.ndarray, np.ndarray] | None:
    """The state kept at the event time ``t`` (the step grid may have moved it by 1e-9)."""
    for time, state in states.items():
        if abs(time - t) <= 1e-9 * max(1.0, abs(t)):
            return state
    return None


def _listed(values: np.ndarray | None) -> list[Any] | None:
    return None if values is None else np.asarray(values, dtype=float).tolist()
