"""Integrators: fixed-step RK4 landing on breakpoints (default) and adaptive DOP853.

Both integrate a closed loop ``f(t, state, m) -> (d state / dt, command)`` where ``m`` is the
formation (m_x, m_v, m_v') at t evaluated with the current smooth piece's switch values
(MATH.md §6): every step or solver piece lies inside one piece, and ``reference`` is that
piece's midpoint, so a right-continuous sign never leaks the next piece's value into the
last stage of a step that ends on a breakpoint.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass

import numba
import numpy as np
from scipy.integrate import solve_ivp

from shoal.errors import raise_if_terminated
from shoal.formation import Formation
from shoal.formation.batch import members, separable_form, stage_table_size, stage_values
from shoal.limits import DIVERGENCE_BOUND, divergence_reason
from shoal.sim.channel import ChannelFastPath
from shoal.sim.closed_loop import ClosedLoop as FleetLoop
from shoal.sim.compiled_rk4 import (
    FormationTables,
    Outputs,
    ProtocolArrays,
    VehicleArrays,
    compiled_loop,
)
from shoal.vehicles.base import FastPath, State

ClosedLoop = Callable[
    [float, State, tuple[np.ndarray, np.ndarray, np.ndarray]], tuple[State, np.ndarray]
]

#: RK4 steps whose formation values are evaluated in one vectorised call.
RK4_BLOCK = 256
#: Floats of tabulated formation values per block of the fused path (about 32 MB).
TABLE_BUDGET = 4_000_000


@dataclass(frozen=True)
class StepGrid:
    """The RK4 steps: the dt grid with the formation's breakpoints inserted.

    Attributes
    ----------
    knots : numpy.ndarray
        Step boundaries, from 0 to the duration.
    output_times : numpy.ndarray
        Multiples of output_dt (all on the dt grid).
    output_knot : numpy.ndarray
        Index into ``knots`` of each output time.
    """

    knots: np.ndarray
    output_times: np.ndarray
    output_knot: np.ndarray


def step_grid(duration: float, dt: float, output_dt: float, breakpoints: np.ndarray) -> StepGrid:
    """Build the RK4 step boundaries: k dt (a shorter last step if needed) plus breakpoints."""
    n_base = int(np.ceil(duration / dt - 1e-9))
    base = np.arange(n_base + 1) * dt
    base[-1] = duration
    stride = round(output_dt / dt)
    outputs = base[::stride]
    bp = np.asarray(breakpoints, dtype=float)
    if bp.size:
        # a breakpoint within 1e-9 dt of a grid time is that grid time
        nearest = np.abs(base[np.clip(np.searchsorted(base, bp), 0, n_base)] - bp)
        before = np.abs(base[np.clip(np.searchsorted(base, bp) - 1, 0, n_base)] - bp)
        bp = bp[np.minimum(nearest, before) > 1e-9 * dt]
    knots = np.union1d(base, bp)
    return StepGrid(knots, outputs, np.searchsorted(knots, outputs))


@dataclass
class Trajectory:
    """States at the output times, and how the run ended.

    Attributes
    ----------
    times : numpy.ndarray
        Output times reached.
    states : tuple of numpy.ndarray
        Each state component at the output times, shaped (time, ...).
    partial : bool
        True when the run stopped early (divergence).
    reason : str
        Why it stopped early ("" when complete).
    diverged_time : numpy.ndarray or None
        Per run of a batch (batch shape), the output time at which its state diverged, NaN
        for runs that did not; a diverged run's later states are NaN, and the batch stops
        (``partial``) only when every run has diverged. None when the integrator stops the
        whole batch at the first divergence (the adaptive path).
    """

    times: np.ndarray
    states: tuple[np.ndarray, ...]
    partial: bool = False
    reason: str = ""
    diverged_time: np.ndarray | None = None


def _runs_out_of_bounds(state: State) -> np.ndarray:
    """Per run (the batch shape): some value is non-finite or above :data:`DIVERGENCE_BOUND`."""
    bad = np.zeros(np.broadcast_shapes(*(part.shape[:-2] for part in state)), dtype=bool)
    for part in state:
        inside = np.abs(part) <= DIVERGENCE_BOUND  # NaN is not inside
        bad |= ~inside.all(axis=(-2, -1))
    return bad


def _diverged(state: State) -> bool:
    return bool(_runs_out_of_bounds(state).any())


def _freeze_diverged(state: State, when: float, diverged_time: np.ndarray) -> tuple[State, bool]:
    """Check each live run of a batch at an output time; (state, every run has diverged).

    A live run whose state is non-finite or above :data:`DIVERGENCE_BOUND` gets ``when`` in
    ``diverged_time`` and its state turns to NaN, as in the compiled loops' ``save_output``.
    """
    bad = _runs_out_of_bounds(state)
    fresh = bad & np.isnan(diverged_time)
    if not fresh.any():
        return state, False
    diverged_time[fresh] = when
    if not np.isnan(diverged_time).any():
        return state, True
    return tuple(np.where(bad[..., None, None], np.nan, part) for part in state), False


def _axpy(y: State, h: float, k: State) -> State:
    return tuple(a + h * b for a, b in zip(y, k, strict=True))


def rk4(
    closed_loop: ClosedLoop, formation: Formation, initial: State, grid: StepGrid
) -> Trajectory:
    """Classical fourth-order Runge-Kutta over ``grid`` (steps land on breakpoints).

    Each step [a, b] evaluates the formation at a, (a + b)/2 and b with the switch values
    of the step's midpoint, so fourth order holds across breakpoints. A fleet whose vehicle
    and channel declare compiled twins takes the compiled loop
    (:mod:`shoal.sim.compiled_rk4`), the same arithmetic in the same order; any other model
    steps here in numpy.
    """
    fast = _fast_paths(closed_loop, initial)
    if fast is not None:
        return _rk4_compiled(closed_loop, formation, initial, grid, *fast)
    knots = grid.knots
    starts, ends = knots[:-1], knots[1:]
    is_output = np.zeros(knots.size, dtype=bool)
    is_output[grid.output_knot] = True
    saved: list[State] = [initial] if is_output[0] else []
    y = initial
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
            d1, _ = closed_loop(float(a[k]), y, m_a)
            d2, _ = closed_loop(float(mid[k]), _axpy(y, 0.5 * h, d1), m_mid)
            d3, _ = closed_loop(float(mid[k]), _axpy(y, 0.5 * h, d2), m_mid)
            d4, _ = closed_loop(float(b[k]), _axpy(y, h, d3), m_b)
            y = tuple(
                yi + (h / 6.0) * (p + 2.0 * q + 2.0 * r + s)
                for yi, p, q, r, s in zip(y, d1, d2, d3, d4, strict=True)
            )
            if is_output[lo + k + 1]:
                y, stopped = _freeze_diverged(y, float(b[k]), diverged_time)
                if stopped:
                    trajectory = _stop(grid, saved, float(b[k]))
                    trajectory.diverged_time = diverged_time
                    return trajectory
                saved.append(y)
    return Trajectory(grid.output_times, _stack(saved), diverged_time=diverged_time)


def _fast_paths(loop: ClosedLoop, initial: State) -> tuple[FastPath, ChannelFastPath] | None:
    """The vehicle's and the channel's compiled twins, or None when either has none."""
    if not isinstance(loop, FleetLoop):  # a plain callable closed loop
        return None
    vehicle_fast = getattr(loop.vehicle, "fast_path", None)
    channel_fast = getattr(loop.channel, "fast_path", None)
    if vehicle_fast is None or channel_fast is None:
        return None
    n_axes = loop.vehicle.outer_state(initial)[0].shape[-1]
    vehicle, channel = vehicle_fast(n_axes), channel_fast()
    if vehicle is None or channel is None:
        return None
    return vehicle, channel


def _rk4_compiled(
    loop: FleetLoop,
    formation: Formation,
    initial: State,
    grid: StepGrid,
    vehicle: FastPath,
    channel: ChannelFastPath,
) -> Trajectory:
    """RK4 of a fleet in compiled blocks of steps: the vehicle's packed state (B, N, W)."""
    packed = vehicle.pack(initial)
    shape = packed.shape
    n_agents, width = shape[-2:]
    state = np.array(packed.reshape(-1, n_agents, width), dtype=float)
    knots = grid.knots
    steps = np.diff(knots)
    is_output = np.zeros(knots.size, dtype=bool)
    is_output[grid.output_knot] = True
    out = np.empty((int(is_output.sum()), *state.shape))
    saved = 0
    if is_output[0]:
        out[0] = state
        saved = 1
    edges = loop.edges
    weights = edges.weights[None, :] if loop.weights is None else loop.weights
    protocol = ProtocolArrays(
        edges.indptr,
        edges.senders,
        np.ascontiguousarray(weights, dtype=float),
        np.ascontiguousarray(np.asarray(loop.K1, float).reshape(-1, 2)),
        np.ascontiguousarray(np.asarray(loop.K2, float).reshape(-1, 2)),
    )
    diverged_time = np.full(state.shape[0], np.nan)
    parallel = numba.get_num_threads() > 1 and n_agents * width >= vehicle.parallel_min_values
    serial_loop, parallel_loop = compiled_loop(
        vehicle.kind, vehicle.view, vehicle.rates, vehicle.aux_width, channel.kind, channel.heard
    )
    block_loop = parallel_loop if parallel else serial_loop
    separable = all(separable_form(f) is not None for f in members(formation))
    block = (
        RK4_BLOCK
        if separable
        else max(1, min(RK4_BLOCK, TABLE_BUDGET // stage_table_size(formation)))
    )
    for lo in range(0, steps.size, block):
        raise_if_terminated()  # in case a SIGTERM's exception was swallowed by a callback
        hi = min(lo + block, steps.size)
        a, b = knots[lo:hi], knots[lo + 1 : hi + 1]
        values = stage_values(formation, a, 0.5 * (a + b), b)
        count, stopped = block_loop(
            state,
            steps[lo:hi],
            is_output[lo + 1 : hi + 1],
            FormationTables(values.table, values.coefficients, values.basis, values.tabular),
            protocol,
            VehicleArrays(
                vehicle.parameters,
                np.ascontiguousarray(vehicle.forcing(np.stack([a, 0.5 * (a + b), b], axis=1))),
            ),
            channel.state,
            Outputs(out[saved:], b, diverged_time),
        )
        saved += count
        if stopped:
            states = vehicle.unpack(out[:saved].reshape((saved, *shape)))
            trajectory = _stop_stacked(grid, states, saved, float(np.nanmax(diverged_time)))
            trajectory.diverged_time = diverged_time.reshape(shape[:-2])
            return trajectory
    return Trajectory(
        grid.output_times,
        vehicle.unpack(out.reshape((out.shape[0], *shape))),
        diverged_time=diverged_time.reshape(shape[:-2]),
    )


def adaptive(
    closed_loop: ClosedLoop,
    formation: Formation,
    initial: State,
    grid: StepGrid,
    rtol: float = 1e-12,
    atol: float = 1e-12,
) -> Trajectory:
    """Scipy's DOP853 at tight tolerances, restarted at every breakpoint (the cross-check)."""
    shapes = [part.shape for part in initial]
    sizes = [part.size for part in initial]
    split = np.cumsum(sizes)[:-1]

    def unpack(flat: np.ndarray) -> State:
        return tuple(p.reshape(s) for p, s in zip(np.split(flat, split), shapes, strict=True))

    t_end = float(grid.output_times[-1])
    bps = formation.breakpoints(0.0, t_end)
    edges = np.concatenate([[0.0], bps, [t_end]])
    y = np.concatenate([part.ravel() for part in initial])
    saved: list[State] = [initial]
    outputs = grid.output_times
    for a, b in itertools.pairwise(edges):
        reference = 0.5 * (a + b)

        def fun(t: float, flat: np.ndarray, reference: float = reference) -> np.ndarray:
            f = formation.evaluate(t, reference)
            d, _ = closed_loop(t, unpack(flat), (f.position, f.velocity, f.acceleration))
            return np.concatenate([part.ravel() for part in d])

        wanted = outputs[(outputs > a) & (outputs <= b)]
        t_eval = np.union1d(wanted, [b])
        sol = solve_ivp(fun, (a, b), y, method="DOP853", rtol=rtol, atol=atol, t_eval=t_eval)
        good = sol.y.shape[1]
        for j in range(good):
            if sol.t[j] in wanted:
                state = unpack(sol.y[:, j])
                if _diverged(state):
                    return _stop(grid, saved, float(sol.t[j]))
                saved.append(state)
        if sol.status != 0 or good < t_eval.size:
            return _stop(grid, saved, float(sol.t[-1] if good else a), sol.message)
        y = sol.y[:, -1]
    return Trajectory(grid.output_times, _stack(saved))


def _stack(saved: list[State]) -> tuple[np.ndarray, ...]:
    return tuple(np.stack(parts) for parts in zip(*saved, strict=True))


def _stop(grid: StepGrid, saved: list[State], when: float, why: str = "") -> Trajectory:
    return _stop_stacked(grid, _stack(saved), len(saved), when, why)


def _stop_stacked(
    grid: StepGrid, states: State, count: int, when: float, why: str = ""
) -> Trajectory:
    reason = divergence_reason(when)
    if why:
        reason = f"solver stopped at t = {when:.6g} s: {why}"
    return Trajectory(grid.output_times[:count], states, True, reason)


INTEGRATORS = {"rk4": rk4, "adaptive": adaptive}
