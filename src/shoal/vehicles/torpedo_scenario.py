"""The ``[vehicle] model = "torpedo"`` table: its options, its limits and loop settings, checked and built.

A packaged torpedo by name (``parameters = "remus100"``) or a table of its own numbers; every
key is validated before a :class:`~shoal.vehicles.torpedo.Torpedo` is built.
"""

from __future__ import annotations

import math
from dataclasses import replace

from pydantic import BaseModel, Field

from shoal.errors import ScenarioError
from shoal.options import STRICT, validated
from shoal.vehicles.auv_scenario import (
    MAX_FORCE,
    MAX_GAIN,
    MAX_LAG,
    MAX_RATE,
    MAX_SPEED,
    UncertaintySpec,
)
from shoal.vehicles.base import BuildContext
from shoal.vehicles.currents import current_from
from shoal.vehicles.hull_fleet import (
    checked_plant,
    initial_headings,
    require_plane,
)
from shoal.vehicles.hulls import Hull, hull, hull_from_table
from shoal.vehicles.torpedo import Torpedo
from shoal.vehicles.torpedo_sets import TORPEDOES, TorpedoSet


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
