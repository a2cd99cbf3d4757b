"""The step grid and the trajectory: what every integrator takes and returns.

Also the divergence rule applied at output times (:data:`shoal.limits.DIVERGENCE_BOUND`):
a run whose state passes it turns to NaN from there and gets its time in ``diverged_time``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from shoal.limits import DIVERGENCE_BOUND, divergence_reason
from shoal.vehicles.base import State

#: A closed loop as a plain function: (t, state, (m_x, m_v, m_a)) -> (d/dt state, command).
LoopFunction = Callable[
    [float, State, tuple[np.ndarray, np.ndarray, np.ndarray]], tuple[State, np.ndarray]
]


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
    """Build the RK4 step boundaries: k dt (a shorter last step if needed) plus breakpoints.

    The outputs are every ``output_dt`` from 0, and the duration itself when it is not one
    of them (a duration that is no multiple of dt or output_dt ends exactly there).

    Parameters
    ----------
    duration : float
        Simulated time (s).
    dt : float
        The step (s).
    output_dt : float
        Spacing of saved samples (s).
    breakpoints : numpy.ndarray
        Times where the formation's acceleration may jump (s).
    """
    n_base = int(np.ceil(duration / dt - 1e-9))
    base = np.arange(n_base + 1) * dt
    base[-1] = duration
    stride = round(output_dt / dt)
    outputs = base[::stride]
    if outputs[-1] < duration:  # the run ends at the duration, saved there too
        outputs = np.append(outputs, duration)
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
    channel_history : object or None
        The channel's record of the past (a delay's history), for the commands at the
        output times; None for channels that keep none.
    """

    times: np.ndarray
    states: tuple[np.ndarray, ...]
    partial: bool = False
    reason: str = ""
    diverged_time: np.ndarray | None = None
    channel_history: Any = None


def runs_out_of_bounds(state: State) -> np.ndarray:
    """Per run (the batch shape): some value is non-finite or above :data:`DIVERGENCE_BOUND`.

    Parameters
    ----------
    state : State
        A (batched) state tuple.
    """
    bad = np.zeros(np.broadcast_shapes(*(part.shape[:-2] for part in state)), dtype=bool)
    for part in state:
        inside = np.abs(part) <= DIVERGENCE_BOUND  # NaN is not inside
        bad |= ~inside.all(axis=(-2, -1))
    return bad


def diverged(state: State) -> bool:
    """Whether any run of ``state`` is non-finite or beyond the divergence bound.

    Parameters
    ----------
    state : State
        A (batched) state tuple.
    """
    return bool(runs_out_of_bounds(state).any())


def freeze_diverged(state: State, when: float, diverged_time: np.ndarray) -> tuple[State, bool]:
    """Check each live run of a batch at an output time; (state, every run has diverged).

    A live run whose state is non-finite or above :data:`DIVERGENCE_BOUND` gets ``when`` in
    ``diverged_time`` and its state turns to NaN, as in the compiled loops' ``save_output``.

    Parameters
    ----------
    state : State
        A batched state tuple.
    when : float
        The output time (s).
    diverged_time : numpy.ndarray
        Per run: NaN while live; set here for runs that diverge now.
    """
    bad = runs_out_of_bounds(state)
    fresh = bad & np.isnan(diverged_time)
    if not fresh.any():
        return state, False
    diverged_time[fresh] = when
    if not np.isnan(diverged_time).any():
        return state, True
    return tuple(np.where(bad[..., None, None], np.nan, part) for part in state), False


def axpy(y: State, h: float, k: State) -> State:
    """The state y + h k, part by part.

    Parameters
    ----------
    y : State
        The state.
    h : float
        The scale (a step fraction).
    k : State
        The slope.
    """
    return tuple(a + h * b for a, b in zip(y, k, strict=True))


def stack(saved: list[State]) -> tuple[np.ndarray, ...]:
    """Saved states stacked on a leading time axis, part by part.

    Parameters
    ----------
    saved : list of State
        The states saved at output times.
    """
    return tuple(np.stack(parts) for parts in zip(*saved, strict=True))


def stop(grid: StepGrid, saved: list[State], when: float, why: str = "") -> Trajectory:
    """A partial trajectory of the states saved so far, stopped at ``when``.

    Parameters
    ----------
    grid : StepGrid
        The run's grid.
    saved : list of State
        The states saved so far.
    when : float
        When the run stopped (s).
    why : str
        The reason, for the trajectory's message.
    """
    return stop_stacked(grid, stack(saved), len(saved), when, why)


def stop_stacked(
    grid: StepGrid, states: State, count: int, when: float, why: str = ""
) -> Trajectory:
    """A partial trajectory of ``count`` stacked states; the reason names ``why`` if given.

    Parameters
    ----------
    grid : StepGrid
        The run's grid.
    states : State
        Stacked saved states (time first).
    count : int
        How many of them are valid.
    when : float
        When the run stopped (s).
    why : str
        The reason, for the trajectory's message.
    """
    reason = divergence_reason(when)
    if why:
        reason = f"solver stopped at t = {when:.6g} s: {why}"
    return Trajectory(grid.output_times[:count], states, True, reason)


def nearest_knots(knots: np.ndarray, times: np.ndarray) -> list[int]:
    """Indices of the step-grid knots nearest the given times (a channel's, events'), > 0.

    Parameters
    ----------
    knots : numpy.ndarray
        The step grid's knots.
    times : numpy.ndarray
        The times looked for.

    Notes
    -----
    :func:`~shoal.sim.trajectory.step_grid` merges a time within 1e-9 of a step
    into its grid time; the nearest knot is that time.
    """
    if times.size == 0 or knots.size < 2:
        return []
    index = np.clip(np.searchsorted(knots, times), 1, knots.size - 1)
    closer = np.abs(knots[index - 1] - times) < np.abs(knots[index] - times)
    index = np.where(closer, index - 1, index)
    return sorted({int(i) for i in index if i > 0})
