"""Classical fourth-order Runge-Kutta landing on the formation's breakpoints (the default).

Each step [a, b] evaluates the formation at a, (a + b)/2 and b with the switch values of
the step's midpoint (the current smooth piece), so fourth order holds across breakpoints
and a right-continuous sign never leaks the next piece's value into the last stage of a
step that ends on a breakpoint. A fleet whose vehicle and channel declare compiled twins
advances in the compiled loop of :mod:`shoal.sim.compiled_rk4`; any other closed loop steps
here in numpy, the same arithmetic in the same order.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np

from shoal.channels.base import ChannelFastPath
from shoal.errors import raise_if_terminated
from shoal.formation import Formation
from shoal.formation.batch import members, separable_form
from shoal.sim.closed_loop import ClosedLoop
from shoal.sim.compiled_rk4 import compiled_loop
from shoal.sim.integrator import Integrator
from shoal.sim.loop_arrays import FormationTables, Outputs, ProtocolArrays, VehicleArrays
from shoal.sim.loop_choice import LoopChoice
from shoal.sim.safety_packets import compiled_safety
from shoal.sim.stage_tables import StageValues, stage_table_size, stage_values
from shoal.sim.trajectory import (
    LoopFunction,
    StepGrid,
    Trajectory,
    axpy,
    freeze_diverged,
    nearest_knots,
    stack,
    stop,
    stop_stacked,
)
from shoal.vehicles.base import FastPath, State

#: RK4 steps whose formation values are evaluated in one vectorised call.
RK4_BLOCK = 256
#: Floats of tabulated formation values per block of the fused path (about 32 MB).
TABLE_BUDGET = 4_000_000


#: |s dt| beyond which classical RK4 is unstable for a mode s near the negative real axis
#: (the real extent of its stability region is 2.785; 2.5 leaves a margin for complex s).
STABILITY_RADIUS = 2.5
#: |s dt| beyond which RK4 is stable but coarse: its error per step grows like
#: (|s| dt)^5 / 120, so at 0.2 it is 3e-6 of the state per step, and the fastest mode's
#: decay is resolved (at dt = 1 s one paper run ended at a final error of 0.007 instead of
#: 5e-11: the error floor of the integration, not of the formation).
ACCURACY_RADIUS = 0.2


@dataclass(frozen=True)
class RK4(Integrator):
    """Fixed-step classical RK4 of step ``dt`` (s), landing on breakpoints.

    Parameters
    ----------
    dt : float
        The step; steps are shortened to land on the formation's breakpoints.
    """

    dt: float
    #: The registry name.
    name = "rk4"

    def integrate(
        self,
        closed_loop: LoopFunction | ClosedLoop,
        formation: Formation,
        initial: State,
        grid: StepGrid,
    ) -> Trajectory:
        """Integrate over ``grid`` (see :func:`rk4`).

        Parameters
        ----------
        closed_loop : LoopFunction or ClosedLoop
            The fleet, its protocol and its channel.
        formation : Formation
            The formation (or a batch, one per run).
        initial : State
            theta(0), the vehicle's state tuple.
        grid : StepGrid
            Step boundaries and output times (:func:`shoal.sim.trajectory.step_grid`).
        """
        return rk4(closed_loop, formation, initial, grid)

    @property
    def fixed_step(self) -> float:
        """The step ``dt`` (s)."""
        return self.dt

    def stability_warning(self, fastest_rate: float) -> str | None:
        """A warning with the dt to use, or None when dt resolves the mode |s| (1/s).

        RK4 is stable for a mode s when |s| dt is inside its region: below
        :data:`STABILITY_RADIUS` for every direction of s that a closed loop has; it is
        accurate below :data:`ACCURACY_RADIUS`. Between the two the warning says the result
        is coarse; beyond, that it is unstable (a divergence there is numerical).

        Parameters
        ----------
        fastest_rate : float
            The largest |s| of the closed loop's modes (1/s).
        """
        if fastest_rate * self.dt <= ACCURACY_RADIUS:
            return None
        if fastest_rate * self.dt <= STABILITY_RADIUS:
            return (
                f"rk4 at dt = {self.dt:g} s is coarse for the fastest closed-loop mode "
                f"(|s| = {fastest_rate:.4g} 1/s, |s| dt = {fastest_rate * self.dt:.2g}): the "
                f"result carries integration error; use dt below "
                f"{ACCURACY_RADIUS / fastest_rate:.3g} s"
            )
        return (
            f"rk4 at dt = {self.dt:g} s is unstable for the fastest closed-loop mode "
            f"(|s| = {fastest_rate:.4g} 1/s): a divergence is numerical; use dt below "
            f"{ACCURACY_RADIUS / fastest_rate:.3g} s (stable below "
            f"{STABILITY_RADIUS / fastest_rate:.3g} s)"
        )


def rk4(
    closed_loop: LoopFunction | ClosedLoop, formation: Formation, initial: State, grid: StepGrid
) -> Trajectory:
    """Classical fourth-order Runge-Kutta over ``grid`` (steps land on breakpoints).

    Each step [a, b] evaluates the formation at a, (a + b)/2 and b with the switch values
    of the step's midpoint, so fourth order holds across breakpoints. A fleet whose vehicle
    and channel declare compiled twins takes the compiled loop
    (:mod:`shoal.sim.compiled_rk4`), the same arithmetic in the same order; any other model
    steps here in numpy.

    Parameters
    ----------
    closed_loop : LoopFunction or ClosedLoop
        The fleet, its protocol and its channel.
    formation : Formation
        The formation (or a batch, one per run).
    initial : State
        theta(0), the vehicle's state tuple.
    grid : StepGrid
        Step boundaries and output times (:func:`shoal.sim.trajectory.step_grid`).
    """
    fast = fast_paths(closed_loop, formation.dimension)
    if fast is not None:
        return _rk4_compiled(closed_loop, formation, initial, grid, *fast)
    knots = grid.knots
    starts, ends = knots[:-1], knots[1:]
    is_output = np.zeros(knots.size, dtype=bool)
    is_output[grid.output_knot] = True
    saved: list[State] = [initial] if is_output[0] else []
    y = initial
    history = None  # the channel's past, for channels that keep one (delays)
    diverged_time = np.full(np.broadcast_shapes(*(part.shape[:-2] for part in y)), np.nan)
    for lo in range(0, starts.size, RK4_BLOCK):
        raise_if_terminated()  # in case a SIGTERM's exception was swallowed by a callback
        a, b = starts[lo : lo + RK4_BLOCK], ends[lo : lo + RK4_BLOCK]
        mid = 0.5 * (a + b)
        k_count = a.size
        f = formation.evaluate(np.concatenate([a, mid, b]), np.concatenate([mid, mid, mid]))
        m_all = (f.position, f.velocity, f.acceleration)
        for k in range(k_count):
            h = float(b[k] - a[k])
            m_a = tuple(arr[k] for arr in m_all)
            m_mid = tuple(arr[k_count + k] for arr in m_all)
            m_b = tuple(arr[2 * k_count + k] for arr in m_all)
            if lo + k == 0:
                history = closed_loop.start_history(y, m_a)
            d1, _ = closed_loop(float(a[k]), y, m_a, history)
            d2, _ = closed_loop(float(mid[k]), axpy(y, 0.5 * h, d1), m_mid, history)
            d3, _ = closed_loop(float(mid[k]), axpy(y, 0.5 * h, d2), m_mid, history)
            d4, _ = closed_loop(float(b[k]), axpy(y, h, d3), m_b, history)
            y = tuple(
                yi + (h / 6.0) * (p + 2.0 * q + 2.0 * r + s)
                for yi, p, q, r, s in zip(y, d1, d2, d3, d4, strict=True)
            )
            if history is not None:
                closed_loop.record(history, float(b[k]), y, m_b)
            if isinstance(closed_loop, ClosedLoop):
                closed_loop.end_step()
                closed_loop.at_knot(float(b[k]), y)
            if is_output[lo + k + 1]:
                y, stopped = freeze_diverged(y, float(b[k]), diverged_time)
                if stopped:
                    trajectory = stop(grid, saved, float(b[k]))
                    trajectory.diverged_time = diverged_time
                    trajectory.channel_history = history
                    return trajectory
                saved.append(y)
    return Trajectory(
        grid.output_times, stack(saved), diverged_time=diverged_time, channel_history=history
    )


def fast_paths(loop: ClosedLoop, n_axes: int) -> tuple[FastPath, ChannelFastPath] | None:
    """The vehicle's and the channel's compiled twins, or None when either has none.

    Parameters
    ----------
    loop : ClosedLoop
        The fleet, its protocol and its channel.
    n_axes : int
        The formation's axes.
    """
    if not isinstance(loop, ClosedLoop) or loop.hold is not None:  # numpy: a callable, a hold
        return None
    vehicle, channel = loop.vehicle.fast_path(n_axes), loop.channel.fast_path()
    if vehicle is None or channel is None:
        return None
    return vehicle, channel


def _rk4_compiled(
    loop: ClosedLoop,
    formation: Formation,
    initial: State,
    grid: StepGrid,
    vehicle: FastPath,
    channel: ChannelFastPath,
) -> Trajectory:
    """RK4 of a fleet in compiled blocks of steps: the vehicle's packed state (B, N, W).

    A channel with memory starts its history here, in numpy, and hands the compiled loop
    views of it (:class:`~shoal.channels.base.ChannelFastPath`); a channel that ``stops``
    ends the blocks at its knots, where the history's numpy ``add`` takes the fleet. A
    graph that changes (:class:`~shoal.sim.edge_schedule.EdgeSchedule`) ends the blocks at
    its event times, where the weights the compiled loop reads are changed in place.
    """
    packed = vehicle.pack(initial)
    shape = packed.shape
    n_agents, width = shape[-2:]
    state = np.array(packed.reshape(-1, n_agents, width), dtype=float)
    knots = grid.knots
    steps = np.diff(knots)
    is_output, out, saved = _outputs(grid, state)
    edges = loop.edges
    protocol = _protocol_arrays(loop, channel.per_edge)
    history = None
    channel_state = channel.state
    if channel.bind is not None and steps.size:
        history = loop.start_history(initial, _formation_at(formation, knots, 0))
        channel_state = channel.bind(history, steps.size, edges)
    records, changes, stops = _block_ends(loop, channel, knots)
    diverged_time = np.full(state.shape[0], np.nan)
    choice = LoopChoice(
        numba.get_num_threads() > 1 and n_agents * width >= vehicle.parallel_min_values
    )
    serial_loop, parallel_loop = compiled_loop(
        vehicle.kind,
        vehicle.view,
        vehicle.rates,
        vehicle.aux_width,
        channel.kind,
        channel.heard,
        channel.holds_own,
        channel.record,
        loop.safety is not None,
    )
    counts = None if loop.safety_log is None else loop.safety_log.counts
    safety = compiled_safety(loop.safety, counts, loop.packets, *state.shape[:2])
    block = _block_steps(formation)
    lo = 0
    next_stop = 0
    while lo < steps.size:
        raise_if_terminated()  # in case a SIGTERM's exception was swallowed by a callback
        parallel, cap, probe = choice.next_block()
        hi = min(lo + (block if cap is None else min(cap, block)), steps.size)
        while next_stop < len(stops) and stops[next_stop] <= lo:
            next_stop += 1
        stopping = next_stop < len(stops) and stops[next_stop] <= hi
        if stopping:
            hi = stops[next_stop]
        a, b = knots[lo:hi], knots[lo + 1 : hi + 1]
        mid = 0.5 * (a + b)
        values = stage_values(formation, a, mid, b)
        stage_times = np.stack([a, mid, b], axis=1)
        started = time.perf_counter()
        count, stopped = (parallel_loop if parallel else serial_loop)(
            state,
            steps[lo:hi],
            stage_times,
            is_output[lo + 1 : hi + 1],
            FormationTables(values.table, values.coefficients, values.basis, values.tabular),
            protocol,
            VehicleArrays(vehicle.parameters, np.ascontiguousarray(vehicle.forcing(stage_times))),
            channel_state,
            Outputs(out[saved:], b, diverged_time),
            safety,
        )
        choice.finished(parallel, time.perf_counter() - started, hi - lo, probe)
        saved += count
        if stopped:
            states = vehicle.unpack(out[:saved].reshape((saved, *shape)))
            trajectory = stop_stacked(grid, states, saved, float(np.nanmax(diverged_time)))
            trajectory.diverged_time = diverged_time.reshape(shape[:-2])
            trajectory.channel_history = history
            return trajectory
        if stopping and hi in records:  # a packet at the block's end: the history's update
            _record(loop, history, vehicle, state.reshape(shape), values, float(knots[hi]))
        if stopping and hi in changes:  # the graph changes here, between two blocks
            loop.at_knot(float(knots[hi]), vehicle.unpack(state.reshape(shape)))
        lo = hi
    return Trajectory(
        grid.output_times,
        vehicle.unpack(out.reshape((out.shape[0], *shape))),
        diverged_time=diverged_time.reshape(shape[:-2]),
        channel_history=history,
    )


def _block_ends(
    loop: ClosedLoop, channel: ChannelFastPath, knots: np.ndarray
) -> tuple[list[int], list[int], list[int]]:
    """Knots a compiled block must end on: a channel's packets, the graph's changes, both."""
    records = nearest_knots(knots, loop.channel.knots(float(knots[-1]))) if channel.stops else []
    changes = [] if loop.schedule is None else nearest_knots(knots, loop.schedule.times)
    return records, changes, sorted(set(records) | set(changes))


def _outputs(grid: StepGrid, state: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Which knots are output times, the output array, and how many are saved (t = 0's)."""
    is_output = np.zeros(grid.knots.size, dtype=bool)
    is_output[grid.output_knot] = True
    out = np.empty((int(is_output.sum()), *state.shape))
    if not is_output[0]:
        return is_output, out, 0
    out[0] = state
    return is_output, out, 1


def _record(
    loop: ClosedLoop,
    history: Any,
    vehicle: FastPath,
    packed: np.ndarray,
    values: StageValues,
    t: float,
) -> None:
    """The channel history's numpy ``add`` at a block's end (a TDMA packet there)."""
    shape = packed.shape
    m = tuple(
        part[0] if part.shape[0] == 1 else part.reshape((*shape[:-2], *part.shape[1:]))
        for part in values.last_end()
    )
    loop.record(history, t, vehicle.unpack(packed), m)  # type: ignore[arg-type]


def _protocol_arrays(loop: ClosedLoop, per_edge: bool) -> ProtocolArrays:
    """The edge list, weights and gains as the compiled loop reads them (one row per run)."""
    edges = loop.edges
    weights = edges.weights[None, :] if loop.weights is None else loop.weights
    if loop.schedule is not None:  # the live array itself: changed in place between blocks
        assert weights is loop.schedule.live and weights.flags.c_contiguous
    return ProtocolArrays(
        edges.indptr,
        np.arange(edges.senders.size, dtype=np.int64) if per_edge else edges.senders,
        np.ascontiguousarray(weights, dtype=float),
        np.ascontiguousarray(np.asarray(loop.K1, float).reshape(-1, 2)),
        np.ascontiguousarray(np.asarray(loop.K2, float).reshape(-1, 2)),
    )


def _block_steps(formation: Formation) -> int:
    """Steps per compiled block: RK4_BLOCK, fewer for a tabulated formation.

    A formation without a separable form is tabulated at every stage time of the block, and
    the tables must fit TABLE_BUDGET.
    """
    if all(separable_form(f) is not None for f in members(formation)):
        return RK4_BLOCK
    return max(1, min(RK4_BLOCK, TABLE_BUDGET // stage_table_size(formation)))


def _formation_at(
    formation: Formation, knots: np.ndarray, index: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """m_x, m_v, m_v' at ``knots[index]`` as the numpy RK4 evaluates them.

    With the switch values of the step the knot begins (the run's start).
    """
    switch = 0.5 * (knots[index] + knots[index + 1])
    f = formation.evaluate(knots[index : index + 1], np.array([switch]))
    return f.position[0], f.velocity[0], f.acceleration[0]
