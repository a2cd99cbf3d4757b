"""Scenarios built in Python: the values a file's sections would give, checked as a file's."""

from __future__ import annotations

from typing import Any

from shoal.channels.base import Channel, check_channel_step
from shoal.channels.ideal import IDEAL
from shoal.errors import ScenarioError
from shoal.formation import Formation
from shoal.graph.events import FleetEvents
from shoal.graph.topology import Topology
from shoal.limits import check_agent_steps, check_steps
from shoal.options import validated
from shoal.scenario.build import Gains, SimulationSettings
from shoal.scenario.load import NO_EVENTS, Scenario, scenario_events
from shoal.scenario.schema import ControllerSpec, EventSpec, SafetySpec
from shoal.vehicles import IDEAL_VEHICLE, Vehicle


def make_scenario(
    name: str,
    topology: Topology,
    formation: Formation,
    initial_position: Any,
    initial_velocity: Any,
    K1: Any = None,
    K2: Any = None,
    duration: float = 60.0,
    dt: float = 0.01,
    output_dt: float | None = None,
    vehicle: Vehicle | None = None,
    channel: Channel | None = None,
    description: str = "",
    safety: dict[str, Any] | None = None,
    events: list[dict[str, Any]] | None = None,
    controller_period: float | None = None,
) -> Scenario:
    """A scenario built in Python, without TOML: the values a file's sections would give.

    Parameters
    ----------
    name : str
        The scenario's name (in file names and reports).
    topology : Topology
        Receiver-row convention: W[i, j] > 0 means agent i hears agent j (for example
        :func:`shoal.graph.cycle`).
    formation : Formation
        The desired offsets m_i(t) (:func:`shoal.formation_from_expressions`, a shape of
        :mod:`shoal.formation.shapes`, or a :class:`shoal.CallableFormation`).
    initial_position, initial_velocity : array_like
        theta(0), shaped (agent, axis).
    K1 : array_like, optional
        [k11, k12]; by default the centre's modes both at -0.2 1/s, as a file without
        ``[gains]`` gets.
    K2 : array_like, optional
        [k21, k22]; Theorem 2 designs it when absent.
    duration, dt : float
        Seconds simulated and the RK4 step.
    output_dt : float, optional
        Spacing of the saved samples (a multiple of dt; 0.1 s or dt by default).
    vehicle : Vehicle, optional
        The double integrator by default.
    channel : channel value, optional
        Ideal links by default.
    description : str
        One line for reports.
    safety : dict, optional
        A ``[safety]`` table's keys and values (docs/safety.md), validated as a file's.
    events : list of dict, optional
        ``[[events]]`` tables (docs/resilience.md): ``{"time": 20.0, "lose": 3}``, ...
    controller_period : float, optional
        ``[controller] period`` (s, at least dt): the command held between ticks
        (docs/runtime.md).

    Raises
    ------
    ScenarioError
        Values that do not fit together (shapes, a formation for another fleet).
    """
    from shoal.certify.theory import k1_from_modes
    from shoal.scenario.build import DEFAULT_CENTER_MODES, checked_gain
    from shoal.sim.fleet import checked_states
    from shoal.text import plain

    def one_line(text: object) -> bool:  # no newline, no control character
        return isinstance(text, str) and "\n" not in text and plain(text) == text

    if not one_line(name) or not name.strip():
        raise ScenarioError("name", f"expected a name without control characters, got {name!r}")
    if not one_line(description):
        raise ScenarioError("description", "expected one line of text without control characters")
    if not isinstance(topology, Topology):
        raise ScenarioError("topology", f"expected a shoal Topology, got {type(topology).__name__}")
    if not isinstance(formation, Formation):
        raise ScenarioError(
            "formation", f"expected a shoal Formation, got {type(formation).__name__}"
        )
    if vehicle is not None and not isinstance(vehicle, Vehicle):
        raise ScenarioError("vehicle", f"expected a Vehicle, got {type(vehicle).__name__}")
    n, dim = topology.n_agents, formation.dimension
    position = checked_states("initial_position", initial_position, n)
    velocity = checked_states("initial_velocity", initial_velocity, n)
    for label, value in (("initial_position", position), ("initial_velocity", velocity)):
        if value.shape != (n, dim):
            raise ScenarioError(label, f"has shape {value.shape}; expected ({n}, {dim})")
    if formation.n_agents != n:
        raise ScenarioError(
            "formation", f"is for {formation.n_agents} agents; the topology has {n}"
        )
    k1 = k1_from_modes(list(DEFAULT_CENTER_MODES)) if K1 is None else checked_gain(K1, "K1")
    k2 = None if K2 is None else checked_gain(K2, "K2")
    if output_dt is None:
        check_steps(duration, dt, dt)  # dt first: the default output step is made of it
        output_dt = min(max(dt, round(0.1 / dt) * dt), duration)
    check_steps(duration, dt, output_dt)
    step = output_dt
    settings = SimulationSettings(float(duration), float(dt), float(step))
    check_agent_steps(n, settings.duration, settings.dt, "duration")
    if channel is not None:
        check_channel_step(channel, settings.dt, "dt")
    if controller_period is not None:
        period = validated(ControllerSpec, {"period": controller_period}, "controller").period
        if period < settings.dt:
            raise ScenarioError("controller.period", f"{period:g} s is shorter than dt = {dt:g} s")
    return Scenario(
        name=name,
        dimension=dim,
        topology=topology,
        formation=formation,
        gains=Gains(k1, k2, "given"),
        initial_position=position,
        initial_velocity=velocity,
        simulation=settings,
        description=description,
        vehicle=IDEAL_VEHICLE if vehicle is None else vehicle,
        channel=IDEAL if channel is None else channel,
        safety=None if safety is None else validated(SafetySpec, safety, "safety"),
        events=NO_EVENTS if events is None else _events(events, topology, settings.duration),
        controller_period=None if controller_period is None else float(controller_period),
    )


def _events(tables: list[dict[str, Any]], topology: Topology, duration: float) -> FleetEvents:
    """``[[events]]`` given in Python, checked as a file's; close-gaps is refused here.

    A Python formation cannot be built again for fewer vehicles (a file's ``[formation]``
    table can: :mod:`shoal.scenario.reform`).
    """
    specs = [validated(EventSpec, e, f"events[{k}]") for k, e in enumerate(tables)]
    for k, spec in enumerate(specs):
        if spec.reform == "close-gaps":
            raise ScenarioError(
                f"events[{k}].reform",
                "close-gaps builds the [formation] table again for the fleet left; a formation "
                "made in Python cannot be: use keep-slots, or a scenario file",
            )
    return scenario_events(specs, topology, duration)
