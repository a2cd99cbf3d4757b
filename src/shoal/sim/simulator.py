"""The simulator: vehicles driven by the formation protocol, integrated over [0, T].

Plain values in, plain values out: a topology, a formation, gains, initial states, a vehicle
model and step settings give a :class:`SimulationResult`. The protocol is computed over the
edge list from what each receiver holds of its senders (an ideal channel here), vectorised
over agents with the sparse incidence; no per-agent Python loop runs per step. A leading
batch axis on the initial states passes through.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from shoal.formation import Formation
from shoal.graph import Topology
from shoal.protocol import EdgeList, formation_control
from shoal.sim.integrators import INTEGRATORS, StepGrid, Trajectory, step_grid
from shoal.vehicles import DoubleIntegrator, VehicleModel
from shoal.vehicles.base import State


@dataclass(frozen=True, eq=False)
class ClosedLoop:
    """Vehicles plus protocol: ``(t, state, m) -> (d state / dt, commanded acceleration)``."""

    vehicle: VehicleModel
    edges: EdgeList
    K1: np.ndarray
    K2: np.ndarray

    def command(self, state: State, m: tuple[np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:
        """The protocol's u for every agent (paper Eq. 14) over an ideal channel."""
        position, velocity = self.vehicle.outer_state(state)
        ex = position - m[0]
        ev = velocity - m[1]
        held_x, held_v = self.edges.held(ex), self.edges.held(ev)
        return formation_control(ex, ev, held_x, held_v, self.edges, self.K1, self.K2, m[2])

    def __call__(
        self, t: float, state: State, m: tuple[np.ndarray, np.ndarray, np.ndarray]
    ) -> tuple[State, np.ndarray]:
        """Return the state derivative and the command u at time t, given formation values m."""
        u = self.command(state, m)
        return self.vehicle.derivative(t, state, u), u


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


def run(
    topology: Topology,
    formation: Formation,
    K1: np.ndarray,
    K2: np.ndarray,
    initial_position: np.ndarray,
    initial_velocity: np.ndarray,
    duration: float,
    dt: float,
    output_dt: float,
    integrator: str = "rk4",
    vehicle: VehicleModel | None = None,
) -> SimulationResult:
    """Simulate the fleet under the formation protocol.

    Parameters
    ----------
    topology : Topology
        Receiver-row convention: W[i, j] > 0 means agent i hears agent j.
    formation : Formation
    K1, K2 : arrays (2,)
    initial_position, initial_velocity : arrays (..., agent, axis)
        theta(0); leading batch axes allowed.
    duration, dt, output_dt : float
        Seconds; output_dt a whole multiple of dt.
    integrator : {"rk4", "adaptive"}
        Fixed-step RK4 landing on breakpoints, or DOP853 (rtol = atol = 1e-12) restarted
        at each breakpoint.
    vehicle : VehicleModel, optional
        The double integrator by default.

    Returns
    -------
    SimulationResult
        Partial (``partial`` True, with a reason) when the state diverged.
    """
    if integrator not in INTEGRATORS:
        raise ValueError(f"unknown integrator {integrator!r} (known: {', '.join(INTEGRATORS)})")
    vehicle = vehicle or DoubleIntegrator()
    loop = ClosedLoop(
        vehicle, EdgeList.from_topology(topology), np.asarray(K1, float), np.asarray(K2, float)
    )
    grid: StepGrid = step_grid(duration, dt, output_dt, formation.breakpoints(0.0, duration))
    initial = vehicle.initial_state(initial_position, initial_velocity)
    trajectory: Trajectory = INTEGRATORS[integrator](loop, formation, initial, grid)
    position, velocity = vehicle.outer_state(trajectory.states)
    f = formation.evaluate(trajectory.times)
    m = (
        _time_first(f.position, position),
        _time_first(f.velocity, position),
        _time_first(f.acceleration, position),
    )
    control = loop.command(trajectory.states, m)
    extra_outputs = getattr(vehicle, "extra_outputs", None)
    extra = extra_outputs(trajectory.times, trajectory.states, control) if extra_outputs else {}
    return SimulationResult(
        times=trajectory.times,
        position=position,
        velocity=velocity,
        control=control,
        states=trajectory.states,
        partial=trajectory.partial,
        reason=trajectory.reason,
        integrator=integrator,
        dt=dt,
        output_dt=output_dt,
        duration=duration,
        extra=extra,
    )


def _time_first(values: np.ndarray, like: np.ndarray) -> np.ndarray:
    """Insert the batch axes of ``like`` (time, ..., agent, axis) after time in ``values``."""
    extra = like.ndim - values.ndim
    return values.reshape(values.shape[:1] + (1,) * extra + values.shape[1:])
