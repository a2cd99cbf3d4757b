"""The capability contract for torpedoes turning at 0.9-1.0 of the tracker's turn-rate limit.

Three REMUS 100 torpedoes fly a rotating triangle (radius R, rate w), started on the
formation with no yaw rate. The check's turn-rate demand is the rate the tracker asks for
before its limit (the course rate plus the heading loop's catch-up): a hull that starts
without yaw rate on a turn at 0.995 of the limit would catch up at 0.005 of it, and the
clipped rate it flies (0.199 of 0.2) said ok while the fleet lost 62 % of its size. The
contract (tests/capability_cases.py): never "ok" and then lost.
"""

import math
import sys
from pathlib import Path

import pytest

from shoal.scenario.load import build_scenario
from shoal.vehicles.capability import HOLDS_FRACTION

sys.path.insert(0, str(Path(__file__).parent))
from capability_cases import check_and_fly

#: The packaged torpedo's tracker limit (rad/s).
LIMIT = 0.2


def rotating_triangle(radius: float, rate: float, current: float | None = None) -> dict:
    """Three torpedoes on a cycle, started on a triangle rotating at ``rate`` rad/s."""
    phases = [2 * math.pi * k / 3 for k in range(3)]
    data = {
        "name": "rotating-triangle",
        "dimension": 2,
        "topology": {"kind": "cycle", "agents": 3},
        "formation": {
            "parameters": {"R": radius, "w": rate},
            "position": ["R*cos(w*t + 2*pi*(i-1)/3)", "R*sin(w*t + 2*pi*(i-1)/3)"],
            "velocity": ["-R*w*sin(w*t + 2*pi*(i-1)/3)", "R*w*cos(w*t + 2*pi*(i-1)/3)"],
        },
        "gains": {"K1": [-0.01, -0.2]},
        "initial": {
            "position": [[radius * math.cos(p), radius * math.sin(p)] for p in phases],
            "velocity": [
                [-radius * rate * math.sin(p), radius * rate * math.cos(p)] for p in phases
            ],
        },
        "vehicle": {"model": "torpedo", "parameters": "remus100"},
        "simulation": {"duration": 300.0, "dt": 0.05, "output_dt": 0.5},
    }
    if current is not None:
        data["environment"] = {"current": {"speed": current, "direction": 60.0}}
    return data


@pytest.mark.parametrize(
    ("radius", "share", "current"),
    [
        (6.0, 0.995, None),  # the cases: ok at 0.199 of 0.2, then 62 %, 84 %, 37 % lost
        (4.0, 0.995, None),
        (8.0, 0.9375, 0.3),
        (6.0, 0.90, None),  # 0.9-1.0 of the limit
        (6.0, 0.96, None),
    ],
)
def test_a_turn_at_the_limit_is_not_ok_or_it_holds(radius, share, current):
    data = rotating_triangle(radius, share * LIMIT, current)
    ok, reasons, _, shape, saturated = check_and_fly(build_scenario(data))
    held = shape <= HOLDS_FRACTION and saturated < 0.01
    assert held or not ok, (shape, saturated)
    if not ok:
        # the reason is the turn rate the tracker asks for, above its limit
        assert any(r.startswith("turn rate") for r in reasons), reasons
        assert any(f"at most {LIMIT:.3g} rad/s" in r for r in reasons), reasons
    if share > 0.99:
        # at the limit the hulls, started with no yaw rate, never catch up
        assert not held and not ok


def test_a_gentle_turn_is_ok_and_holds():
    """The check is not vacuous: a triangle turning at a quarter of the limit, 1.5 m/s."""
    ok, reasons, _, shape, saturated = check_and_fly(build_scenario(rotating_triangle(30.0, 0.05)))
    assert ok, reasons
    assert shape <= HOLDS_FRACTION and saturated < 0.01
