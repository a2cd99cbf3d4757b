"""One vehicle model per run of a batch: AUVs that differ in hull, loop, limits or current.

The runs of a batched simulation share the agent count and axes; with :class:`AUVBatch`
they may also each have their own :class:`~shoal.vehicles.auv3dof.AUV3DOF` (plant
uncertainty, actuator limits, heading loop, current), integrated together: the fused RK4
reads each run's packed numbers and current, and the generic path gives each run's slice
(batch axis -3 of every state array) to its own member.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from shoal.vehicles.auv3dof import AUV3DOF, auv_fast_path
from shoal.vehicles.base import FastPath, State, VehicleModel

#: The batch axis of a state array (..., batch, agent, width).
BATCH_AXIS = -3


@dataclass(frozen=True, eq=False)
class AUVBatch:
    """The AUV models of the runs of a batch, member b driving run b.

    Parameters
    ----------
    members : sequence of AUV3DOF
        One per run.
    """

    members: tuple[AUV3DOF, ...]

    def __post_init__(self) -> None:
        if not self.members or not all(isinstance(m, AUV3DOF) for m in self.members):
            raise ValueError("an AUV batch needs one AUV3DOF per run")

    def fast_path(self, n_axes: int) -> FastPath | None:
        """The AUV's compiled twin with one parameter row and forcing per run.

        None when a member has no fast path of its own (a subclass).
        """
        if any(m.fast_path(n_axes) is None for m in self.members):
            return None
        return auv_fast_path(
            np.stack([m.parameters for m in self.members]),
            lambda times: np.stack([m.forcing(times) for m in self.members]),
        )

    # ---------------------------------------------------------------- VehicleModel
    def initial_state(self, position: np.ndarray, velocity: np.ndarray) -> State:
        """Each run's (eta, nu) from its member, stacked on the batch axis."""
        position, velocity = np.broadcast_arrays(
            np.asarray(position, dtype=float), np.asarray(velocity, dtype=float)
        )
        states = [
            m.initial_state(self._run(position, b), self._run(velocity, b))
            for b, m in enumerate(self.members)
        ]
        return self._stack(states)

    def outer_state(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        """NED position and velocity over ground (kinematics, the same for every member)."""
        return self.members[0].outer_state(state)

    def derivative(self, t: float, state: State, command: np.ndarray) -> State:
        """d/dt (eta, nu) of every run by its own member."""
        parts = [
            m.derivative(self._time(t, b), self._state(state, b), self._run(command, b))
            for b, m in enumerate(self.members)
        ]
        return self._stack(parts)

    def extra_outputs(
        self, times: np.ndarray, states: State, command: np.ndarray
    ) -> dict[str, tuple]:
        """Each member's dataset variables (time, batch, ...), stacked after time."""
        parts = [
            m.extra_outputs(times, self._state(states, b), self._run(command, b))
            for b, m in enumerate(self.members)
        ]
        out: dict[str, tuple] = {}
        for name, (dims, _, attrs) in parts[0].items():
            values = np.stack([p[name][1] for p in parts], axis=1)
            out[name] = (dims, values, attrs)
        return out

    # ---------------------------------------------------------------- slicing
    def _run(self, array: np.ndarray, b: int) -> np.ndarray:
        self._check(array)
        return np.asarray(array)[..., b, :, :]

    def _state(self, state: State, b: int) -> State:
        return tuple(self._run(part, b) for part in state)

    def _stack(self, parts: list[State]) -> State:
        return tuple(np.stack(group, axis=BATCH_AXIS) for group in zip(*parts, strict=True))

    def _time(self, t: Any, b: int) -> Any:
        """Times shaped against (..., batch, agent) lose their batch axis."""
        t = np.asarray(t, dtype=float)
        if t.ndim < 2:
            return t
        return t[..., b if t.shape[-2] > 1 else 0, :]

    def _check(self, array: np.ndarray) -> None:
        shape = np.shape(array)
        if len(shape) < 3 or shape[BATCH_AXIS] != len(self.members):
            raise ValueError(
                f"an AUV batch of {len(self.members)} runs got an array shaped {shape}; "
                "expected (..., runs, agent, width)"
            )


def as_vehicle(vehicles: VehicleModel | Sequence[VehicleModel]) -> VehicleModel:
    """One vehicle model, or a batch of several (one per run).

    A sequence of one model object is that model (shared by every run); otherwise the
    members must all be :class:`AUV3DOF`, which can be batched.
    """
    if not isinstance(vehicles, Sequence):
        return vehicles
    members = tuple(vehicles)
    if members and all(m is members[0] for m in members):
        return members[0]
    if members and all(isinstance(m, AUV3DOF) for m in members):
        return AUVBatch(members)
    raise ValueError(
        "runs of one batch share one vehicle model, unless every run has its own AUV3DOF"
    )
