"""The engine's entry: vehicles driven by the formation protocol, integrated over [0, T].

Plain values in, plain values out: a topology, a formation, gains, initial states, a vehicle
model and step settings give a :class:`SimulationResult`. The protocol is computed over the
edge list from what each receiver holds of its senders (the channel decides), vectorised
over agents with the sparse incidence; no per-agent Python loop runs per step.

Batches: runs that share the topology's edges, the agent count and the axes are simulated
together along a leading batch axis of the initial states. Each run may have its own gains
(``K1``, ``K2`` shaped (batch, 2)), edge weights (``weights`` (batch, edge)), formation
(a sequence of formations that switch at the same times) and vehicle model (a sequence of
models of one kind, stacked into one whose parameters have a row per run).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from shoal.blas import one_blas_thread
from shoal.channels.base import Channel, check_channel_step
from shoal.channels.ideal import IDEAL
from shoal.errors import ScenarioError
from shoal.formation import Formation
from shoal.formation.batch import as_formation
from shoal.graph.events import FleetEvents
from shoal.limits import check_agent_steps, check_steps
from shoal.sim.closed_loop import ClosedLoop, SafetyLog
from shoal.sim.command_hold import CommandHold
from shoal.sim.edge_schedule import (
    EdgeSchedule,
    edge_live,
    extra_without_lost,
    schedule_of,
    without_lost,
)
from shoal.sim.fleet import Fleet
from shoal.sim.integrator import Integrator
from shoal.sim.integrators import integrator_named
from shoal.sim.protocol import EdgeList
from shoal.sim.remote import RemoteFleet
from shoal.sim.run_result import SimulationResult
from shoal.sim.safety import Safety
from shoal.sim.safety_agent import MOVED
from shoal.sim.safety_packets import SafetyPackets, packets_for
from shoal.sim.trajectory import StepGrid, Trajectory, step_grid


def run(
    fleet: Fleet,
    formation: Formation | Sequence[Formation],
    *,
    duration: float,
    dt: float,
    output_dt: float,
    channel: Channel = IDEAL,
    integrator: str | Integrator = "rk4",
    safety: Safety | None = None,
    events: FleetEvents | None = None,
    controller_period: float | None = None,
    remote: RemoteFleet | None = None,
) -> SimulationResult:
    """Simulate the fleet under the formation protocol.

    Parameters
    ----------
    fleet : Fleet
        Who hears whom, the gains, the initial states and the vehicles
        (:class:`~shoal.sim.fleet.Fleet`; a leading batch axis of the states is a batch of
        runs, each with its own gains, weights and vehicle model if given so).
    formation : Formation or sequence of Formation
        One shared by every run, or one per run of a batch (same breakpoints).
    duration, dt, output_dt : float
        Seconds; output_dt a whole multiple of dt.
    channel : Channel, optional
        What each receiver holds of each sender (:class:`~shoal.channels.base.Channel`); the
        ideal channel by default.
    integrator : {"rk4", "adaptive"} or Integrator
        Fixed-step RK4 landing on breakpoints (:class:`~shoal.sim.rk4.RK4`), or DOP853
        (:class:`~shoal.sim.adaptive.Adaptive`, rtol = atol = 1e-12 by default) restarted
        at each breakpoint; a name is looked up in :data:`shoal.sim.integrators.INTEGRATORS`.
    safety : Safety, optional
        A safety filter between the protocol and the vehicles (docs/safety.md): planar
        fleets, fixed-step rk4. Without one the run is what it has always been.
    events : FleetEvents, optional
        Vehicles lost and links cut or restored at given times (docs/resilience.md): the
        graph changes there, between two steps; a lost vehicle's samples from its event on
        are NaN. Without events the run is what it has always been.
    controller_period : float, optional
        A sampled-data controller (s): the command (protocol and filter) computed every
        period from the state then and held between ticks; fixed-step rk4, in numpy.
    remote : RemoteFleet, optional
        The vehicles' controllers run elsewhere (:mod:`shoal.sim.remote`): at each tick
        the commands are theirs; a single run with a ``controller_period``.

    Returns
    -------
    SimulationResult
        Partial (``partial`` True, with a reason) when the state diverged.

    Raises
    ------
    ScenarioError
        For a bad argument, named (``dt``, ``initial_position``, ...): the same rules as a
        scenario file's.
    """
    with one_blas_thread():
        if isinstance(integrator, str):
            integrator = integrator_named(integrator, dt)
        _check_arguments(fleet, channel, integrator, duration, dt, output_dt)
        formation = as_formation(formation)
        _check_safety(safety, integrator, formation.dimension)
        checked = fleet.checked(formation.n_agents, formation.dimension)
        agents = checked.topology.n_agents
        check_agent_steps(agents, duration, dt, "duration")
        edges = EdgeList.from_topology(checked.topology)
        vehicle = checked.vehicle
        runs = int(np.prod(checked.initial_position.shape[:-2], dtype=np.int64))
        log, safety, packets = _filter_parts(safety, channel, runs, agents, duration, events)
        schedule = schedule_of(events, edges, checked.weights, duration, safety)
        hold = _hold(controller_period, integrator, dt, duration, runs * agents)
        _check_remote(remote, hold, runs, safety)
        loop = ClosedLoop(
            vehicle,
            edges,
            checked.K1,
            checked.K2,
            checked.weights if schedule is None else schedule.live,
            channel,
            safety,
            log,
            schedule,
            hold,
            remote,
            packets,
        )
        grid: StepGrid = step_grid(
            duration, dt, output_dt, _knots(formation, channel, schedule, hold, duration)
        )
        initial = vehicle.initial_state(checked.initial_position, checked.initial_velocity)
        trajectory: Trajectory = integrator.integrate(loop, formation, initial, grid)
        # what the dataset records: the hulls (a vehicle whose outer loop sees something
        # else, such as a reference it tracks, says so in ``recorded_state``)
        position, velocity = vehicle.recorded_state(trajectory.states)
        f = formation.evaluate(trajectory.times)
        m = (
            _time_first(f.position, position),
            _time_first(f.velocity, position),
            _time_first(f.acceleration, position),
        )
        nominal, control, status = _commands(loop, trajectory, m)
        extra = vehicle.extra_outputs(trajectory.times, trajectory.states, control)
        if status is not None:
            extra.update(_safety_outputs(status, control - nominal))
        # information age, packets, live links
        extra.update(channel.outputs(trajectory.channel_history, trajectory.times, position))
        if events is not None and events.events:
            gone = events.lost_at(trajectory.times, checked.topology.n_agents)
            position, velocity, control = (
                without_lost(a, gone) for a in (position, velocity, control)
            )
            extra = {name: extra_without_lost(entry, gone) for name, entry in extra.items()}
        return SimulationResult(
            times=trajectory.times,
            position=position,
            velocity=velocity,
            control=control,
            states=trajectory.states,
            partial=trajectory.partial,
            reason=trajectory.reason,
            integrator=integrator.name,
            dt=dt,
            output_dt=output_dt,
            duration=duration,
            extra=extra,
            diverged_time=trajectory.diverged_time,
            edge_pairs=np.stack([edges.receivers + 1, edges.senders + 1], axis=1),
            safety_counts=None
            if log is None
            else log.counts.reshape((*checked.initial_position.shape[:-2], 3)),
            events=None if schedule is None else events,
            event_states=() if schedule is None else tuple(schedule.snapshots),
            edge_live=None
            if schedule is None
            else edge_live(schedule, trajectory.times, checked.initial_position.shape[:-2]),
        )


def _check_arguments(
    fleet: Fleet,
    channel: Channel,
    integrator: Integrator,
    duration: float,
    dt: float,
    output_dt: float,
) -> None:
    """The engine's arguments, checked as a scenario file's are (one named error each)."""
    for name, value, contract in (
        ("fleet", fleet, Fleet),
        ("channel", channel, Channel),
        ("integrator", integrator, Integrator),
    ):
        if not isinstance(value, contract):
            raise ScenarioError(
                name, f"expected a shoal {contract.__name__}, got {type(value).__name__}"
            )
    check_steps(duration, dt, output_dt)
    check_channel_step(channel, dt, "dt")
    if integrator.fixed_step is not None and integrator.fixed_step != dt:
        raise ScenarioError(
            "integrator",
            f"its step {integrator.fixed_step:g} s differs from dt = {dt:g} s",
        )


def _commands(
    loop: ClosedLoop, trajectory: Trajectory, m: tuple[np.ndarray, np.ndarray, np.ndarray]
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The protocol's u, the filtered command and the filter's bits at the output times.

    With a schedule, each output time takes the graph in force just after it (the
    command is right-continuous at an event, as in the formation).
    """
    states, times, history = trajectory.states, trajectory.times, trajectory.channel_history
    if loop.hold is not None:  # what was held at each output time
        return loop.hold.at_outputs(times)
    schedule = loop.schedule
    if schedule is None:
        return loop.filtered_command(states, m, times, history)
    piece = schedule.output_pieces(times)
    parts = []
    for k in np.unique(piece):
        at = piece == k
        schedule.live[:] = schedule.pieces[k]
        parts.append(
            (
                at,
                loop.filtered_command(
                    tuple(s[at] for s in states), tuple(v[at] for v in m), times[at], history
                ),
            )
        )
    nominal = np.empty((times.size, *parts[0][1][0].shape[1:]))
    control = np.empty_like(nominal)
    status = (
        None
        if parts[0][1][2] is None
        else np.empty((times.size, *parts[0][1][2].shape[1:]), dtype=parts[0][1][2].dtype)
    )
    for at, (n, c, s) in parts:
        nominal[at], control[at] = n, c
        if status is not None and s is not None:
            status[at] = s
    return nominal, control, status


def _knots(
    formation: Formation,
    channel: Channel,
    schedule: EdgeSchedule | None,
    hold: CommandHold | None,
    duration: float,
) -> np.ndarray:
    """Where steps must end.

    The formation's breakpoints, the channel's own step times (slots, arrivals), the events'
    (the graph changes between two steps) and the controller's ticks (no step straddles two).
    """
    knots = np.union1d(formation.breakpoints(0.0, duration), channel.knots(duration))
    if schedule is not None:
        knots = np.union1d(knots, schedule.times)
    if hold is not None:
        knots = np.union1d(knots, hold.tick_times(duration))
    return knots


#: Bytes a sampled-data run may keep of its ticks' commands (three arrays per tick).
HOLD_BYTES = 2_000_000_000


def _hold(
    period: float | None, integrator: Integrator, dt: float, duration: float, values: int
) -> CommandHold | None:
    """The sampled-data controller of a run (None: continuous time), checked and bounded."""
    if period is None:
        return None
    if not (isinstance(period, int | float) and math.isfinite(period) and period >= dt):
        raise ScenarioError(
            "controller.period",
            f"expected a number of seconds at least dt = {dt:g}, got {period!r}",
        )
    if integrator.fixed_step is None:
        raise ScenarioError(
            "integrator",
            f"a sampled-data controller runs with fixed-step rk4, not {integrator.name}",
        )
    needed = 3 * 8 * 3 * values * (int(duration / period) + 1)
    if needed > HOLD_BYTES:
        raise ScenarioError(
            "controller.period",
            f"the run would keep {needed / 1e9:.3g} GB of held commands (past "
            f"{HOLD_BYTES / 1e9:.3g} GB): a longer period, a shorter run or fewer vehicles",
        )
    return CommandHold(float(period))


def _check_remote(
    remote: RemoteFleet | None, hold: CommandHold | None, runs: int, safety: Safety | None
) -> None:
    """Refuse a remote fleet that is not one sampled run, or whose filter senses by range.

    The vehicles' own filters know each other from their frames (``messages``); a filter
    that senses by range has a fleet-wide second pass no vehicle computes alone.
    """
    if remote is not None and (hold is None or runs != 1):
        raise ScenarioError("controller.period", "a remote fleet is one run, sampled")
    if remote is not None and safety is not None and not safety.messages:
        raise ScenarioError(
            f"{safety.where}.sensing",
            'a remote fleet\'s vehicles filter from their frames: sensing = "messages" over '
            "TDMA links (over ideal links the filter senses by range, with a fleet-wide pass)",
        )


def _filter_parts(
    safety: Safety | None,
    channel: Channel,
    runs: int,
    agents: int,
    duration: float,
    events: FleetEvents | None,
) -> tuple[SafetyLog | None, Safety | None, SafetyPackets | None]:
    """The filter's log, the filter as the engine runs it, and its packets (``messages``)."""
    if safety is None:
        return None, None, None
    changes = events is not None and bool(events.events)
    safety, packets = packets_for(safety, channel, runs, agents, duration, changes)
    return SafetyLog.for_runs(runs, agents), safety, packets


def _check_safety(safety: Safety | None, integrator: Integrator, dimension: int) -> None:
    """Refuse a safety filter the engine cannot run: not a Safety, not planar, not rk4."""
    if safety is None:
        return
    if not isinstance(safety, Safety):
        raise ScenarioError("safety", f"expected a shoal Safety, got {type(safety).__name__}")
    if dimension != 2:
        raise ScenarioError(
            f"{safety.where}", f"the filter is for planar fleets (dimension = 2), not {dimension}"
        )
    if integrator.fixed_step is None:
        raise ScenarioError(
            "integrator",
            f"the safety filter runs with fixed-step rk4, not {integrator.name} (its command "
            f"is only piecewise smooth in the state)",
        )


def _safety_outputs(status: np.ndarray, correction: np.ndarray) -> dict[str, tuple]:
    """The dataset's safety variables: where the filter acted, and by how much."""
    agent = ("agent",) if status.ndim == 2 else ("run", "agent")  # a batch has one run axis
    return {
        "safety_active": (
            ("time", *agent),
            (status & MOVED) != 0,
            {"long_name": "the safety filter changed the command"},
        ),
        "safety_correction": (
            ("time", *agent, "axis"),
            correction,
            {"units": "m s-2", "long_name": "filtered minus nominal command"},
        ),
    }


def _time_first(values: np.ndarray, like: np.ndarray) -> np.ndarray:
    """Insert the batch axes of ``like`` (time, ..., agent, axis) after time in ``values``."""
    extra = like.ndim - values.ndim
    return values.reshape(values.shape[:1] + (1,) * extra + values.shape[1:])
