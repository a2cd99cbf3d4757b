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
    """Formation errors of every run and agent: the packed state is [x, v]."""
    n_axes = ex.shape[2]
    for b in range(y.shape[0]):
        bm = b if mx.shape[0] > 1 else 0
        for i in prange(y.shape[1]):
            for a in range(n_axes):
                ex[b, i, a] = y[b, i, a] - mx[bm, i, a]
                ev[b, i, a] = y[b, i, n_axes + a] - mv[bm, i, a]


@njit(cache=True, nogil=True, inline="always")
def double_integrator_rates(y, u, p, f, k, s, aux, dy):
    """d/dt [x, v] = [v, u] for every run and agent."""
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
class DoubleIntegrator:
    """x' = v, v' = u on every axis; the state is (position, velocity), each (..., agent, axis)."""

    #: The registry name.
    kind = "double-integrator"
    #: The outer loop's own model: the fleet is the ideal fleet.
    ideal = True

    @classmethod
    def from_scenario(cls, options: dict, context: BuildContext) -> DoubleIntegrator:
        """Build from a ``[vehicle]`` table (without its ``model`` key)."""
        validated(DoubleIntegratorOptions, options, "vehicle")
        refuse_current(context, "double integrator")
        return cls()

    @classmethod
    def stack(cls, members: tuple[DoubleIntegrator, ...]) -> DoubleIntegrator:
        """Every double integrator is the same: one for every run."""
        return members[0]

    def batch_key(self) -> tuple:
        """What runs must share to be integrated as one batch."""
        return (self.kind,)

    def initial_state(self, position: np.ndarray, velocity: np.ndarray) -> State:
        """The state is the earth-frame position and velocity themselves."""
        return (np.array(position, dtype=float), np.array(velocity, dtype=float))

    def outer_state(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        """(position, velocity)."""
        return state[0], state[1]

    def derivative(self, t: float, state: State, command: np.ndarray) -> State:
        """(v, u)."""
        return (state[1], command)

    def fast_path(self, n_axes: int) -> FastPath:
        """The compiled twin: packed state [x, v], no parameters, no forcing."""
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
