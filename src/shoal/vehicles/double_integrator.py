"""The paper's vehicle: a double integrator on every axis (paper Eqs. 55-56, corrected).

theta_i' = (I_n (x) B1 B2^T) theta_i + (I_n (x) B2) u_i, i.e. x' = v, v' = u per axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit, prange
from pydantic import BaseModel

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

#: The compiled loop spreads a double-integrator fleet over the cores from this many state
#: floats per run (measured: 2 threads lose at 3000 planar agents, gain 1.4x at 10^4 and
#: 2.3x at 10^5).
PARALLEL_MIN_VALUES = 32_000


@njit(cache=True, nogil=True, inline="always")
def double_integrator_view(y, p, mx, mv, ex, ev, aux):
    """Formation errors of every run and agent: the packed state is [x, v].

    Parameters
    ----------
    y : (B, N, W)
        The stage state, packed (W floats per agent).
    p : (1 or B, P)
        The vehicle's parameters.
    mx, mv : (1 or B, N, A)
        The formation's m_x and m_v at the stage time.
    ex, ev : (B, N, A)
        Receive the position and velocity errors (earth frame).
    aux : (B, N, aux_width)
        Receives values ``rates`` reuses (unused here when aux_width is 0).
    """
    n_axes = ex.shape[2]
    for b in range(y.shape[0]):
        bm = b if mx.shape[0] > 1 else 0
        for i in prange(y.shape[1]):
            for a in range(n_axes):
                ex[b, i, a] = y[b, i, a] - mx[bm, i, a]
                ev[b, i, a] = y[b, i, n_axes + a] - mv[bm, i, a]


@njit(cache=True, nogil=True, inline="always")
def double_integrator_rates(y, u, p, f, k, s, aux, dy):
    """d/dt [x, v] = [v, u] for every run and agent.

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
        for i in prange(y.shape[1]):
            for a in range(n_axes):
                dy[b, i, a] = y[b, i, n_axes + a]
                dy[b, i, n_axes + a] = u[b, i, a]


class DoubleIntegratorOptions(BaseModel):
    """``[vehicle]`` with ``model = "double-integrator"``: no options."""

    model_config = STRICT


@dataclass(frozen=True)
class DoubleIntegrator(Vehicle):
    """x' = v, v' = u on every axis; the state is (position, velocity), each (..., agent, axis)."""

    #: The registry name.
    kind = "double-integrator"
    #: The outer loop's own model: the fleet is the ideal fleet.
    ideal = True

    @classmethod
    def from_scenario(cls, options: dict, context: BuildContext) -> DoubleIntegrator:
        """Build from a ``[vehicle]`` table (without its ``model`` key).

        Parameters
        ----------
        options : dict
            The ``[vehicle]`` table without its ``model`` key.
        context : BuildContext
            Fleet size, axes, duration and environment.
        """
        validated(DoubleIntegratorOptions, options, "vehicle")
        refuse_current(context, "double integrator")
        return cls()

    @classmethod
    def stack(cls, members: tuple[DoubleIntegrator, ...]) -> DoubleIntegrator:
        """Every double integrator is the same: one for every run.

        Parameters
        ----------
        members : tuple of DoubleIntegrator
            One model per run.
        """
        return members[0]

    def batch_key(self) -> tuple:
        """What runs must share to be integrated as one batch."""
        return (self.kind,)

    def initial_state(self, position: np.ndarray, velocity: np.ndarray) -> State:
        """The state is the earth-frame position and velocity themselves.

        Parameters
        ----------
        position, velocity : numpy.ndarray
            theta(0), each shaped (..., agent, axis).
        """
        return (np.array(position, dtype=float), np.array(velocity, dtype=float))

    def outer_state(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        """(position, velocity).

        Parameters
        ----------
        state : State
            The vehicle's state tuple.
        """
        return state[0], state[1]

    def derivative(self, t: float, state: State, command: np.ndarray) -> State:
        """The state's rate (v, u): the commanded acceleration acts directly.

        Parameters
        ----------
        t : float
            Time (s).
        state : State
            The vehicle's state tuple.
        command : numpy.ndarray
            The commanded acceleration u, shaped (..., agent, axis).
        """
        return (state[1], command)

    def fast_path(self, n_axes: int) -> FastPath:
        """The compiled twin: packed state [x, v], no parameters, no forcing.

        Parameters
        ----------
        n_axes : int
            The formation's axes (2 for the plane).
        """
        return FastPath(
            kind="double_integrator",
            width=2 * n_axes,
            view=double_integrator_view,
            rates=double_integrator_rates,
            parameters=np.zeros((1, 0)),
            forcing=no_forcing,
            aux_width=0,
            parallel_min_values=PARALLEL_MIN_VALUES,
            pack=pack_parts,
            unpack=unpack_parts(n_axes, n_axes),
        )

    def describe(self) -> str:
        """One line for summaries."""
        return "double-integrator"
