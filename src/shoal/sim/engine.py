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

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from shoal.blas import one_blas_thread
from shoal.channels.base import Channel, check_channel_step
from shoal.channels.ideal import IDEAL
from shoal.errors import ScenarioError
from shoal.formation import Formation
from shoal.formation.batch import as_formation
from shoal.graph.topology import Topology
from shoal.limits import MAX_GAIN, MAX_STATE, check_agent_steps, check_steps
from shoal.sim.adaptive import Adaptive
from shoal.sim.closed_loop import ClosedLoop
from shoal.sim.integrator import Integrator
from shoal.sim.integrators import integrator_named
from shoal.sim.protocol import EdgeList
from shoal.sim.rk4 import RK4
from shoal.sim.trajectory import StepGrid, Trajectory, step_grid
from shoal.vehicles import IDEAL_VEHICLE, Vehicle
from shoal.vehicles.base import stack_runs


@dataclass(frozen=True)
class SimulationResult:
    """Output-time states of a run and what produced them.

    Attributes
    ----------
    times : numpy.ndarray
        Output times reached (s).
    position, velocity : numpy.ndarray
        Earth-frame outer-loop states, (time, ..., agent, axis).
    control : numpy.ndarray
        The protocol's u at the output times (right-continuous in the formation).
    extra : dict
        Variables the vehicle model adds (``name: (dims, values, attrs)``), e.g. heading.
    states : tuple of numpy.ndarray
        The vehicle model's full state at the output times.
    partial : bool
        True when the run stopped early; ``reason`` says why.
    reason : str
    integrator : str
    dt, output_dt, duration : float
    diverged_time : numpy.ndarray or None
        Per run of a batch, when its state diverged (NaN for runs that did not); see
        :class:`shoal.sim.trajectory.Trajectory`.
    edge_pairs : numpy.ndarray or None
        (edge, 2): each edge's receiver and sender, numbered from 1 (the ``edge``
        dimension of channel outputs).
    """

    times: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    control: np.ndarray
    states: tuple[np.ndarray, ...]
    partial: bool
    reason: str
    integrator: str
    dt: float
    output_dt: float
    duration: float
    extra: dict[str, tuple] = field(default_factory=dict)
    diverged_time: np.ndarray | None = None
    edge_pairs: np.ndarray | None = None


def run(
    topology: Topology,
    formation: Formation | Sequence[Formation],
    K1: np.ndarray,
    K2: np.ndarray,
    initial_position: np.ndarray,
    initial_velocity: np.ndarray,
    duration: float,
    dt: float,
    output_dt: float,
    integrator: str | RK4 | Adaptive = "rk4",
    vehicle: Vehicle | Sequence[Vehicle] | None = None,
    weights: np.ndarray | None = None,
    channel: Channel = IDEAL,
) -> SimulationResult:
    """Simulate the fleet under the formation protocol.

    Parameters
    ----------
    topology : Topology
        Receiver-row convention: W[i, j] > 0 means agent i hears agent j.
    formation : Formation or sequence of Formation
        One shared by every run, or one per run of a batch (same breakpoints).
    K1, K2 : arrays (2,) or (batch, 2)
        Shared gains, or each run's.
    initial_position, initial_velocity : arrays (..., agent, axis)
        theta(0); a leading batch axis is a batch of runs.
    duration, dt, output_dt : float
        Seconds; output_dt a whole multiple of dt.
    integrator : {"rk4", "adaptive"} or an integrator value
        Fixed-step RK4 landing on breakpoints (:class:`~shoal.sim.rk4.RK4`), or DOP853
        (:class:`~shoal.sim.adaptive.Adaptive`, rtol = atol = 1e-12 by default) restarted
        at each breakpoint; a name is looked up in :data:`shoal.sim.integrators.INTEGRATORS`.
    vehicle : Vehicle or sequence of Vehicle, optional
        The double integrator by default; one model shared by every run, or one model of one
        kind per run of a batch (an AUV each with its own hull, loop, limits and current).
    weights : array (batch, edge), optional
        Each run's w_ij, in the order of ``topology.edges``; the topology's own by default.
    channel : channel value, optional
        What each receiver holds of each sender (:mod:`shoal.channels.base`); the ideal
        channel by default.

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
        if not isinstance(topology, Topology):
            raise ScenarioError(
                "topology", f"expected a shoal Topology, got {type(topology).__name__}"
            )
        for name, value, contract in (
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
        vehicle = IDEAL_VEHICLE if vehicle is None else stack_runs(vehicle)
        if not isinstance(vehicle, Vehicle):
            raise ScenarioError(
                "vehicle",
                f"expected a shoal Vehicle (a subclass of shoal.vehicles.base.Vehicle), "
                f"got {type(vehicle).__name__}",
            )
        formation = as_formation(formation)
        n_agents = topology.n_agents
        initial_position = checked_states("initial_position", initial_position, n_agents)
        initial_velocity = checked_states("initial_velocity", initial_velocity, n_agents)
        try:
            shape = np.broadcast_shapes(initial_position.shape, initial_velocity.shape)
        except ValueError:
            raise ScenarioError(
                "initial_velocity",
                f"shape {initial_velocity.shape} does not match initial_position's "
                f"{initial_position.shape}",
            ) from None
        if formation.n_agents != n_agents or formation.dimension != shape[-1]:
            raise ScenarioError(
                "formation",
                f"is for {formation.n_agents} agents and {formation.dimension} axes; the states "
                f"have {n_agents} agents and {shape[-1]} axes",
            )
        check_agent_steps(n_agents, duration, dt, "duration")
        edges = EdgeList.from_topology(topology)
        runs = _batch_size(initial_position, initial_velocity)
        if vehicle.runs not in (1, runs):
            raise ScenarioError(
                "vehicle", f"{vehicle.runs} vehicle models for a batch of {runs} runs"
            )
        K1, K2 = _per_run_rows("K1", K1, 2, runs), _per_run_rows("K2", K2, 2, runs)
        if weights is not None:
            # the loops index weights by (run, edge): a shared (edges,) row is (1, edges)
            weights = np.atleast_2d(
                _per_run_rows("weights", weights, edges.senders.size, runs, low=0.0)
            )
        loop = ClosedLoop(vehicle, edges, K1, K2, weights, channel)
        # the channel may add step times of its own (slots, arrivals) to the breakpoints
        knots = np.union1d(formation.breakpoints(0.0, duration), channel.knots(duration))
        grid: StepGrid = step_grid(duration, dt, output_dt, knots)
        initial = vehicle.initial_state(initial_position, initial_velocity)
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
        control = loop.command(trajectory.states, m, trajectory.times, trajectory.channel_history)
        extra = vehicle.extra_outputs(trajectory.times, trajectory.states, control)
        # information age, packets, live links
        extra.update(channel.outputs(trajectory.channel_history, trajectory.times, position))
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
        )


def _batch_size(position: np.ndarray, velocity: np.ndarray) -> int:
    """Runs in the batch: the product of the leading axes before (agent, axis)."""
    shape = np.broadcast_shapes(np.shape(position), np.shape(velocity))
    return int(np.prod(shape[:-2], dtype=np.int64))


def _per_run_rows(
    name: str, value: np.ndarray, width: int, runs: int, low: float | None = None
) -> np.ndarray:
    """A shared (width,) value, or (runs, width) rows, finite and at most MAX_GAIN."""
    arr = _numbers(name, value)
    if arr.shape not in ((width,), (runs, width), (1, width)):
        raise ScenarioError(
            name, f"has shape {arr.shape}; expected ({width},) or ({runs}, {width})"
        )
    if not np.all(np.isfinite(arr)) or (arr.size and np.abs(arr).max() > MAX_GAIN):
        raise ScenarioError(name, f"expected finite values of magnitude at most {MAX_GAIN:g}")
    if low is not None and arr.size and arr.min() < low:
        raise ScenarioError(name, f"expected values >= {low:g}, got {arr.min():g}")
    return arr if arr.ndim == 1 else np.ascontiguousarray(arr)


def _numbers(name: str, value: object) -> np.ndarray:
    """``value`` as a float array; None, strings and ragged lists are a ScenarioError."""
    if value is None or isinstance(value, str | bytes):
        raise ScenarioError(name, f"expected an array of numbers, got {value!r}")
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ScenarioError(name, f"expected an array of numbers ({exc})") from None


def checked_states(name: str, value: object, n_agents: int) -> np.ndarray:
    """Initial positions or velocities (..., agent, axis): finite, at most MAX_STATE.

    Parameters
    ----------
    name : str
        The argument's name, for errors.
    value : array_like
        The states.
    n_agents : int
        Agents of the topology.

    Raises
    ------
    ScenarioError
        Naming ``name``.
    """
    arr = _numbers(name, value)
    if arr.ndim < 2 or arr.shape[-2] != n_agents or not 1 <= arr.shape[-1] <= 3:
        raise ScenarioError(
            name, f"has shape {arr.shape}; expected (..., {n_agents} agents, 1 to 3 axes)"
        )
    if arr.size == 0:
        raise ScenarioError(name, f"has shape {arr.shape}: an empty batch of runs")
    if not np.all(np.isfinite(arr)):
        raise ScenarioError(name, "expected finite numbers (NaN or infinity found)")
    if np.abs(arr).max() > MAX_STATE:
        raise ScenarioError(name, f"|value| must be at most {MAX_STATE:g}")
    return arr


def _time_first(values: np.ndarray, like: np.ndarray) -> np.ndarray:
    """Insert the batch axes of ``like`` (time, ..., agent, axis) after time in ``values``."""
    extra = like.ndim - values.ndim
    return values.reshape(values.shape[:1] + (1,) * extra + values.shape[1:])
