"""The capability contract's matrix: hulls x limits x currents x missions.

The contract (docs/vehicles.md): when ``shoal design`` says the fleet's capability is ok,
the limited simulation holds the formation (its shape error from the window's start stays
within HOLDS_FRACTION of the formation's size, and fewer than 1 % of the vehicle samples
have an actuator at its limit); when the simulation loses the formation, the check did not
say ok. Run as a script, it prints the matrix as the README's Markdown table.
"""

from __future__ import annotations

import sys
import tomllib
import warnings
from dataclasses import dataclass
from typing import Any

import shoal
from shoal.mission.fit import time_scaled
from shoal.output.metrics import saturation_fraction, shape_fraction
from shoal.scenario.load import build_scenario, packaged_text
from shoal.vehicles.capability import HOLDS_FRACTION

#: Saturation allowed after the window's start when the check said ok.
SATURATION_ALLOWED = 0.01

_REMUS = {"model": "auv3dof", "parameters": "remus100"}
_REMUS_LIMITS = {**_REMUS, "limits": {"surge": 40.0, "sway": 40.0, "yaw": 10.0}}
_SHIP_LIMITS = {
    "model": "auv3dof",
    "parameters": "cybership2",
    "limits": {"surge": 2.0, "sway": 1.5, "yaw": 1.5},
}
_TORPEDO = {"model": "torpedo", "parameters": "remus100"}
_CURRENT = {"current": {"speed": 0.3, "direction": 60.0}}
_FEEDFORWARD = {**_CURRENT, "current_feedforward": True}

#: (label, vehicle table, environment table) of each fleet.
FLEETS: tuple[tuple[str, dict[str, Any], dict[str, Any]], ...] = (
    ("REMUS 100, full actuation", _REMUS, {}),
    ("REMUS 100, limits", _REMUS_LIMITS, {}),
    ("REMUS 100, limits, current", _REMUS_LIMITS, _CURRENT),
    ("REMUS 100, limits, current + ff", _REMUS_LIMITS, _FEEDFORWARD),
    ("CyberShip II, limits", _SHIP_LIMITS, {}),
    ("torpedo REMUS 100", _TORPEDO, {}),
    ("torpedo REMUS 100, current", _TORPEDO, _CURRENT),
    ("torpedo REMUS 100, current + ff", _TORPEDO, _FEEDFORWARD),
)
#: The missions: label -> (packaged scenario, slow-down of its time scale or None). Slowed
#: 6.5 times, paper-sim1 fits the fully actuated REMUS 100 under its limits (``shoal design
#: --fit`` finds 3.39) and still starts the torpedoes too slowly to steer.
MISSIONS: dict[str, tuple[str, float | None]] = {
    "paper-sim1": ("paper-sim1", None),
    "paper-sim1 x6.5 slower": ("paper-sim1", 6.5),
    "paper-sim2": ("paper-sim2", None),
    "paper-sim3": ("paper-sim3", None),
    "survey-remus100": ("survey-remus100", None),
}


@dataclass(frozen=True)
class Outcome:
    """One case: what the check said and what the limited simulation did."""

    mission: str
    fleet: str
    ok: bool
    reasons: tuple[str, ...]
    window_start: float
    shape: float
    saturation: float

    @property
    def held(self) -> bool:
        """The formation held: shape within the tolerance, saturation under 1 %."""
        return self.shape <= HOLDS_FRACTION and self.saturation < SATURATION_ALLOWED

    @property
    def contract_holds(self) -> bool:
        """Not ok-and-lost."""
        return not (self.ok and not self.held)


def scenario_of(mission: str, fleet: str) -> Any:
    """The mission flown by the fleet, in the fleet's water (the survey's own current too)."""
    _, vehicle, environment = next(f for f in FLEETS if f[0] == fleet)
    base, slow = MISSIONS[mission]
    data = tomllib.loads(packaged_text(base))
    data["vehicle"] = dict(vehicle)
    data["environment"] = dict(environment)  # still water unless the fleet has a current
    data.setdefault("simulation", {})["dt"] = min(data["simulation"].get("dt", 0.05), 0.05)
    if slow is not None:
        scenario = build_scenario(data)
        data = time_scaled(data, scenario, shoal.design(scenario), slow)
    return build_scenario(data)


def check_and_fly(sc: Any) -> tuple[bool, tuple[str, ...], float, float, float]:
    """The check's verdict and reasons, its window's start, and the limited simulation's
    shape error and saturation from that start."""
    cert = shoal.design(sc)
    cap = cert.capability
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds = shoal.simulate(sc, certificate=cert)
    start = cap.window_start
    return (
        cap.ok,
        tuple(cap.warnings()),
        start,
        shape_fraction(ds, start),
        saturation_fraction(ds, start),
    )


def run_case(mission: str, fleet: str) -> Outcome:
    """Design and simulate one case."""
    return Outcome(mission, fleet, *check_and_fly(scenario_of(mission, fleet)))


def markdown(outcomes: list[Outcome]) -> str:
    """The matrix as a Markdown table."""
    lines = [
        "| mission | fleet | check | first reason | shape / size | saturated | contract |",
        "|---|---|---|---|---|---|---|",
    ]
    for o in outcomes:
        reason = o.reasons[0].split(":")[0] if o.reasons else ""
        lines.append(
            f"| {o.mission} | {o.fleet} | {'ok' if o.ok else 'exceeds'} | {reason} | "
            f"{o.shape:.3g} | {100 * o.saturation:.1f} % | "
            f"{'holds' if o.contract_holds else 'BROKEN'} |"
        )
    return "\n".join(lines)


if __name__ == "__main__":
    results = [run_case(m, f[0]) for m in MISSIONS for f in FLEETS]
    print(markdown(results))
    sys.exit(0 if all(o.contract_holds for o in results) else 1)
