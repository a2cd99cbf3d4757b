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
from dataclasses import dataclass, replace

import numpy as np
from pydantic import BaseModel, Field

from shoal import roles
from shoal.errors import ScenarioError
from shoal.options import STRICT, validated
from shoal.vehicles.auv_equations import COURSE_MIN_SPEED, MODEL_SIZE, pack_model
from shoal.vehicles.auv_scenario import (
    MAX_FORCE,
    MAX_GAIN,
    MAX_LAG,
    MAX_RATE,
    MAX_SPEED,
    UncertaintySpec,
)
from shoal.vehicles.base import BuildContext, FastPath, State
from shoal.vehicles.capability import Capability, IdealPath, torpedo_demands
from shoal.vehicles.currents import Current, current_from
from shoal.vehicles.frames import to_body, to_earth
from shoal.vehicles.hull_fleet import (
    HullFleet,
    checked_plant,
    hull_outputs,
    initial_headings,
    require_plane,
)
from shoal.vehicles.hulls import PRESTERO_REMUS100, Hull, hull, hull_from_table

from shoal.vehicles.torpedo_equations import (  # isort: skip
    OUT_WIDTH, PARAMETERS_SIZE, RUDDER_MAX, RUDDER_RATE, SETTINGS_SIZE, STATE_WIDTH,
    THRUST_LAG, THRUST_MAX, torpedo_rates_rows, torpedo_stage_rates, torpedo_view,
)  # fmt: skip

#: The compiled loop spreads a torpedo fleet over the cores from this many state floats
#: per run (as the 3-DOF AUV's: 384 vehicles).
PARALLEL_MIN_VALUES = 384 * STATE_WIDTH


@dataclass(frozen=True)
class TorpedoSet:
    """A published torpedo: its hull, rudder coefficients and actuators.

    Attributes
    ----------
    hull : str
        The packaged hull (:func:`shoal.vehicles.hulls.hull`).
    rudder_force, rudder_moment : float
        Y_d (N per (m/s)^2 per rad) and N_d (N m per (m/s)^2 per rad).
    thrust_max : float
        Propeller thrust limit (N), either way.
    thrust_lag : float
        The propeller's first-order time constant (s); 0 for none.
    rudder_max, rudder_rate : float
        Rudder angle (rad) and rate (rad/s) limits.
    rudder_lag : float
        The fin servo's time constant (s).
    min_speed : float
        The slowest speed through the water at which the rudder steers (m/s).
    length : float
        Hull length (m), for the closest-approach check.
    sources : tuple of str
        Where each number comes from.
    """

    hull: str
    rudder_force: float
    rudder_moment: float
    thrust_max: float
    thrust_lag: float
    rudder_max: float
    rudder_rate: float
    rudder_lag: float
    min_speed: float
    length: float | None
    sources: tuple[str, ...]


#: Packaged torpedoes by name.
TORPEDOES: dict[str, TorpedoSet] = {
    "remus100": TorpedoSet(
        hull="remus100",
        rudder_force=9.64,
        rudder_moment=-6.15,
        thrust_max=-PRESTERO_REMUS100["X_uu"] * 2.5**2,  # 10.1 N
        thrust_lag=1.0,
        rudder_max=math.radians(15.0),
        rudder_rate=math.radians(30.0),
        rudder_lag=0.1,
        min_speed=0.5,
        length=1.33,
        sources=(
            "Y_uudr = 9.64, N_uudr = -6.15: Prestero (2001), the fin coefficients",
            "thrust 10.1 N: the axial drag -X_u|u| u^2 at the published 2.5 m/s top speed "
            "(Fossen's Python Vehicle Simulator: 2.5 m/s at 1525 rpm in still water)",
            "thrust lag 1.0 s, rudder lag 0.1 s, rudder limit 15 deg: the actuator model of "
            "Fossen's Python Vehicle Simulator (remus100.py)",
            "rudder rate 30 deg/s and minimum speed 0.5 m/s: assumptions (no source found)",
            "length 1.33 m: Prestero (2001)",
        ),
    ),
}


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
                self.guidance_gain, self.integral_gain, self.heading_gain, self.yaw_rate_gain,
                self.speed_gain, self.max_turn_rate, a.thrust_max, a.thrust_lag, a.rudder_max,
                a.rudder_rate, a.rudder_lag, a.rudder_force, a.rudder_moment,
                1.0 if self.feedforward and self.current is not None else 0.0,
                a.min_speed, self.integral_limit,
            ]
        )  # fmt: skip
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
            path, self.controller, a.rudder_force, a.rudder_moment, a.thrust_max,
            a.rudder_max, a.rudder_rate, a.min_speed, self.max_turn_rate, a.length,
            (self.yaw_rate_gain, self.heading_gain),
        )  # fmt: skip

    # ---------------------------------------------------------------- VehicleModel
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
            [position, velocity, zeros, zeros, position, psi[..., None], body, zeros,
             np.clip(drag, -self.actuators.thrust_max, self.actuators.thrust_max)[..., None], zeros],
            axis=-1,
        )  # fmt: skip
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
class TorpedoLimitsSpec(BaseModel):
    """``vehicle.limits`` of a torpedo: thrust (N), rudder angle (rad), rudder rate (rad/s)."""

    model_config = STRICT
    surge: float | None = Field(default=None, gt=0, le=MAX_FORCE, allow_inf_nan=False)
    rudder: float | None = Field(default=None, gt=0, le=math.pi / 2, allow_inf_nan=False)
    rudder_rate: float | None = Field(default=None, gt=0, le=MAX_RATE, allow_inf_nan=False)
    sway: float | None = None
    yaw: float | None = None


class TorpedoLoopSpec(BaseModel):
    """``vehicle.inner_loop`` of a torpedo: the tracker's gains."""

    model_config = STRICT
    guidance_gain: float = Field(default=0.2, gt=0, le=MAX_GAIN, allow_inf_nan=False)
    integral_gain: float = Field(default=0.02, ge=0, le=MAX_GAIN, allow_inf_nan=False)
    heading_gain: float = Field(default=0.5, gt=0, le=MAX_GAIN, allow_inf_nan=False)
    yaw_rate_gain: float = Field(default=1.0, gt=0, le=MAX_GAIN, allow_inf_nan=False)
    speed_gain: float = Field(default=1.0, gt=0, le=MAX_GAIN, allow_inf_nan=False)
    max_turn_rate: float = Field(default=0.2, gt=0, le=MAX_RATE, allow_inf_nan=False)


class TorpedoOptions(BaseModel):
    """``[vehicle]`` with ``model = "torpedo"`` (the ``model`` key taken out)."""

    model_config = STRICT
    parameters: str | dict[str, float | dict[str, float]] | None = None
    heading: str = "course"
    thrust_lag: float | None = Field(default=None, ge=0, le=MAX_LAG, allow_inf_nan=False)
    rudder_lag: float | None = Field(default=None, gt=0, le=MAX_LAG, allow_inf_nan=False)
    min_speed: float | None = Field(default=None, gt=0, le=MAX_SPEED, allow_inf_nan=False)
    limits: TorpedoLimitsSpec = Field(default_factory=TorpedoLimitsSpec)
    inner_loop: TorpedoLoopSpec = Field(default_factory=TorpedoLoopSpec)
    uncertainty: UncertaintySpec = Field(default_factory=UncertaintySpec)
    initial_heading: list[float] | None = None


def torpedo_from_scenario(options: dict, context: BuildContext) -> Torpedo:
    """Build a torpedo fleet's model from its ``[vehicle]`` table and ``[environment]``.

    Parameters
    ----------
    options : dict
        The ``[vehicle]`` table without its ``model`` key.
    context : BuildContext
        Fleet size, axes, duration and environment.

    Raises
    ------
    ScenarioError
        With the key path of the first bad value.
    """
    spec = validated(TorpedoOptions, options, "vehicle")
    require_plane(context.dimension, "a torpedo")
    if spec.parameters is None:
        raise ScenarioError(
            "vehicle.parameters",
            f"required for model = 'torpedo' ({', '.join(TORPEDOES)}, or a table)",
        )
    if isinstance(spec.parameters, str) and spec.parameters not in TORPEDOES:
        raise ScenarioError(
            "vehicle.parameters",
            f"unknown torpedo {spec.parameters!r} (known: {', '.join(TORPEDOES)}, or a table)",
        )
    if spec.heading != "course":
        raise ScenarioError(
            "vehicle.heading", "a torpedo heads along its course (it has no sway thruster)"
        )
    if spec.limits.sway is not None:
        raise ScenarioError(
            "vehicle.limits.sway",
            "a torpedo has no sway actuator (its sideways force is the rudder's)",
        )
    if spec.limits.yaw is not None:
        raise ScenarioError(
            "vehicle.limits.yaw",
            "a torpedo's yaw moment is the rudder's: limit vehicle.limits.rudder (rad) instead",
        )
    if isinstance(spec.parameters, str):
        base, nominal = TORPEDOES[spec.parameters], hull(TORPEDOES[spec.parameters].hull)
    else:
        base, nominal = _torpedo_from_table(dict(spec.parameters), spec.limits)
    changes = {
        "thrust_max": spec.limits.surge,
        "rudder_max": spec.limits.rudder,
        "rudder_rate": spec.limits.rudder_rate,
        "thrust_lag": spec.thrust_lag,
        "rudder_lag": spec.rudder_lag,
        "min_speed": spec.min_speed,
    }
    actuators = replace(base, **{k: v for k, v in changes.items() if v is not None})
    plant = checked_plant(nominal, spec.uncertainty)
    initial = initial_headings(spec.initial_heading, context.n_agents)
    loop = spec.inner_loop
    return Torpedo(
        plant=plant,
        controller=nominal,
        actuators=actuators,
        guidance_gain=loop.guidance_gain,
        integral_gain=loop.integral_gain,
        heading_gain=loop.heading_gain,
        yaw_rate_gain=loop.yaw_rate_gain,
        speed_gain=loop.speed_gain,
        max_turn_rate=loop.max_turn_rate,
        current=current_from(context.environment, context.duration),
        feedforward=context.environment.current_feedforward,
        initial_heading=initial,
    )


#: Keys of a ``vehicle.parameters`` table of a torpedo besides the hull's.
TORPEDO_TABLE_KEYS = ("rudder_force", "rudder_moment", "length")


def _torpedo_from_table(values: dict, limits: TorpedoLimitsSpec) -> tuple[TorpedoSet, Hull]:
    """A torpedo from inline numbers: the hull's table plus rudder_force, rudder_moment, length.

    The actuator limits have no default then: ``vehicle.limits`` must give surge (the
    thrust), rudder and rudder_rate. The lags default to none (thrust) and 0.1 s (rudder),
    the minimum speed to 0.5 m/s.
    """
    where = "vehicle.parameters"
    for key in ("rudder_force", "rudder_moment"):
        if key not in values:
            raise ScenarioError(
                f"{where}.{key}", "required key is missing (a torpedo steers by it)"
            )
    numbers = {}
    for key in TORPEDO_TABLE_KEYS:
        if key not in values:
            continue
        v = values.pop(key)
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise ScenarioError(f"{where}.{key}", f"expected a finite number, got {v!r}")
        numbers[key] = float(v)
    if numbers.get("length", 1.0) <= 0:
        raise ScenarioError(f"{where}.length", f"must be > 0, got {numbers['length']}")
    for key in ("surge", "rudder", "rudder_rate"):
        if getattr(limits, key) is None:
            raise ScenarioError(
                f"vehicle.limits.{key}", "required for a torpedo given by a table of numbers"
            )
    hull_values = hull_from_table(values, where)
    actuators = TorpedoSet(
        hull="inline",
        rudder_force=numbers["rudder_force"],
        rudder_moment=numbers["rudder_moment"],
        thrust_max=float(limits.surge),  # type: ignore[arg-type]
        thrust_lag=0.0,
        rudder_max=float(limits.rudder),  # type: ignore[arg-type]
        rudder_rate=float(limits.rudder_rate),  # type: ignore[arg-type]
        rudder_lag=0.1,
        min_speed=0.5,
        length=numbers.get("length"),
        sources=("inline values",),
    )
    return actuators, hull_values


__all__ = ["PARAMETERS_SIZE", "TORPEDOES", "Torpedo", "TorpedoSet", "torpedo_from_scenario"]
