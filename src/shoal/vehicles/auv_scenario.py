"""The ``[vehicle]`` table of a 3-DOF AUV fleet (``model = "auv3dof"``) and its builder."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field

from shoal.errors import ScenarioError
from shoal.options import STRICT, validated
from shoal.vehicles.auv3dof import AUV3DOF
from shoal.vehicles.base import BuildContext
from shoal.vehicles.currents import current_from
from shoal.vehicles.hull_fleet import checked_plant, initial_headings, require_plane
from shoal.vehicles.hulls import hull, hull_from_table

#: The largest inner-loop gain or natural frequency (1/s): a loop faster than 1 kHz is no
#: vehicle's, and gains near 1e308 overflow the first product.
MAX_GAIN = 1e3
#: The largest turn or rudder rate (rad/s).
MAX_RATE = 100.0
#: The largest actuator limit (N, N m): far past any AUV's thrusters, and small enough that
#: the figures' limit lines and the saturation's arithmetic stay finite.
MAX_FORCE = 1e9
#: The smallest plant scale factor (and 1 / it the largest): a plant a thousand times
#: heavier or lighter than the model is no uncertainty but another vehicle.
MIN_SCALE = 1e-3
#: The longest actuator lag (s) and the highest speed floor (m/s).
MAX_LAG, MAX_SPEED = 1e4, 100.0


class InnerLoopSpec(BaseModel):
    """``vehicle.inner_loop``: the heading loop of the computed-torque inner loop."""

    model_config = STRICT
    heading_natural_frequency: float = Field(default=1.0, gt=0, le=MAX_GAIN, allow_inf_nan=False)
    heading_damping: float = Field(default=1.0, gt=0, le=MAX_GAIN, allow_inf_nan=False)
    max_turn_rate: float = Field(default=0.5, gt=0, le=MAX_RATE, allow_inf_nan=False)


class LimitsSpec(BaseModel):
    """``vehicle.limits``: actuator limits per channel (N, N, N m)."""

    model_config = STRICT
    surge: float = Field(gt=0, le=MAX_FORCE, allow_inf_nan=False)
    sway: float = Field(gt=0, le=MAX_FORCE, allow_inf_nan=False)
    yaw: float = Field(gt=0, le=MAX_FORCE, allow_inf_nan=False)


class UncertaintySpec(BaseModel):
    """``vehicle.uncertainty``: scale factors applied to the plant only."""

    model_config = STRICT
    mass: float = Field(default=1.0, ge=MIN_SCALE, le=1 / MIN_SCALE, allow_inf_nan=False)
    added_mass: float = Field(default=1.0, ge=MIN_SCALE, le=1 / MIN_SCALE, allow_inf_nan=False)
    damping: float = Field(default=1.0, ge=MIN_SCALE, le=1 / MIN_SCALE, allow_inf_nan=False)


class FixedHeadingSpec(BaseModel):
    """``vehicle.heading = { fixed = RADIANS }``."""

    model_config = STRICT
    fixed: float = Field(ge=-1e6, le=1e6, allow_inf_nan=False)


class AUVOptions(BaseModel):
    """``[vehicle]`` with ``model = "auv3dof"`` (the ``model`` key taken out)."""

    model_config = STRICT
    parameters: str | dict[str, float | dict[str, float]] | None = None
    heading: Literal["course"] | FixedHeadingSpec = "course"
    inner_loop: InnerLoopSpec = Field(default_factory=InnerLoopSpec)
    limits: LimitsSpec | None = None
    uncertainty: UncertaintySpec = Field(default_factory=UncertaintySpec)
    initial_heading: list[float] | None = None


def auv_from_scenario(options: dict, context: BuildContext) -> AUV3DOF:
    """Build a 3-DOF AUV fleet's model from its ``[vehicle]`` table and ``[environment]``.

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
    spec = validated(AUVOptions, options, "vehicle")
    require_plane(context.dimension, "the 3-DOF AUV")
    if spec.parameters is None:
        raise ScenarioError(
            "vehicle.parameters",
            "required for model = 'auv3dof' (remus100, cybership2, diag185, or a table)",
        )
    if isinstance(spec.parameters, str):
        nominal = hull(spec.parameters)
    else:
        nominal = hull_from_table(dict(spec.parameters), "vehicle.parameters")
    plant = checked_plant(nominal, spec.uncertainty)
    heading: str | float = "course" if spec.heading == "course" else spec.heading.fixed  # type: ignore[union-attr]
    initial = initial_headings(spec.initial_heading, context.n_agents)
    current = current_from(context.environment, context.duration)
    limits = None if spec.limits is None else (spec.limits.surge, spec.limits.sway, spec.limits.yaw)
    loop = spec.inner_loop
    return AUV3DOF(
        plant=plant,
        controller=nominal,
        heading=heading,
        heading_natural_frequency=loop.heading_natural_frequency,
        heading_damping=loop.heading_damping,
        max_turn_rate=loop.max_turn_rate,
        limits=limits,
        current=current,
        feedforward=context.environment.current_feedforward,
        initial_heading=initial,
    )
