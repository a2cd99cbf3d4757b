"""The vehicle extension point: a state layout and a derivative given the outer loop's command.

A model is a small class with three methods; the engine never changes for a new one.
States are tuples of arrays shaped (..., agent, ...); any leading batch axes pass through.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

State = tuple[np.ndarray, ...]


@runtime_checkable
class VehicleModel(Protocol):
    """What the simulator needs of a vehicle model."""

    def initial_state(self, position: np.ndarray, velocity: np.ndarray) -> State:
        """The model's state from earth-frame position and velocity, each (..., agent, axis)."""
        ...

    def outer_state(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        """Earth-frame position and velocity (..., agent, axis): what the outer loop sees."""
        ...

    def derivative(self, t: float, state: State, command: np.ndarray) -> State:
        """d/dt of ``state`` when the outer loop commands acceleration ``command``."""
        ...
