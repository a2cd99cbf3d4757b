"""Fleet events: a vehicle lost, a link cut or restored, at a time (docs/resilience.md).

A scenario's ``[[events]]`` tables, checked against the graph they change: every vehicle
named is in the fleet (1-based in files, 0-based here), every link cut is one the graph has
and is live at that time, every link restored is one that was cut, no vehicle is lost twice,
and every time is inside the run. Between two events the fleet's graph is fixed: the
vehicles still in it and the links still live (:meth:`FleetEvents.pieces`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from shoal.errors import ScenarioError
from shoal.graph.topology import Topology

#: The most events a scenario may hold (each splits the run and is judged by the design).
MAX_EVENTS = 1000


@dataclass(frozen=True)
class FleetEvent:
    """One change of the fleet at ``time`` (s); 0-based vehicles.

    Attributes
    ----------
    time : float
    kind : str
        ``"lose"`` (vehicle ``vehicle`` leaves the fleet with every link to and from it),
        ``"cut"`` or ``"restore"`` (the link ``link`` = (sender, receiver)).
    vehicle : int
        For ``lose`` (-1 otherwise).
    link : tuple of int
        For ``cut`` and ``restore`` (() otherwise).
    reform : str
        For ``lose``: ``"keep-slots"`` (the others keep their offsets) or ``"close-gaps"``
        (they take the formation's shape for one vehicle fewer, respaced).
    """

    time: float
    kind: str
    vehicle: int = -1
    link: tuple[int, ...] = ()
    reform: str = "keep-slots"

    def describe(self) -> str:
        """One phrase for a user, vehicles 1-based."""
        if self.kind == "lose":
            gaps = ", the others close the gap" if self.reform == "close-gaps" else ""
            return f"vehicle {self.vehicle + 1} lost at t = {self.time:g} s{gaps}"
        s, r = self.link
        verb = "cut" if self.kind == "cut" else "restored"
        return f"link {s + 1} -> {r + 1} {verb} at t = {self.time:g} s"


@dataclass(frozen=True)
class FleetPiece:
    """The fleet between two events.

    Attributes
    ----------
    start : float
        When the piece begins (s).
    lost : tuple of int
        The vehicles lost by then (0-based).
    cut : tuple of (int, int)
        The links (sender, receiver) dead in the piece.
    """

    start: float
    lost: tuple[int, ...]
    cut: tuple[tuple[int, int], ...]


@dataclass(frozen=True)
class FleetEvents:
    """A run's events in time order (stable: events at one time apply in file order).

    Attributes
    ----------
    events : tuple of FleetEvent
    start_cut : tuple of (int, int)
        Links (sender, receiver) dead from t = 0 (a switching schedule's first graph).
    """

    events: tuple[FleetEvent, ...] = ()
    start_cut: tuple[tuple[int, int], ...] = ()

    @property
    def times(self) -> np.ndarray:
        """The distinct event times (s), increasing."""
        return np.unique([e.time for e in self.events])

    def pieces(self) -> list[FleetPiece]:
        """The fleet from t = 0 and after each distinct event time."""
        pieces = [FleetPiece(0.0, (), tuple(sorted(self.start_cut)))]
        lost: list[int] = []
        cut: list[tuple[int, int]] = list(self.start_cut)
        for t in self.times:
            for event in self.events:
                if event.time != t:
                    continue
                if event.kind == "lose":
                    lost.append(event.vehicle)
                elif event.kind == "cut":
                    cut.append((event.link[0], event.link[1]))
                else:
                    cut.remove((event.link[0], event.link[1]))
            pieces.append(FleetPiece(float(t), tuple(sorted(lost)), tuple(sorted(cut))))
        return pieces

    def lost_at(self, times: np.ndarray, n_agents: int) -> np.ndarray:
        """(time, agent) True where the vehicle has left the fleet (from its event on).

        Parameters
        ----------
        times : numpy.ndarray
            Sample times (s).
        n_agents : int
        """
        gone = np.zeros((np.size(times), n_agents), dtype=bool)
        for event in self.events:
            if event.kind == "lose":
                gone[np.asarray(times) >= event.time, event.vehicle] = True
        return gone


@dataclass(frozen=True)
class SwitchingPlan:
    """A scenario's ``[switching]``: graphs held in turn, each for ``dwell_time``.

    Attributes
    ----------
    graphs : tuple of tuple of (int, int)
        Each graph's live links (sender, receiver), 0-based, a subset of the topology's.
    dwell_time : float
        How long each is held (s).
    """

    graphs: tuple[tuple[tuple[int, int], ...], ...]
    dwell_time: float


def check_switching(
    graphs: Sequence[Sequence[Sequence[int]]],
    dwell_time: float,
    edges: set[tuple[int, int]],
    n_agents: int,
    where: str = "switching",
) -> SwitchingPlan:
    """Check ``[switching]`` against the topology's links; 1-based in, 0-based out.

    Parameters
    ----------
    graphs : sequence of sequence of [sender, receiver]
    dwell_time : float
    edges : set of (int, int)
        The topology's links (sender, receiver), 0-based.
    n_agents : int
    where : str

    Raises
    ------
    ScenarioError
        Naming ``switching.graphs[k][j]`` for a link the topology does not have.
    """
    out = []
    for k, graph in enumerate(graphs):
        links = []
        for j, pair in enumerate(graph):
            key = f"{where}.graphs[{k}][{j}]"
            why = "([topology] holds every link a graph may use, with its weight)"
            links.append(_link(pair, edges, n_agents, key, "the topology", why))
        out.append(tuple(sorted(set(links))))
    return SwitchingPlan(tuple(out), float(dwell_time))


def check_events(
    rows: Sequence[tuple[float, str, int | Sequence[int], str]],
    edges: set[tuple[int, int]],
    n_agents: int,
    duration: float,
    where: str = "events",
) -> FleetEvents:
    """Check a scenario's events against its graph and run; 1-based vehicles in, 0-based out.

    Parameters
    ----------
    rows : sequence of (time, kind, target, reform)
        Each event as written: ``kind`` one of lose, cut, restore; ``target`` a vehicle or
        a [sender, receiver] pair, 1-based; ``reform`` keep-slots or close-gaps (a loss).
    edges : set of (int, int)
        The graph's links as (sender, receiver), 0-based.
    n_agents : int
    duration : float
        The run's length (s): an event must fall inside (0, duration).
    where : str
        The key path of the events in error messages.

    Raises
    ------
    ScenarioError
        Naming ``events[k]`` and what is wrong with it.
    """
    if len(rows) > MAX_EVENTS:
        raise ScenarioError(where, f"{len(rows)} events; at most {MAX_EVENTS}")
    order = sorted(range(len(rows)), key=lambda k: rows[k][0])
    lost: set[int] = set()
    cut: set[tuple[int, int]] = set()
    events = []
    for k in order:
        time, kind, target, reform = rows[k]
        at = f"{where}[{k}]"
        if not 0.0 < time < duration:
            raise ScenarioError(f"{at}.time", f"{time:g} s is outside the run (0, {duration:g}) s")
        if kind == "lose":
            assert isinstance(target, int)
            vehicle = _vehicle(target, n_agents, f"{at}.lose")
            if vehicle in lost:
                raise ScenarioError(f"{at}.lose", f"vehicle {target} is already lost")
            if len(lost) + 1 >= n_agents:
                raise ScenarioError(f"{at}.lose", "would leave no vehicle in the fleet")
            lost.add(vehicle)
            events.append(FleetEvent(float(time), kind, vehicle=vehicle, reform=reform))
            continue
        assert not isinstance(target, int)
        key = f"{at}.{kind}"
        why = f"(receiver {target[1]} does not hear sender {target[0]})" if len(target) == 2 else ""
        link = _link(target, edges, n_agents, key, "the graph", why)
        if kind == "cut":
            if link in cut:
                raise ScenarioError(key, f"link {target[0]} -> {target[1]} is already cut")
            cut.add(link)
        else:
            if link not in cut:
                raise ScenarioError(key, f"link {target[0]} -> {target[1]} was not cut")
            cut.remove(link)
        events.append(FleetEvent(float(time), kind, link=link))
    return FleetEvents(tuple(events))


def switching_events(
    graphs: Sequence[Sequence[tuple[int, int]]],
    links: Sequence[tuple[int, int]],
    dwell: float,
    duration: float,
) -> FleetEvents:
    """Periodic switching: graph k of ``graphs`` live on [k dwell, (k + 1) dwell), in turn.

    Parameters
    ----------
    graphs : sequence of sequence of (int, int)
        Each graph's live links (sender, receiver), 0-based; each a subset of ``links``.
    links : sequence of (int, int)
        Every link of the topology.
    dwell : float
        How long each graph is held (s).
    duration : float
        The run (s).

    Raises
    ------
    ScenarioError
        When the schedule would pass :data:`MAX_EVENTS` changes.
    """
    live = [set(g) for g in graphs]
    every = set(links)
    switches = int(np.ceil(duration / dwell - 1e-9)) - 1
    changes = sum(
        len(live[k % len(live)] ^ live[(k + 1) % len(live)]) for k in range(max(switches, 0))
    )
    if changes > MAX_EVENTS:
        raise ScenarioError(
            "switching.dwell_time",
            f"{changes} link changes over the run, past {MAX_EVENTS}: a longer dwell, or a "
            f"shorter run",
        )
    events = []
    for k in range(1, switches + 1):
        before, after = live[(k - 1) % len(live)], live[k % len(live)]
        t = k * dwell
        events += [FleetEvent(t, "cut", link=link) for link in sorted(before - after)]
        events += [FleetEvent(t, "restore", link=link) for link in sorted(after - before)]
    return FleetEvents(tuple(events), tuple(sorted(every - live[0])))


def topology_links(topology: Topology) -> set[tuple[int, int]]:
    """The topology's links as (sender, receiver) pairs, 0-based.

    Parameters
    ----------
    topology : Topology
        Receiver-row weights: ``W[i, j] > 0`` is the link (j, i).
    """
    receivers, senders, _ = topology.edges
    return set(zip(senders.tolist(), receivers.tolist(), strict=True))


def _link(
    pair: Sequence[int], edges: set[tuple[int, int]], n_agents: int, key: str, graph: str, why: str
) -> tuple[int, int]:
    """A written [sender, receiver] (1-based) checked against the links, returned 0-based."""
    if len(pair) != 2:
        raise ScenarioError(key, f"expected [sender, receiver], got {list(pair)}")
    link = (_vehicle(pair[0], n_agents, key), _vehicle(pair[1], n_agents, key))
    if link not in edges:
        raise ScenarioError(key, f"{graph} has no link {pair[0]} -> {pair[1]} {why}")
    return link


def _vehicle(value: int, n_agents: int, key: str) -> int:
    """A 1-based vehicle number checked against the fleet, returned 0-based."""
    if not 1 <= value <= n_agents:
        raise ScenarioError(key, f"vehicle {value} is not in the fleet (1..{n_agents})")
    return value - 1
