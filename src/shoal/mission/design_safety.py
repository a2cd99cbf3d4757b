"""The design's safety block: the filter a scenario's ``[safety]`` asks for, and what it guarantees.

From the table as written it resolves what the user left out (the braking a hull may count
on, the sensing range that covers the braking distance at the fleet's speeds), adds the
trackers' margin for fleets whose hulls follow references, and computes the formation's own
clearance (:mod:`shoal.certify.clearance`). It refuses a formation that does not itself
keep the separation plus the margin, or that needs more acceleration on an axis than the
filter's box leaves: there the filter could not stay out of the formation's way, and
Theorem 1's convergence would not be kept (docs/safety.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from shoal.certify.center import formation_center
from shoal.certify.clearance import (
    BarrierSlack,
    Clearance,
    formation_barrier_slack,
    formation_clearance,
)
from shoal.errors import ScenarioError
from shoal.mission.safety_messages import PacketAge, packet_age
from shoal.scenario.load import Scenario
from shoal.sim.engine import run
from shoal.sim.safety import Safety
from shoal.vehicles import IDEAL_VEHICLE
from shoal.vehicles.capability import IdealPath
from shoal.vehicles.torpedo import Torpedo
from shoal.vehicles.unicycle import Unicycle

#: A hull counts on this share of its weakest planar thrust over its mass for braking.
HULL_BRAKING_SHARE = 0.5
#: The default sensing range covers the braking distance at this multiple of the fleet's
#: largest speed (formation or start), so transients faster than the formation are covered.
SPEED_FACTOR = 2.0
#: Output times of the unfiltered run the fleet's speeds are read from.
SPEED_SAMPLES = 400


@dataclass(frozen=True)
class SafetyDesign:
    """The resolved filter and its guarantee (``shoal design --json`` ``safety``).

    Attributes
    ----------
    requested : float
        The ``distance`` asked for between vehicles (hulls) (m).
    margin : float
        What the filter keeps on top of it between the outer-loop states: twice the
        trackers' error bound for vehicles that follow references (m).
    safety : Safety
        The filter the engine runs (its distance is requested + margin).
    speed_bound : float
        The speed (m/s) every vehicle is assumed to stay under, so that a pair beyond the
        sensing range is strictly safe (checked by the simulation).
    clearance : Clearance
        The formation's own.
    slack : BarrierSlack
        The formation's barrier slack: each vehicle's row at the formation holds by this
        much when the centre does not accelerate.
    centre_acceleration : float or None
        The largest |c''| of the formation's centre from the start (m/s^2); the filter is
        idle at the formation when it stays below the slack.
    packets : PacketAge
        How old, at most, what each vehicle knows of the others is (zero by range).
    refusals : tuple of str
        Why the filter cannot leave the formation alone or keep its guarantee (each a
        design failure).
    assumptions : tuple of str
        What the guarantee rests on.
    """

    requested: float
    margin: float
    safety: Safety
    speed_bound: float
    clearance: Clearance
    slack: BarrierSlack
    centre_acceleration: float | None = None
    packets: PacketAge = field(default_factory=lambda: PacketAge(0.0, 0.0, 0.0))
    refusals: tuple[str, ...] = ()
    assumptions: tuple[str, ...] = field(default=())

    @property
    def idle_at_formation(self) -> bool | None:
        """Whether the filter leaves the formation alone (docs/safety.md).

        None without a centre, and for a filter that knows the others from packets: its
        robust rows leave less slack than this judgement counts.
        """
        if self.centre_acceleration is None or self.safety.messages:
            return None
        return bool(self.slack.slack > self.centre_acceleration)

    @property
    def guaranteed(self) -> bool:
        """Whether the guarantee of docs/safety.md is given (nothing refused)."""
        return not self.refusals

    def as_json(self) -> dict[str, Any]:
        """The ``safety`` block of ``shoal design --json`` (agents numbered from 1)."""
        c = self.clearance
        return {
            "distance": self.requested,
            "margin": self.margin,
            "filter_distance": self.safety.distance,
            "sensing": self.safety.sensing,
            "sensing_range": self.safety.sensing_range,
            "information_age": self.packets.age,
            "position_uncertainty": self.packets.position,
            "velocity_uncertainty": self.packets.velocity,
            "acceleration_limit": self.safety.acceleration_limit,
            "gain": self.safety.gain,
            "limit_command": self.safety.limit_command,
            "speed_bound": self.speed_bound,
            "formation_clearance": c.distance,
            "formation_clearance_pair": [c.pair[0] + 1, c.pair[1] + 1],
            "formation_clearance_time": c.time,
            "formation_peak_acceleration": c.peak_acceleration,
            "formation_barrier_slack": self.slack.slack if np.isfinite(self.slack.slack) else None,
            "formation_barrier_slack_pair": [self.slack.pair[0] + 1, self.slack.pair[1] + 1],
            "formation_barrier_slack_time": self.slack.time,
            "centre_peak_acceleration": self.centre_acceleration,
            "idle_at_formation": self.idle_at_formation,
            "guaranteed": self.guaranteed,
            "refusals": list(self.refusals),
            "assumptions": list(self.assumptions),
        }


def design_safety(
    scenario: Scenario,
    K1: np.ndarray,
    K2: np.ndarray | None,
    ideal: IdealPath | None = None,
    left: np.ndarray | None = None,
) -> SafetyDesign | None:
    """The safety block of a scenario's design (None without ``[safety]``).

    The fleet's speeds, for the default sensing range, are the largest of the formation's,
    the start's and those of the unfiltered fleet over ideal links (the capability check's
    ideal path when there is one, else a run of the double integrators here), times
    :data:`SPEED_FACTOR`.

    Parameters
    ----------
    scenario : Scenario
        The validated scenario.
    K1, K2 : numpy.ndarray
        The design's gains (K2 None: no run, the formation's and the start's speeds only).
    ideal : IdealPath, optional
        The capability check's ideal fleet, when it flew one.
    left : numpy.ndarray, optional
        The Laplacian's left vector u1~ (the centre's weights), when there is a spanning tree.

    Raises
    ------
    ScenarioError
        For a filter the engine cannot run (not planar; no acceleration limit for a fleet
        whose vehicles have none), or a clearance too costly to compute.
    """
    spec = scenario.safety
    if spec is None:
        return None
    if scenario.dimension != 2:
        raise ScenarioError(
            "safety", f"the filter is for planar fleets (dimension = 2), not {scenario.dimension}"
        )
    if scenario.simulation.integrator != "rk4":
        raise ScenarioError("safety", 'the filter runs with simulation.integrator = "rk4"')
    assumptions: list[str] = []
    limit = spec.acceleration_limit
    if limit is None:
        limit = _hull_braking(scenario, assumptions)
    tracking = _tracking_margin(scenario, spec.tracking_error, assumptions)
    distance = spec.distance + 2.0 * tracking
    clearance = formation_clearance(scenario.formation, scenario.simulation.duration)
    braking = 2.0 * limit
    sensing_range, speed_bound = _sensing(
        scenario, spec.sensing_range, distance, braking, clearance.peak_speed, ideal, K1, K2
    )
    assumptions += [
        f"each vehicle can brake at {limit:.4g} m/s^2 along any line, on top of what the "
        f"protocol asks"
        + (
            f" (and every command is kept within |u_x|, |u_y| <= {limit:.4g} m/s^2)"
            if spec.limit_command
            else ""
        ),
        f"every vehicle's speed stays below {speed_bound:.4g} m/s (so a pair farther apart "
        f"than the sensing range {sensing_range:.4g} m cannot close it before it is sensed)",
    ]
    safety = Safety(distance, limit, sensing_range, spec.gain, spec.limit_command, spec.sensing)
    packets = packet_age(safety, scenario.channel)
    assumptions += [
        packets.assumption(safety),
        "no pair goes uncovered: two vehicles both squeezed between closing neighbours, "
        "whose pair nobody keeps (the run counts such steps)"
        if not safety.messages
        else "every vehicle's QP is feasible (an infeasible one leaves its pairs uncovered: "
        "the run counts such steps)",
    ]
    refusals = _refusals(clearance, distance, limit, spec.limit_command)
    if packets.refusal is not None:
        refusals.append(packets.refusal)
    slack = formation_barrier_slack(
        scenario.formation,
        scenario.simulation.duration,
        distance,
        braking,
        spec.gain,
        sensing_range,
    )
    if not refusals and slack.slack <= 0:
        i, j = slack.pair
        refusals.append(
            f"the formation itself crosses the barrier: vehicles {i + 1} and {j + 1} at "
            f"t = {slack.time:.4g} s close faster than they could stop (share of gain h^3 + "
            f"dh/dt = {slack.slack:.4g} m/s^2), so the filter would change the formation"
        )
    centre = _centre_acceleration(scenario, K1, left)
    return SafetyDesign(
        requested=spec.distance,
        margin=distance - spec.distance,
        safety=safety,
        speed_bound=speed_bound,
        clearance=clearance,
        slack=slack,
        centre_acceleration=centre,
        packets=packets,
        refusals=tuple(refusals),
        assumptions=tuple(assumptions),
    )


def _sensing(
    scenario: Scenario,
    given: float | None,
    distance: float,
    braking: float,
    formation_speed: float,
    ideal: IdealPath | None,
    K1: np.ndarray,
    K2: np.ndarray | None,
) -> tuple[float, float]:
    """The sensing range and the speed bound it stands for: one from the other.

    ``formation_speed`` is the formation's peak speed (:class:`Clearance`, already sampled).
    """
    if given is None:
        start_speed = float(np.linalg.norm(scenario.initial_velocity, axis=-1).max())
        fleet_speed = _unfiltered_speed(scenario, K1, K2, ideal)
        speed_bound = SPEED_FACTOR * max(formation_speed, start_speed, fleet_speed, 1e-3)
        return distance + (2.0 * speed_bound) ** 2 / (2.0 * braking), speed_bound
    if given <= distance:
        raise ScenarioError(
            "safety.sensing_range",
            f"{given:g} m does not reach past the filter's distance {distance:g} m",
        )
    return given, 0.5 * math.sqrt(2.0 * braking * (given - distance))


def _centre_acceleration(
    scenario: Scenario, K1: np.ndarray, left: np.ndarray | None
) -> float | None:
    """The largest |c''(t)| of the formation's centre from the scenario's start (None: no tree)."""
    if left is None:
        return None
    t = np.linspace(0.0, scenario.simulation.duration, 2001)
    _, velocity = formation_center(
        t, scenario.initial_position, scenario.initial_velocity, scenario.formation, K1, left
    )
    return float(np.linalg.norm(np.gradient(velocity, t, axis=0), axis=-1).max())


def _unfiltered_speed(
    scenario: Scenario, K1: np.ndarray, K2: np.ndarray | None, ideal: IdealPath | None
) -> float:
    """The largest speed of the unfiltered double-integrator fleet over ideal links (m/s)."""
    if ideal is not None:
        return float(np.linalg.norm(ideal.velocity, axis=-1).max())
    if K2 is None:
        return 0.0
    settings = scenario.simulation
    # at most about SPEED_SAMPLES output times: the memory of a fleet's states at each
    every = max(1, round(settings.duration / settings.dt / SPEED_SAMPLES))
    result = run(
        scenario.fleet(K1, K2, IDEAL_VEHICLE),
        scenario.formation,
        duration=settings.duration,
        dt=settings.dt,
        output_dt=min(every * settings.dt, settings.duration),
    )
    speed = np.linalg.norm(result.velocity, axis=-1)
    return float(np.nanmax(speed)) if np.isfinite(speed).any() else 0.0


def _refusals(clearance: Clearance, distance: float, limit: float, limited: bool) -> list[str]:
    """The formation's own demands the filter cannot leave alone."""
    out = []
    if clearance.distance < distance:
        i, j = clearance.pair
        out.append(
            f"unsafe formation: vehicles {i + 1} and {j + 1} are {clearance.distance:.4g} m apart "
            f"in the formation at t = {clearance.time:.4g} s, below the filter's distance "
            f"{distance:.4g} m"
        )
    if limited and clearance.peak_acceleration > limit:
        out.append(
            f"the formation needs {clearance.peak_acceleration:.4g} m/s^2 on an axis, above the "
            f"safety acceleration_limit {limit:g} m/s^2"
        )
    return out


def _hull_braking(scenario: Scenario, assumptions: list[str]) -> float:
    """The braking a hull may count on: a share of its weakest planar thrust over its mass."""
    hull = scenario.hull
    if hull is None:
        raise ScenarioError(
            "safety.acceleration_limit",
            "required for vehicles without a hull (the braking each may count on, m/s^2)",
        )
    total = np.add(hull.rigid_mass, hull.added_mass)
    limit = HULL_BRAKING_SHARE * min(hull.limits[0] / total[0], hull.limits[1] / total[1])
    assumptions.append(
        f"acceleration_limit {limit:.4g} m/s^2 from the hull {hull.name}: half its weakest "
        f"planar thrust over its mass (surge {hull.limits[0]:g} N, sway {hull.limits[1]:g} N)"
    )
    return float(limit)


def _tracking_margin(scenario: Scenario, given: float | None, assumptions: list[str]) -> float:
    """The bound on each hull's distance from the reference the filter acts on (m)."""
    vehicle = scenario.vehicle
    if not isinstance(vehicle, Torpedo | Unicycle):
        if not vehicle.ideal:
            assumptions.append(
                "the hulls follow the filtered acceleration exactly (computed torque, no "
                "saturation: the capability check says whether the thrust suffices)"
            )
        return 0.0 if given is None else given
    if given is None:
        hull = scenario.hull
        given = hull.length if hull is not None and hull.length is not None else 1.0
        if isinstance(vehicle, Unicycle):
            given = vehicle.length
        assumptions.append(
            f"each hull stays within {given:g} m of its reference (tracking_error; the "
            f"tracker's bound |e(0)| + G sup|epsilon| is not known before the run, so this "
            f"is assumed and the simulation checks it)"
        )
    if isinstance(vehicle, Torpedo) and scenario.hull is not None and scenario.hull.length:
        assumptions.append(f"hull length {scenario.hull.length:g} m")
    return given


__all__ = ["SafetyDesign", "design_safety"]
