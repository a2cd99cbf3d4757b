"""Design to the envelope: the slower or smaller formation that a fleet's hulls can fly.

When the capability check (:mod:`shoal.vehicles.capability`) finds a demand beyond a hull's
limits, two changes of the scenario may fit it:

- a slow-down of its time scale by a factor s: m(t) -> m(t / s), the velocities / s, the
  gains K1 -> (k11 / s^2, k12 / s) and K2 -> (k21 / s^2, k22 / s), the initial velocities
  / s and the duration * s. The ideal fleet then flies exactly the same paths s times
  slower: speeds fall by s, accelerations and forces of inertia by s^2, turn rates by s;
- a scale of its size by a: positions, velocities and the initial state * a, the gains
  kept. The paths scale by a (speeds and accelerations by a, turn rates unchanged).

The smallest change that fits is found by a search over the factor (each candidate is
designed and checked), refined by bisection to 2 %. A current or a channel is not scaled:
the check of each candidate includes them as they are.
"""

from __future__ import annotations

import copy
import re
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from shoal.errors import ScenarioError
from shoal.mission.design import design
from shoal.mission.design_result import Design
from shoal.scenario.load import Scenario, build_scenario

#: The largest slow-down searched (1.25^20) and the largest change of size (1.25^15 either way).
LARGEST_SLOW_DOWN = 1.25**20
LARGEST_RESIZE = 1.25**15
#: Bisection steps in log scale (to 2 % of the factor).
REFINE_STEPS = 8

_TIME = re.compile(r"\bt\b")


@dataclass(frozen=True)
class Fit:
    """The smallest slow-down and size scale at which every demand fits.

    Attributes
    ----------
    worst : tuple (str, float)
        The demand furthest over its limit and by what factor (peak / limit; limit / peak
        for a floor).
    time_factor, size_factor : float or None
        None when no factor in the searched range fits.
    """

    worst: tuple[str, float]
    time_factor: float | None
    size_factor: float | None

    def as_json(self) -> dict[str, Any]:
        """The fit as plain JSON values."""
        return {
            "worst_demand": self.worst[0],
            "over_by": self.worst[1],
            "time_factor": self.time_factor,
            "size_factor": self.size_factor,
        }

    def describe(self) -> str:
        """One line for the terminal."""
        name, ratio = self.worst
        if np.isfinite(ratio):
            parts = [f"the worst demand, {name}, is {ratio:.3g} times what the vehicle delivers"]
        else:
            parts = [f"the worst demand: {name}"]
        if self.time_factor is not None:
            parts.append(f"it fits {self.time_factor:.3g} times slower")
        if self.size_factor is not None:
            parts.append(f"or at {self.size_factor:.3g} times the size")
        if self.time_factor is None and self.size_factor is None:
            parts.append("no slow-down (up to 87 times) nor size scale fits")
        return "; ".join(parts) + ("; --fit writes the slowed scenario" if self.time_factor else "")


def _formation(data: dict[str, Any]) -> dict[str, Any]:
    formation = data.get("formation", {})
    if formation.get("shape") is not None or formation.get("position") is None:
        raise ScenarioError(
            "formation", "design to the envelope rescales expression formations only (no shape)"
        )
    return formation


def time_scaled(
    data: dict[str, Any], scenario: Scenario, cert: Design, s: float, step_too: bool = False
) -> dict[str, Any]:
    """The scenario's TOML values with its time scale slowed by ``s`` (module docstring).

    Parameters
    ----------
    data : dict
        The scenario as parsed TOML.
    scenario : Scenario
        The same, built (its initial state).
    cert : Design
        Its certificate (the gains K1, K2).
    s : float
        The slow-down factor (> 0).
    step_too : bool
        Scale the step dt too: the ideal fleet's steps then fall where they did (what the
        search checks, at the same cost for any s); the scenario written keeps dt, which
        the hulls' own loops need.
    """
    out = copy.deepcopy(data)
    formation = _formation(out)
    formation["position"] = [_TIME.sub(f"(t/{s!r})", e) for e in formation["position"]]
    if formation.get("velocity") is not None:
        formation["velocity"] = [
            f"({_TIME.sub(f'(t/{s!r})', e)})/{s!r}" for e in formation["velocity"]
        ]
    k1, k2 = np.asarray(cert.K1, float), np.asarray(cert.K2, float)
    out["gains"] = {
        "K1": [float(k1[0] / s**2), float(k1[1] / s)],
        "K2": [float(k2[0] / s**2), float(k2[1] / s)],
    }
    out["initial"] = {
        "position": scenario.initial_position.tolist(),
        "velocity": (scenario.initial_velocity / s).tolist(),
    }
    sim = out.setdefault("simulation", {})
    settings = scenario.simulation
    dt = settings.dt * s if step_too else settings.dt
    sim["dt"] = dt
    sim["duration"] = dt * max(1, round(settings.duration * s / dt))
    sim["output_dt"] = dt * max(1, round(settings.output_dt * s / dt))
    return out


def size_scaled(data: dict[str, Any], scenario: Scenario, a: float) -> dict[str, Any]:
    """The scenario's TOML values with its formation and initial state scaled by ``a``.

    Parameters
    ----------
    data : dict
        The scenario as parsed TOML.
    scenario : Scenario
        The same, built (its initial state).
    a : float
        The size factor (> 0).
    """
    out = copy.deepcopy(data)
    formation = _formation(out)
    for key in ("position", "velocity"):
        if formation.get(key) is not None:
            formation[key] = [f"{a!r}*({e})" for e in formation[key]]
    out["initial"] = {
        "position": (a * scenario.initial_position).tolist(),
        "velocity": (a * scenario.initial_velocity).tolist(),
    }
    return out


def fits(data: dict[str, Any]) -> bool:
    """Whether the scenario's capability check says ok.

    Parameters
    ----------
    data : dict
        A scenario as parsed TOML.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cap = design(build_scenario(data)).capability
    return cap is not None and cap.ok


def _search(check: Callable[[float], bool], extreme: float) -> float | None:
    """The factor nearest 1 that fits, between 1 and ``extreme``, or None.

    The demands grow or shrink steadily with the factor, so the extreme is tried first
    (when it does not fit, nothing between does) and the bracket [1, extreme] is then
    halved in log scale REFINE_STEPS times (to 2 % for a factor of 87).
    """
    if not check(extreme):
        return None
    lo, hi = 1.0, extreme
    for _ in range(REFINE_STEPS):
        mid = float(np.sqrt(lo * hi))
        lo, hi = (lo, mid) if check(mid) else (mid, hi)
    return hi


def worst_demand(cert: Design) -> tuple[str, float]:
    """The demand furthest over its limit, and the factor it is over by.

    Parameters
    ----------
    cert : Design
        A certificate with a capability check.
    """
    worst = ("", 1.0)
    for d in cert.capability.demands if cert.capability is not None else ():
        values = [v for v in (d.peak, d.transient) if v is not None]
        if not values or not np.isfinite(d.limit):
            continue
        if d.floor:
            low = min(float(v.min()) for v in values)
            ratio = d.limit / low if low > 0 else np.inf
        else:
            high = max(float(v.max()) for v in values)
            ratio = high / d.limit if d.limit > 0 else (np.inf if high > 0 else 1.0)
        if ratio > worst[1]:
            worst = (d.name, float(ratio))
    return worst


def fit_envelope(data: dict[str, Any], scenario: Scenario, cert: Design) -> Fit:
    """Search the slow-down and the size scale at which the fleet's hulls fit the formation.

    Parameters
    ----------
    data : dict
        The scenario as parsed TOML.
    scenario : Scenario
        The same, built.
    cert : Design
        Its certificate, whose capability check failed.
    """
    _formation(data)
    failing = [d for d in cert.capability.demands if not d.ok] if cert.capability else []
    if any(d.limit == 0.0 and not d.floor for d in failing):
        # a demand that no scaling changes (limits in a current the loop does not know)
        return Fit(worst_demand(cert), None, None)
    time_factor = None
    if not any(d.floor for d in failing):  # slower never lifts a speed, nor moves a hull away
        time_factor = _search(
            lambda s: fits(time_scaled(data, scenario, cert, s, True)), LARGEST_SLOW_DOWN
        )

    def size_fits(a: float) -> bool:
        return fits(size_scaled(data, scenario, a))

    # a demand over its limit asks for a smaller formation, one under its floor (the
    # rudder's minimum speed, the separation) for a larger one
    extremes = []
    if any(not d.floor for d in failing):
        extremes.append(1.0 / LARGEST_RESIZE)
    if any(d.floor for d in failing):
        extremes.append(LARGEST_RESIZE)
    found = [a for a in (_search(size_fits, x) for x in extremes) if a is not None]
    size_factor = min(found, key=lambda a: abs(np.log(a))) if found else None
    if time_factor is not None:  # 4 digits, rounded away from 1 (towards what fits)
        time_factor = _away_from_one(time_factor)
    if size_factor is not None:
        size_factor = _away_from_one(size_factor)
    return Fit(worst_demand(cert), time_factor, size_factor)


def _away_from_one(factor: float) -> float:
    """``factor`` to four significant digits, rounded away from 1."""
    digits = 3 - int(np.floor(np.log10(factor)))
    scale = 10.0**digits
    rounded = (np.ceil if factor > 1 else np.floor)(factor * scale) / scale
    return float(rounded)
