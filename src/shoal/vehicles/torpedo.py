"""A torpedo AUV: propeller and rudder, no sway thruster, and a reference tracker.

The hull is a 3-DOF horizontal-plane model (:mod:`shoal.vehicles.hulls`); its inputs are the
propeller's thrust (surge only) and the rudder's angle delta, whose force and moment grow with
the square of the speed through the water, Y_d u_r^2 delta and N_d u_r^2 delta (Prestero's
Y_uudr, N_uudr). It cannot push sideways and cannot steer when slow.

Such a hull cannot realise the outer loop's acceleration at once, so each vehicle carries a
reference: a double integrator driven by the protocol's command, whose states the fleet
exchanges (the outer loop sees the references, which are exactly the paper's fleet). The hull
tracks its reference's position and velocity by speed and heading (line of sight to a point
that moves with the reference): :mod:`shoal.vehicles.torpedo_equations` has the equations
and docs/vehicles.md the reasons and the tracking-error bound. The dataset's positions are
the hulls'; the references are saved beside them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shoal import roles
from shoal.vehicles.auv_equations import COURSE_MIN_SPEED, MODEL_SIZE, pack_model
from shoal.vehicles.base import FastPath, State
from shoal.vehicles.capability import Capability, IdealPath
from shoal.vehicles.currents import Current
from shoal.vehicles.frames import to_body, to_earth
from shoal.vehicles.hull_fleet import HullFleet, hull_outputs
from shoal.vehicles.hulls import Hull
from shoal.vehicles.torpedo_demands import torpedo_demands

from shoal.vehicles.torpedo_equations import (  # isort: skip
    OUT_WIDTH,
    PARAMETERS_SIZE,
    RUDDER_MAX,
    RUDDER_RATE,
    SETTINGS_SIZE,
    STATE_WIDTH,
    THRUST_LAG,
    THRUST_MAX,
    torpedo_rates_rows,
    torpedo_stage_rates,
    torpedo_view,
)
from shoal.vehicles.torpedo_sets import TorpedoSet

#: The compiled loop spreads a torpedo fleet over the cores from this many state floats
#: per run (as the 3-DOF AUV's: 384 vehicles).
PARALLEL_MIN_VALUES = 384 * STATE_WIDTH


@dataclass(frozen=True, eq=False)
class Torpedo(HullFleet):
    """A fleet of torpedo AUVs, each tracking its own reference (module docstring).

    Packed state per agent (STATE_WIDTH floats): reference position and velocity, the
    tracking error's integral, [x, y, psi], [u, v, r], thrust, rudder angle.

    Parameters
    ----------
    plant, controller : Hull
        What the water sees, and the tracker's model of it.
    actuators : TorpedoSet
        Rudder coefficients and actuator limits (its ``hull`` name is not used here).
    guidance_gain, integral_gain : float
        k_e (1/s) and k_i (1/s^2) of the guidance velocity v_ref + k_e e + k_i z.
    heading_gain, yaw_rate_gain, speed_gain : float
        k_psi, k_r and k_u (1/s).
    max_turn_rate : float
        The commanded yaw rate's limit (rad/s).
    integral_limit : float
        |z| stops growing here (m s), against wind-up.
    current : Current or None
    feedforward : bool
        Whether the tracker knows the current.
    initial_heading : array (agent,) or None
        psi(0); by default the course of the initial velocity.
    """

    plant: Hull
    controller: Hull
    actuators: TorpedoSet
    guidance_gain: float = 0.2
    integral_gain: float = 0.02
    heading_gain: float = 0.5
    yaw_rate_gain: float = 1.0
    speed_gain: float = 1.0
    max_turn_rate: float = 0.2
    integral_limit: float = 20.0
    current: Current | None = None
    feedforward: bool = False
    initial_heading: np.ndarray | None = None

    #: The registry name.
    kind = "torpedo"
    #: The fleet is not the outer loop's double integrator.
    ideal = False
    #: The heading always follows the course (a torpedo cannot crab on purpose).
    heading = "course"

    def __post_init__(self) -> None:
        a = self.actuators
        settings = np.array(
            [
                self.guidance_gain,
                self.integral_gain,
                self.heading_gain,
                self.yaw_rate_gain,
                self.speed_gain,
                self.max_turn_rate,
                a.thrust_max,
                a.thrust_lag,
                a.rudder_max,
                a.rudder_rate,
                a.rudder_lag,
                a.rudder_force,
                a.rudder_moment,
                1.0 if self.feedforward and self.current is not None else 0.0,
                a.min_speed,
                self.integral_limit,
            ]
        )
        assert settings.size == SETTINGS_SIZE
        row = np.concatenate([pack_model(self.plant), pack_model(self.controller), settings])
        object.__setattr__(self, "_parameters", row[None])
        object.__setattr__(self, "_currents", (self.current,))

    @property
    def limits(self) -> tuple[float, float, float]:
        """(thrust N, rudder rad, rudder rate rad/s): the actuator limits."""
        a = self.actuators
        return (a.thrust_max, a.rudder_max, a.rudder_rate)

    @classmethod
    def stack(cls, members: tuple[Torpedo, ...]) -> Torpedo:
        """One model for a batch whose run b is driven by ``members[b]``.

        Parameters
        ----------
        members : tuple of Torpedo
            One model per run (their initial headings must agree).
        """
        return members[0]._stacked(members)

    def batch_key(self) -> tuple:
        """What runs must share to be integrated as one batch."""
        return (self.kind,)

    def fast_path(self, n_axes: int) -> FastPath | None:
        """The compiled twin (None for a subclass, which may change the arithmetic).

        Parameters
        ----------
        n_axes : int
            The formation's axes (2 for the plane).
        """
        if type(self) is not Torpedo:
            return None
        return FastPath(
            kind="torpedo",
            width=STATE_WIDTH,
            view=torpedo_view,
            rates=torpedo_stage_rates,
            parameters=np.ascontiguousarray(self._parameters),
            forcing=self.forcing,
            aux_width=0,
            parallel_min_values=PARALLEL_MIN_VALUES,
            pack=lambda state: np.ascontiguousarray(state[0], dtype=float),
            unpack=lambda packed: (np.ascontiguousarray(packed),),
        )

    def describe(self) -> str:
        """One line for summaries: hull, actuators, current, plant mismatch."""
        a = self.actuators
        parts = [
            f"torpedo {self.controller.name}",
            f"thrust {a.thrust_max:g} N, rudder {math.degrees(a.rudder_max):g} deg at "
            f"{math.degrees(a.rudder_rate):g} deg/s",
        ]
        if self.current is not None:
            parts.append(f"current {self.current.speed} m/s, feed-forward {self.feedforward}")
        if self.plant is not self.controller:
            parts.append("plant differs from the tracker's model")
        return "; ".join(parts)

    def capability(self, path: IdealPath) -> Capability:
        """The hull's demands along its references' path (:func:`torpedo_demands`).

        Parameters
        ----------
        path : IdealPath
            The references' path and the current (a torpedo's tracker takes an unknown
            current up by its integral, so the formation loop's gains are not used).
        """
        a = self.actuators
        return torpedo_demands(
            path,
            self.controller,
            a.rudder_force,
            a.rudder_moment,
            a.thrust_max,
            a.rudder_max,
            a.rudder_rate,
            a.min_speed,
            self.max_turn_rate,
            a.length,
            (self.yaw_rate_gain, self.heading_gain),
        )

    # ---------------------------------------------------------------- Vehicle
    def initial_state(self, position: np.ndarray, velocity: np.ndarray) -> State:
        """The packed state: reference and hull at theta(0), the hull along its water course.

        The hull starts at the initial velocity over ground, heading along its velocity
        through the water (no sideslip, r = 0: crabbing in a current), the propeller at the
        thrust that holds that speed through the water and the rudder amidships.

        Parameters
        ----------
        position, velocity : numpy.ndarray
            theta(0), each shaped (..., agent, axis).
        """
        position = np.asarray(position, dtype=float)
        velocity = np.asarray(velocity, dtype=float)
        position, velocity = np.broadcast_arrays(position, velocity)
        # under way in a current a hull crabs: its velocity through the water is on its axis
        current, _ = self.current_at(0.0, velocity.shape[:-1])
        water = velocity - current
        speed = np.linalg.norm(water, axis=-1)
        psi = np.where(speed > COURSE_MIN_SPEED, np.arctan2(water[..., 1], water[..., 0]), 0.0)
        if self.initial_heading is not None:
            psi = np.broadcast_to(np.asarray(self.initial_heading, dtype=float), psi.shape)
        body = to_body(psi, velocity)
        c0, cu, _, _, cuu, cus = self.plant.damping_coefficients()[0]
        u = to_body(psi, water)[..., 0]
        drag = (c0 + cu * np.abs(u) + cuu * u * u + cus * u) * u
        zeros = np.zeros_like(psi)[..., None]
        packed = np.concatenate(
            [
                position,
                velocity,
                zeros,
                zeros,
                position,
                psi[..., None],
                body,
                zeros,
                np.clip(drag, -self.actuators.thrust_max, self.actuators.thrust_max)[..., None],
                zeros,
            ],
            axis=-1,
        )
        return (packed,)

    def outer_state(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        """The references' position and velocity, each (..., agent, 2): what the fleet exchanges.

        Parameters
        ----------
        state : State
            The packed state tuple.
        """
        y = state[0]
        return y[..., 0:2], y[..., 2:4]

    def recorded_state(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        """The hulls' NED position and velocity over ground, each (..., agent, 2).

        Parameters
        ----------
        state : State
            The packed state tuple.
        """
        y = state[0]
        return y[..., 6:8], to_earth(y[..., 8], y[..., 9:11])

    def derivative(self, t: float, state: State, command: np.ndarray) -> State:
        """d/dt of the packed state when the references are driven by ``command``.

        Parameters
        ----------
        t : float
            Time (s).
        state : State
            The packed state tuple.
        command : numpy.ndarray
            The commanded acceleration u, shaped (..., agent, axis).
        """
        return (self.rates(t, state, command)[..., :STATE_WIDTH],)

    def rates(self, t: float | np.ndarray, state: State, command: np.ndarray) -> np.ndarray:
        """The kernel's output for every vehicle: (..., agent, OUT_WIDTH).

        Parameters
        ----------
        t : float or numpy.ndarray
            Time (s), or times shaped to broadcast against the state's leading axes.
        state : State
            The packed state tuple.
        command : numpy.ndarray
            The commanded acceleration u, shaped (..., agent, axis).
        """
        y = state[0]
        shape = y.shape[:-1]
        vc, ac = self.current_at(t, shape)
        flat = int(np.prod(shape, dtype=np.int64))
        out = np.empty((flat, OUT_WIDTH))
        torpedo_rates_rows(
            np.ascontiguousarray(y, dtype=float).reshape(flat, STATE_WIDTH),
            np.ascontiguousarray(np.broadcast_to(command, (*shape, 2)), dtype=float).reshape(
                flat, 2
            ),
            vc.reshape(flat, 2),
            ac.reshape(flat, 2),
            self._parameters,
            self._rows(shape).reshape(flat),
            out,
        )
        return out.reshape((*shape, OUT_WIDTH))

    # ---------------------------------------------------------------- outputs
    def extra_outputs(
        self, times: np.ndarray, states: State, command: np.ndarray
    ) -> dict[str, tuple]:
        """Dataset variables: heading, body velocity, forces, rudder, saturation, references.

        Parameters
        ----------
        times : numpy.ndarray
            Output times (s), shaped (T,).
        states : State
            The saved states, each part with a leading time axis.
        command : numpy.ndarray
            The commanded acceleration at those times, (T, ..., agent, axis).
        """
        y = states[0]
        out = self.rates(times.reshape(times.shape + (1,) * (y.ndim - 2)), states, command)
        settings = self._parameters[:, 2 * MODEL_SIZE :]
        limits = settings[:, [THRUST_MAX, RUDDER_MAX, RUDDER_RATE]]
        limits = limits[0] if self.runs == 1 else limits[:, None, :]
        wanted = out[..., [14, 15, 16]]
        lagged = settings[0, THRUST_LAG] > 0
        thrust = y[..., 12] if lagged else out[..., 17]
        saturated = np.abs(wanted) > limits
        tracking = np.linalg.norm(y[..., 0:2] - y[..., 6:8], axis=-1)
        return {
            **hull_outputs(y[..., 8], y[..., 9:12]),
            "force": (
                ("time", "agent", "dof"),
                np.stack([thrust, out[..., 18], out[..., 19]], axis=-1),
                {
                    "units": "N (surge, sway); N m (yaw)",
                    "long_name": "propeller thrust and the rudder's sway force and yaw moment",
                    "role": roles.ACTUATOR,
                    "channels": "thrust (N), rudder sway force (N), rudder yaw moment (N m)",
                },
            ),
            "rudder_angle": (
                ("time", "agent"),
                y[..., 13],
                {"units": "rad", "long_name": "rudder angle delta"},
            ),
            "saturated": (
                ("time", "agent", "actuator"),
                saturated.astype(np.int8),
                {
                    "units": "1",
                    "long_name": "actuator command beyond its limit",
                    "role": roles.SATURATION,
                    "channels": "thrust (N), rudder angle (rad), rudder rate (rad s-1)",
                },
            ),
            "reference_position": (
                ("time", "agent", "axis"),
                y[..., 0:2],
                {
                    "units": "m",
                    "long_name": "the reference the hull tracks (what the fleet exchanges)",
                },
            ),
            "tracking_error": (
                ("time", "agent"),
                tracking,
                {"units": "m", "long_name": "distance from the hull to its reference"},
            ),
            "commanded_acceleration": (
                ("time", "agent", "axis"),
                command,
                {"units": "m s-2", "long_name": "outer-loop NED acceleration of the reference"},
            ),
            **self._current_output(times, command.ndim),
        }


# -------------------------------------------------------------------- scenario options


__all__ = ["PARAMETERS_SIZE", "Torpedo"]
