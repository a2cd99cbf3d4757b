"""The capability check held to its contract on a matrix of 40 cases (issue 13).

Five missions (the paper's three corrected simulations, the first slowed 6.5 times, and the
REMUS 100 survey) by eight
fleets (REMUS 100 fully actuated with and without limits, in still water and in a 0.3 m/s
current with and without feed-forward; CyberShip II under its limits; the REMUS 100 torpedo
in still water and in the current with and without feed-forward). No case may be "ok" and
then lose the formation in the limited simulation; the README's table is this matrix.
"""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from capability_cases import FLEETS, MISSIONS, run_case


@pytest.mark.parametrize("mission", MISSIONS)
def test_no_case_is_ok_and_then_lost(mission):
    outcomes = [run_case(mission, fleet) for fleet, _, _ in FLEETS]
    broken = [o for o in outcomes if not o.contract_holds]
    assert not broken, [(o.fleet, o.shape, o.saturation) for o in broken]
    # the check is not vacuous: where it says ok the fleet holds, and the survey (built to
    # fit) is ok for every torpedo fleet
    for o in outcomes:
        if o.ok:
            assert o.held
    if mission == "survey-remus100":
        assert all(o.ok for o in outcomes if o.fleet.startswith("torpedo"))
        assert sum(o.ok for o in outcomes) >= 5
    elif "slower" in mission:
        # slowed to fit: the fully actuated REMUS 100 is ok (also under its limits), the
        # torpedoes still start below the rudder's minimum speed
        ok = {o.fleet for o in outcomes if o.ok}
        assert {"REMUS 100, full actuation", "REMUS 100, limits"} <= ok
        assert not any(o.ok for o in outcomes if o.fleet.startswith("torpedo"))
    else:
        # the paper's formations exceed every hull here (speed, rudder or the transient)
        assert not any(o.ok for o in outcomes)
        assert all(o.reasons for o in outcomes)
