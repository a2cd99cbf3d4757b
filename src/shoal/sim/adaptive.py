"""Adaptive integration: scipy's DOP853 at tight tolerances, restarted at every breakpoint.

The cross-check of the fixed-step RK4: error control keeps it accurate (and stable) at any
step the solver chooses, at the cost of speed.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from shoal.errors import ScenarioError
from shoal.formation import Formation
from shoal.sim.closed_loop import ClosedLoop
from shoal.sim.integrator import Integrator
from shoal.sim.trajectory import LoopFunction, StepGrid, Trajectory, diverged, stack, stop
from shoal.vehicles.base import State


@dataclass(frozen=True)
class Adaptive(Integrator):
    """DOP853 with relative and absolute tolerances ``rtol``, ``atol``.

    Parameters
    ----------
    rtol, atol : float
        The solver's tolerances (1e-12 by default).
    """

    rtol: float = 1e-12
    atol: float = 1e-12
    #: The registry name.
    name = "adaptive"

    def integrate(
        self,
        closed_loop: LoopFunction | ClosedLoop,
        formation: Formation,
        initial: State,
        grid: StepGrid,
    ) -> Trajectory:
        """Integrate over ``grid``'s output times (see :func:`adaptive`).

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
        return adaptive(closed_loop, formation, initial, grid, self.rtol, self.atol)

    def stability_warning(self, fastest_rate: float) -> str | None:
        """None: the step size control keeps every mode stable.

        Parameters
        ----------
        fastest_rate : float
            The largest |s| of the closed loop's modes (1/s).
        """
        return None


def adaptive(
    closed_loop: LoopFunction | ClosedLoop,
    formation: Formation,
    initial: State,
    grid: StepGrid,
    rtol: float = 1e-12,
    atol: float = 1e-12,
) -> Trajectory:
    """Scipy's DOP853 at tight tolerances, restarted at every breakpoint (the cross-check).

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
    rtol, atol : float
        DOP853's relative and absolute tolerances.
    """
    from scipy.integrate import solve_ivp  # 0.2 s to import: only when it is used

    channel = closed_loop.channel
    if not channel.memoryless():
        raise ScenarioError(
            "integrator",
            f"the adaptive integrator cannot follow a channel with a past "
            f"({closed_loop.channel.describe()}); use rk4",
        )

    shapes = [part.shape for part in initial]
    sizes = [part.size for part in initial]
    split = np.cumsum(sizes)[:-1]

    def unpack(flat: np.ndarray) -> State:
        return tuple(p.reshape(s) for p, s in zip(np.split(flat, split), shapes, strict=True))

    t_end = float(grid.output_times[-1])
    bps = formation.breakpoints(0.0, t_end)
    if isinstance(closed_loop, ClosedLoop) and closed_loop.schedule is not None:
        bps = np.union1d(bps, closed_loop.schedule.times)  # restarted where the graph changes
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
                if diverged(state):
                    return stop(grid, saved, float(sol.t[j]))
                saved.append(state)
        if sol.status != 0 or good < t_eval.size:
            return stop(grid, saved, float(sol.t[-1] if good else a), sol.message)
        y = sol.y[:, -1]
        if isinstance(closed_loop, ClosedLoop):
            closed_loop.at_knot(float(b), unpack(y))
    return Trajectory(grid.output_times, stack(saved))
