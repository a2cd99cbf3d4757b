"""The kinematic unicycle: surface vessels, gliders and laboratory robots in the plane.

Each vehicle moves at speed u along its heading psi and turns at rate r, both inputs:

    p' = u [cos psi, sin psi],   psi' = r,   min_speed <= u <= max_speed, |r| <= max_turn_rate.

As the torpedo does (docs/vehicles.md), it tracks a reference that is the outer loop's
double integrator (p_ref' = v_ref, v_ref' = the protocol's command): the fleet exchanges
the references. The tracker asks for the guidance velocity v_d = v_ref + k_p (p_ref - p),
flies its component along the heading, u = clip(v_d . [cos psi, sin psi], min_speed,
max_speed), and turns toward it with the reference's own turn rate as feed-forward,
r = clip(omega_ref + k_psi ssa(atan2(v_d) - psi), +-max_turn_rate), omega_ref =
(v_ref x a_ref) / |v_ref|^2 (0 below 0.05 m/s). The state is (p_ref, v_ref, p, psi); the
dataset records the vehicle, its heading and its inputs. Its capability demands, along the
ideal fleet's path: the speed (against ``max_speed``, and against ``min_speed`` from below),
the turn rate (v x a) / |v|^2 against ``max_turn_rate`` (above 0.1 m/s), and the separation. No current
acts on it (the kinematic model has no water to be carried by); the simulation runs in
numpy (no compiled twin).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from pydantic import BaseModel, Field, model_validator

from shoal import roles
from shoal.errors import ScenarioError
from shoal.options import STRICT, validated
from shoal.vehicles.base import BuildContext, State, Vehicle, refuse_current
from shoal.vehicles.capability import Capability, IdealPath, _demand, _separation, course_rates

#: Below this speed (m/s) a velocity has no direction: the heading is held.
STILL_SPEED = 0.05
#: The capability check asks the path's turn rate of it above this speed (m/s).
COURSE_SPEED = 0.1


class UnicycleOptions(BaseModel):
    """``[vehicle]`` with ``model = "unicycle"``."""

    model_config = STRICT
    max_speed: float = Field(gt=0, le=1e3, allow_inf_nan=False)
    min_speed: float = Field(default=0.0, ge=0, le=1e3, allow_inf_nan=False)
    max_turn_rate: float = Field(gt=0, le=1e3, allow_inf_nan=False)
    position_gain: float = Field(default=0.5, gt=0, le=1e3, allow_inf_nan=False)
    heading_gain: float = Field(default=1.0, gt=0, le=1e3, allow_inf_nan=False)
    length: float = Field(default=1.0, gt=0, le=1e3, allow_inf_nan=False)

    @model_validator(mode="after")
    def _speeds_in_order(self) -> UnicycleOptions:
        if self.min_speed > self.max_speed:
            raise ValueError("min_speed must not exceed max_speed")
        return self


def _ssa(angle: np.ndarray) -> np.ndarray:
    """The angle wrapped to [-pi, pi)."""
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


def turn_rate(velocity: np.ndarray, acceleration: np.ndarray) -> np.ndarray:
    """(v x a) / |v|^2 of planar motion, 0 below :data:`STILL_SPEED`.

    Parameters
    ----------
    velocity, acceleration : numpy.ndarray
        (..., 2) each.
    """
    speed2 = (velocity**2).sum(axis=-1)
    cross = velocity[..., 0] * acceleration[..., 1] - velocity[..., 1] * acceleration[..., 0]
    return np.where(speed2 > STILL_SPEED**2, cross / np.maximum(speed2, STILL_SPEED**2), 0.0)


@dataclass(frozen=True)
class Unicycle(Vehicle):
    """Kinematic unicycles tracking the outer loop's reference (module docstring).

    Attributes
    ----------
    max_speed, min_speed : float
        The speed's limits (m/s).
    max_turn_rate : float
        The turn rate's limit (rad/s).
    position_gain : float
        k_p, the guidance velocity's gain on the position lag (1/s).
    heading_gain : float
        k_psi, the turn rate's gain on the heading error (1/s).
    length : float
        The vehicle's length (m): the separation it needs is two lengths.
    """

    max_speed: float
    max_turn_rate: float
    min_speed: float = 0.0
    position_gain: float = 0.5
    heading_gain: float = 1.0
    length: float = 1.0

    #: The registry name.
    kind = "unicycle"
    #: Its capability demands are checked (:meth:`capability`).
    checks_capability = True

    @classmethod
    def from_scenario(cls, options: dict, context: BuildContext) -> Unicycle:
        """Build from a ``[vehicle]`` table (without its ``model`` key).

        Parameters
        ----------
        options : dict
            The ``[vehicle]`` table without its ``model`` key.
        context : BuildContext
            Fleet size, axes, duration and environment.
        """
        spec = validated(UnicycleOptions, options, "vehicle")
        refuse_current(context, "unicycle")
        if context.dimension != 2:
            raise ScenarioError("vehicle.model", "a unicycle moves in the plane (dimension = 2)")
        return cls(
            spec.max_speed,
            spec.max_turn_rate,
            spec.min_speed,
            spec.position_gain,
            spec.heading_gain,
            spec.length,
        )

    @property
    def limits(self) -> tuple[float, float]:
        """The inputs' limits: speed (m/s) and turn rate (rad/s) (:attr:`Vehicle.limits`)."""
        return (self.max_speed, self.max_turn_rate)

    def initial_state(self, position: np.ndarray, velocity: np.ndarray) -> State:
        """The reference and the vehicle at theta(0), heading along the velocity (or east).

        Parameters
        ----------
        position, velocity : numpy.ndarray
            theta(0), each shaped (..., agent, 2).
        """
        p = np.array(position, dtype=float)
        v = np.broadcast_to(np.array(velocity, dtype=float), p.shape).copy()
        moving = (v**2).sum(axis=-1) > STILL_SPEED**2
        heading = np.where(moving, np.arctan2(v[..., 1], v[..., 0]), 0.0)[..., None]
        return (p.copy(), v, p.copy(), heading)

    def outer_state(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        """The reference's position and velocity: what the fleet exchanges.

        Parameters
        ----------
        state : State
            (p_ref, v_ref, p, psi).
        """
        return state[0], state[1]

    def inputs(self, state: State, command: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The speed u and the turn rate r the tracker asks for (module docstring), clipped.

        Parameters
        ----------
        state : State
            (p_ref, v_ref, p, psi), each (..., agent, *).
        command : numpy.ndarray
            The reference's acceleration (the protocol's command), (..., agent, 2).
        """
        heading = state[3][..., 0]
        desired, u = self._speed(state)
        moving = (desired**2).sum(axis=-1) > STILL_SPEED**2
        aim = np.where(moving, np.arctan2(desired[..., 1], desired[..., 0]), heading)
        asked = turn_rate(state[1], command) + self.heading_gain * _ssa(aim - heading)
        r = np.clip(asked, -self.max_turn_rate, self.max_turn_rate)
        return u, r

    def _speed(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        """The guidance velocity v_d and the speed flown, u = clip(v_d . heading)."""
        p_ref, v_ref, p, psi = state
        heading = psi[..., 0]
        desired = v_ref + self.position_gain * (p_ref - p)
        along = desired[..., 0] * np.cos(heading) + desired[..., 1] * np.sin(heading)
        return desired, np.clip(along, self.min_speed, self.max_speed)

    def derivative(self, t: float, state: State, command: np.ndarray) -> State:
        """(v_ref, command, u [cos psi, sin psi], r) (:meth:`Vehicle.derivative`)."""
        u, r = self.inputs(state, command)
        heading = state[3][..., 0]
        velocity = u[..., None] * np.stack([np.cos(heading), np.sin(heading)], axis=-1)
        return (state[1], command, velocity, r[..., None])

    def recorded_state(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        """The vehicles' own position and velocity (:meth:`Vehicle.recorded_state`).

        The velocity is the one flown: u along the heading, u from the tracker's law at the
        saved references.
        """
        heading = state[3][..., 0]
        _, u = self._speed(state)
        return state[2], u[..., None] * np.stack([np.cos(heading), np.sin(heading)], axis=-1)

    def extra_outputs(
        self, times: np.ndarray, states: State, command: np.ndarray
    ) -> dict[str, tuple]:
        """Heading, the inputs, their saturation and the references (:meth:`Vehicle.extra_outputs`)."""
        u, r = self.inputs(states, command)
        p_ref = states[0]
        fast = u >= self.max_speed * (1 - 1e-12)
        slow = (u <= self.min_speed * (1 + 1e-12)) & (self.min_speed > 0)
        turning = np.abs(r) >= self.max_turn_rate * (1 - 1e-12)
        return {
            "heading": (
                ("time", "agent"),
                states[3][..., 0],
                {"units": "rad", "long_name": "heading psi", "role": roles.HEADING},
            ),
            "inputs": (
                ("time", "agent", "input"),
                np.stack([u, r], axis=-1),
                {
                    "units": "m/s (speed); rad/s (turn rate)",
                    "long_name": "the unicycle's speed and turn rate",
                    "channels": "speed (m/s), turn rate (rad s-1)",
                },
            ),
            "saturated": (
                ("time", "agent", "input"),
                np.stack([fast | slow, turning], axis=-1).astype(np.int8),
                {
                    "units": "1",
                    "long_name": "input at its limit",
                    "role": roles.SATURATION,
                    "channels": "speed (m/s), turn rate (rad s-1)",
                },
            ),
            "reference_position": (
                ("time", "agent", "axis"),
                p_ref,
                {"units": "m", "long_name": "the reference it tracks (what the fleet exchanges)"},
            ),
        }

    def capability(self, path: IdealPath) -> Capability:
        """Speed, minimum speed, turn rate and separation along the path (:meth:`Vehicle.capability`)."""
        speed, _, turn, _ = course_rates(path.time, path.velocity, path.acceleration)
        # near rest a course has no rate worth the name (a unicycle turns on the spot
        # there): the turn is asked of the path above COURSE_SPEED only, as of a torpedo
        turn = np.where(speed > COURSE_SPEED, np.abs(turn), 0.0)
        demands = [
            _demand(path, "speed", "m/s", self.max_speed, speed),
            _demand(path, "turn rate", "rad/s", self.max_turn_rate, turn),
        ]
        if self.min_speed > 0:
            demands.append(_demand(path, "minimum speed", "m/s", self.min_speed, speed, floor=True))
        demands += _separation(path, self.length)
        notes = ("kinematics along the ideal fleet's path: speed and turn rate are the inputs",)
        return Capability(tuple(demands), path.window_start, notes)

    def batch_key(self) -> Any:
        """Runs batch with the same unicycle (:meth:`Vehicle.batch_key`)."""
        return (self.kind, self)

    def describe(self) -> str:
        """One line for summaries."""
        text = f"unicycle (speed <= {self.max_speed:g} m/s, turn <= {self.max_turn_rate:g} rad/s"
        if self.min_speed > 0:
            text += f", speed >= {self.min_speed:g} m/s"
        return text + ")"
