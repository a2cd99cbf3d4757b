"""The paper's vehicle: a double integrator on every axis (paper Eqs. 55-56, corrected).

theta_i' = (I_n (x) B1 B2^T) theta_i + (I_n (x) B2) u_i, i.e. x' = v, v' = u per axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shoal.vehicles.base import State


@dataclass(frozen=True)
class DoubleIntegrator:
    """x' = v, v' = u on every axis; the state is (position, velocity), each (..., agent, axis)."""

    def initial_state(self, position: np.ndarray, velocity: np.ndarray) -> State:
        """The state is the earth-frame position and velocity themselves."""
        return (np.array(position, dtype=float), np.array(velocity, dtype=float))

    def outer_state(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        """(position, velocity)."""
        return state[0], state[1]

    def derivative(self, t: float, state: State, command: np.ndarray) -> State:
        """(v, u)."""
        return (state[1], command)
