"""Scenario files: reading, validating and building them, and the packaged scenarios.

A scenario is read with :mod:`tomllib`, validated with pydantic against
:mod:`shoal.scenario.schema` (unknown keys are errors), then built into plain values by
:mod:`shoal.scenario.build`: a :class:`~shoal.graph.Topology`, a formation, gains, initial
states, simulation settings and a vehicle model. Every error is a
:class:`~shoal.errors.ScenarioError` naming the key path (``formation.position[1]``).
Nothing a scenario contains is executed: expressions go through the whitelist of
:mod:`shoal.formation.expressions`. The schema is documented in ``docs/scenarios.md``.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from shoal.channels.base import Channel, check_channel_step
from shoal.channels.ideal import IDEAL
from shoal.errors import ScenarioError
from shoal.formation import Formation
from shoal.graph.events import (
    FleetEvents,
    SwitchingPlan,
    check_events,
    check_switching,
    switching_events,
    topology_links,
)
from shoal.graph.topology import Topology
from shoal.limits import check_agent_steps
from shoal.options import validated
from shoal.scenario.build import (
    Gains,
    SimulationSettings,
    build_formation,
    build_gains,
    build_initial,
    build_simulation,
    build_topology,
)
from shoal.scenario.reform import reformed_formation
from shoal.scenario.registry import build_channel, build_vehicle
from shoal.scenario.schema import EventSpec, SafetySpec, ScenarioSpec
from shoal.sim.fleet import Fleet
from shoal.vehicles import IDEAL_VEHICLE, Vehicle
from shoal.vehicles.base import BuildContext
from shoal.vehicles.hulls import Hull

__all__ = [
    "Gains",
    "Scenario",
    "SimulationSettings",
    "build_scenario",
    "load_scenario",
    "packaged_names",
    "packaged_text",
    "parse_scenario",
    "read_toml",
    "scenario_changes",
    "scenario_events",
]

#: A run without fleet events.
NO_EVENTS = FleetEvents()


@dataclass(frozen=True, eq=False)
class Scenario:
    """A validated scenario: everything the design and the simulator need.

    Attributes
    ----------
    name, description : str
    dimension : int
        Number of axes n.
    topology : Topology
        Receiver-row convention.
    formation : Formation
    gains : Gains
    initial_position, initial_velocity : numpy.ndarray
        theta(0), shaped (agent, axis).
    simulation : SimulationSettings
    vehicle : Vehicle
        The vehicle model (the double integrator by default).
    channel : channel value
        The links between the vehicles (ideal by default).
    safety : SafetySpec or None
        The ``[safety]`` table as written (None: no collision filter); the design resolves
        its defaults (:mod:`shoal.mission.design_safety`).
    events : FleetEvents
        Vehicles lost and links cut or restored during the run (none by default); with
        ``switching``, the schedule of its graphs.
    switching : SwitchingPlan or None
        The ``[switching]`` graphs and dwell time (docs/resilience.md).
    controller_period : float or None
        ``[controller] period`` (s): the command computed every period and held (None:
        continuous time; docs/runtime.md).
    source : str
        The TOML text it came from ("" when built in Python).
    """

    name: str
    dimension: int
    topology: Topology
    formation: Formation
    gains: Gains
    initial_position: np.ndarray
    initial_velocity: np.ndarray
    simulation: SimulationSettings
    description: str = ""
    source: str = field(default="", repr=False)
    vehicle: Vehicle = IDEAL_VEHICLE
    channel: Channel = IDEAL
    safety: SafetySpec | None = None
    events: FleetEvents = NO_EVENTS
    switching: SwitchingPlan | None = None
    controller_period: float | None = None

    @property
    def hull(self) -> Hull | None:
        """The nominal hull of a fleet whose vehicles have one (None otherwise)."""
        return self.vehicle.hull

    @property
    def n_agents(self) -> int:
        """N."""
        return self.topology.n_agents

    def fleet(self, K1: np.ndarray, K2: np.ndarray, vehicle: Vehicle | None = None) -> Fleet:
        """The engine's fleet of this scenario under gains K1 and K2 (a certificate's).

        Parameters
        ----------
        K1, K2 : numpy.ndarray
            The gains.
        vehicle : Vehicle, optional
            Another vehicle model than the scenario's (the ideal fleet's, for one).
        """
        return Fleet(
            self.topology,
            K1,
            K2,
            self.initial_position,
            self.initial_velocity,
            self.vehicle if vehicle is None else vehicle,
        )


# ---------------------------------------------------------------------------- loading
def packaged_names() -> list[str]:
    """Names of the scenarios shipped with shoal."""
    folder = resources.files("shoal") / "scenarios"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def packaged_text(name: str) -> str:
    """The TOML text of a packaged scenario.

    Parameters
    ----------
    name : str
        A packaged scenario's name (``shoal list`` shows them).
    """
    return (resources.files("shoal") / "scenarios" / f"{name}.toml").read_text(encoding="utf-8")


def load_scenario(path_or_name: str | Path) -> Scenario:
    """Load and validate a scenario file, or a packaged scenario by name.

    Parameters
    ----------
    path_or_name : str or Path
        A path to a ``.toml`` file, or the name of a packaged scenario (``paper-sim1``).

    Raises
    ------
    ScenarioError
        Missing file, bad TOML, or any invalid value, with its key path.

    Examples
    --------
    >>> sc = load_scenario("paper-sim1")
    >>> sc.n_agents, sc.dimension
    (5, 2)
    """
    path = Path(path_or_name)
    if path.is_file():
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise ScenarioError(str(path), f"cannot read: {exc}") from None
        return parse_scenario(text, origin=str(path))
    name = str(path_or_name)
    if name in packaged_names():
        return parse_scenario(packaged_text(name), origin=name)
    if path.suffix == ".toml" or path.parent != Path("."):
        raise ScenarioError(str(path), "no such scenario file")
    raise ScenarioError(
        name,
        f"no scenario file or packaged scenario by this name (packaged: {', '.join(packaged_names())})",
    )


def parse_scenario(text: str, origin: str = "<string>") -> Scenario:
    """Validate TOML text and build the scenario; see :func:`load_scenario`.

    Parameters
    ----------
    text : str
        The TOML text.
    origin : str
        Where it came from, for error messages.

    Raises
    ------
    ScenarioError
        Bad TOML or any invalid value, with its key path.
    """
    return build_scenario(read_toml(text, origin), source=text)


#: Largest accepted scenario or sweep file (characters).
MAX_FILE_CHARS = 50_000_000


def read_toml(text: str, origin: str) -> dict[str, Any]:
    """Parse TOML text; every failure (syntax, nesting too deep, size) is a ScenarioError.

    Parameters
    ----------
    text : str
        The TOML text.
    origin : str
        Where it came from, for error messages.
    """
    if len(text) > MAX_FILE_CHARS:
        raise ScenarioError(origin, f"file larger than {MAX_FILE_CHARS} characters")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(origin, f"invalid TOML: {exc}") from None
    except RecursionError:
        raise ScenarioError(origin, "invalid TOML: arrays or tables nested too deeply") from None


def build_scenario(
    data: dict[str, Any], source: str = "", cache: dict[Any, Any] | None = None
) -> Scenario:
    """Validate a scenario given as a dict (the parsed TOML) and build it.

    Parameters
    ----------
    data : dict
        The parsed TOML.
    source : str
        The text it came from, kept on the scenario.
    cache : dict, optional
        Built topologies, formations and vehicles by their validated section: scenarios
        that share a section (the runs of a sweep) share the object, built once.
    """
    spec = validated(ScenarioSpec, data)
    simulation = build_simulation(spec.simulation)

    def built(key: tuple[Any, ...], make: Any) -> Any:
        if cache is None:
            return make()
        if key not in cache:
            cache[key] = make()
        return cache[key]

    topology = built(
        ("topology", spec.topology.model_dump_json()), lambda: build_topology(spec.topology)
    )
    n, dim = topology.n_agents, spec.dimension
    check_agent_steps(n, simulation.duration, simulation.dt, "simulation.duration")
    context = BuildContext(n, dim, simulation.duration, spec.environment)
    vehicle = built(
        (
            "vehicle",
            repr(sorted(spec.vehicle.items())),
            spec.environment.model_dump_json(),
            n,
            dim,
            simulation.duration,
        ),
        lambda: build_vehicle(spec.vehicle, context),
    )
    channel = build_channel(spec.channel, context)
    check_channel_step(channel, simulation.dt, "simulation.dt")
    formation = built(
        ("formation", spec.formation.model_dump_json(), n, dim),
        lambda: build_formation(spec.formation, n, dim),
    )
    gains = build_gains(spec.gains)
    position, velocity = build_initial(spec.initial, n, dim)
    changes = scenario_changes(spec, topology, simulation.duration)
    if spec.controller is not None and spec.controller.period < simulation.dt:
        raise ScenarioError(
            "controller.period",
            f"{spec.controller.period:g} s is shorter than the step dt = {simulation.dt:g} s",
        )
    formation = reformed_formation(formation, changes["events"], spec.formation, dim)
    return Scenario(
        name=spec.name,
        dimension=dim,
        topology=topology,
        formation=formation,
        gains=gains,
        initial_position=position,
        initial_velocity=velocity,
        simulation=simulation,
        description=spec.description,
        source=source,
        vehicle=vehicle,
        channel=channel,
        safety=spec.safety,
        **changes,
        controller_period=None if spec.controller is None else spec.controller.period,
    )


def scenario_changes(spec: ScenarioSpec, topology: Topology, duration: float) -> dict[str, Any]:
    """``events`` and ``switching`` of a scenario: its [[events]], or its [switching] schedule.

    Parameters
    ----------
    spec : ScenarioSpec
    topology : Topology
    duration : float
    """
    if spec.switching is None:
        return {"events": scenario_events(spec.events, topology, duration)}
    if spec.events:
        raise ScenarioError("events", "[[events]] and [switching] cannot be combined")
    edges = topology_links(topology)
    plan = check_switching(
        spec.switching.graphs, spec.switching.dwell_time, edges, topology.n_agents
    )
    schedule = switching_events(plan.graphs, sorted(edges), plan.dwell_time, duration)
    return {"events": schedule, "switching": plan}


def scenario_events(specs: list[EventSpec], topology: Topology, duration: float) -> FleetEvents:
    """The ``[[events]]`` tables checked against the graph and the run.

    Parameters
    ----------
    specs : list of EventSpec
        The tables as validated.
    topology : Topology
    duration : float
        The run's length (s).
    """
    edges = topology_links(topology)
    rows = [spec.change for spec in specs]
    return check_events(rows, edges, topology.n_agents, duration)
