"""A double integrator whose actuators lag (a thruster's response).

The commanded acceleration arrives through a first-order lag of time constant tau:

    x' = v,   v' = a,   tau a' = u - a

per axis, with a(0) = 0 (the actuators at rest). As tau -> 0 the fleet tends to the ideal
double-integrator fleet of the paper, the difference shrinking like tau; for a larger tau
the certificate of Theorems 1 and 2, which assumes a' = u at once, may not hold.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit, prange
from pydantic import BaseModel, Field

from shoal.errors import ArgumentError
from shoal.options import STRICT, validated
from shoal.vehicles.base import (
    BuildContext,
    FastPath,
    State,
    Vehicle,
    no_forcing,
    pack_parts,
    refuse_current,
    unpack_parts,
)
from shoal.vehicles.double_integrator import double_integrator_view

#: The compiled loop spreads the fleet over the cores from this many state floats per run
#: (as the double integrator's: 32,000 floats of [x, v] are 16,000 agent-axes).
PARALLEL_MIN_VALUES = 48_000


@njit(cache=True, nogil=True, inline="always")
def lagged_rates(y, u, p, f, k, s, aux, dy):
    """d/dt [x, v, a] = [v, a, (u - a) / tau] for every run and agent, tau = p[run, 0].

    Parameters
    ----------
    y : (B, N, W)
        The stage state, packed.
    u : (B, N, A)
        The commanded acceleration (the protocol's output).
    p : (1 or B, P)
        The vehicle's parameters.
    f : (1 or B, K, 3, F)
        External forcing per step and stage (F may be 0).
    k, s : int
        The step and its stage time (0 start, 1 midpoint, 2 end).
    aux : (B, N, aux_width)
        What ``view`` left for this stage.
    dy : (B, N, W)
        Receives d/dt y.
    """
    n_axes = u.shape[2]
    for b in range(y.shape[0]):
        tau = p[b if p.shape[0] > 1 else 0, 0]
        for i in prange(y.shape[1]):
            for a in range(n_axes):
                dy[b, i, a] = y[b, i, n_axes + a]
                dy[b, i, n_axes + a] = y[b, i, 2 * n_axes + a]
                dy[b, i, 2 * n_axes + a] = (u[b, i, a] - y[b, i, 2 * n_axes + a]) / tau


class LaggedOptions(BaseModel):
    """``[vehicle]`` with ``model = "lagged-double-integrator"``."""

    model_config = STRICT
    time_constant: float = Field(gt=0, le=1e6, allow_inf_nan=False)


@dataclass(frozen=True, eq=False)
class LaggedDoubleIntegrator(Vehicle):
    """A double integrator with first-order actuator lag; state (x, v, a), each (..., agent, axis).

    Parameters
    ----------
    time_constant : float or array (runs,)
        tau (s), > 0: one for every run, or one per run of a batch.
    """

    time_constant: float | np.ndarray

    #: The registry name.
    kind = "lagged-double-integrator"
    #: Not the outer loop's own model.
    ideal = False

    def __post_init__(self) -> None:
        tau = np.atleast_1d(np.asarray(self.time_constant, dtype=float))
        if tau.ndim != 1 or not np.all(np.isfinite(tau)) or np.any(tau <= 0):
            raise ArgumentError(
                f"time_constant must be positive and finite, got {self.time_constant}"
            )
        object.__setattr__(self, "_tau", tau)

    @classmethod
    def from_scenario(cls, options: dict, context: BuildContext) -> LaggedDoubleIntegrator:
        """Build from a ``[vehicle]`` table (without its ``model`` key).

        Parameters
        ----------
        options : dict
            The ``[vehicle]`` table without its ``model`` key.
        context : BuildContext
            Fleet size, axes, duration and environment.
        """
        spec = validated(LaggedOptions, options, "vehicle")
        refuse_current(context, "lagged double integrator")
        return cls(spec.time_constant)

    @classmethod
    def stack(cls, members: tuple[LaggedDoubleIntegrator, ...]) -> LaggedDoubleIntegrator:
        """One model whose run b has ``members[b]``'s time constant.

        Parameters
        ----------
        members : tuple of LaggedDoubleIntegrator
            One model per run.
        """
        return cls(np.concatenate([m._tau for m in members]))

    @property
    def runs(self) -> int:
        """How many runs the time constants describe (1: shared by every run)."""
        return int(self._tau.size)

    def batch_key(self) -> tuple:
        """What runs must share to be integrated as one batch (any tau batches)."""
        return (self.kind,)

    def describe(self) -> str:
        """One line for summaries."""
        taus = ", ".join(f"{t:g}" for t in self._tau)
        return f"double integrator with actuator lag tau = {taus} s"

    def _tau_against_runs(self) -> np.ndarray:
        """The time constants shaped to broadcast against (..., runs, agent, axis)."""
        return self._tau[0] if self.runs == 1 else self._tau[:, None, None]

    # ---------------------------------------------------------------- Vehicle
    def initial_state(self, position: np.ndarray, velocity: np.ndarray) -> State:
        """(x, v, a) with the actuators at rest: a(0) = 0.

        Parameters
        ----------
        position, velocity : numpy.ndarray
            theta(0), each shaped (..., agent, axis).
        """
        position = np.array(position, dtype=float)
        velocity = np.array(velocity, dtype=float)
        return (position, velocity, np.zeros(np.broadcast_shapes(position.shape, velocity.shape)))

    def outer_state(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        """(position, velocity).

        Parameters
        ----------
        state : State
            The vehicle's state tuple.
        """
        return state[0], state[1]

    def derivative(self, t: float, state: State, command: np.ndarray) -> State:
        """(v, a, (u - a) / tau).

        Parameters
        ----------
        t : float
            Time (s).
        state : State
            The vehicle's state tuple.
        command : numpy.ndarray
            The commanded acceleration u, shaped (..., agent, axis).
        """
        _, v, a = state
        return (v, a, (command - a) / self._tau_against_runs())

    def fast_path(self, n_axes: int) -> FastPath:
        """The compiled twin: packed state [x, v, a], parameters [tau] per run.

        Parameters
        ----------
        n_axes : int
            The formation's axes (2 for the plane).
        """
        return FastPath(
            kind="lagged_double_integrator",
            width=3 * n_axes,
            view=double_integrator_view,  # [x, v] lead the packed state, as there
            rates=lagged_rates,
            parameters=np.ascontiguousarray(self._tau[:, None]),
            forcing=no_forcing,
            aux_width=0,
            parallel_min_values=PARALLEL_MIN_VALUES,
            pack=pack_parts,
            unpack=unpack_parts(n_axes, n_axes, n_axes),
        )

    def extra_outputs(
        self, times: np.ndarray, states: State, command: np.ndarray
    ) -> dict[str, tuple]:
        """Dataset variables: the acceleration the actuators deliver.

        Parameters
        ----------
        times : numpy.ndarray
            Output times (s), shaped (T,).
        states : State
            The saved states, each part with a leading time axis.
        command : numpy.ndarray
            The commanded acceleration at those times, (T, ..., agent, axis).
        """
        return {
            "actual_acceleration": (
                ("time", "agent", "axis"),
                states[2],
                {"units": "m s-2", "long_name": "acceleration delivered through the lag"},
            )
        }
