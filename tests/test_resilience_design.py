"""The design's resilience block and re-forming after a loss, from scenario files."""

import json
import subprocess
import sys

import numpy as np
import pytest

import shoal
from shoal.certify.resilience import GRAPH_PASS_BUDGET, SPECTRUM_AGENTS, single_loss_visits
from shoal.graph import families
from shoal.scenario.load import packaged_text, parse_scenario

SHOAL = [sys.executable, "-m", "shoal.cli"]


def test_the_paper_cycle_has_no_critical_vehicle_and_tolerates_one_loss():
    proc = subprocess.run(
        [*SHOAL, "design", "paper-sim1", "--json"], capture_output=True, text=True, timeout=300
    )
    block = json.loads(proc.stdout)["resilience"]
    assert block["critical_vehicles"] == [] and block["critical_links"] == []
    assert block["loss_tolerance"] == 2  # two non-adjacent losses split the ring
    # losing vehicle k leaves k + 1 hearing nobody: the only root, the centre's whole weight
    for loss in block["vehicle_losses"]:
        root = loss["vehicle"] % 5 + 1
        assert loss["roots"] == [root] and loss["stable"] is True
        assert loss["centre_weights"] == [1.0 if a == root else 0.0 for a in range(1, 6)]


def test_the_design_predicts_the_centre_the_run_measures_after_a_loss():
    # the design flies the ideal fleet to the event and restarts Lemma 5 there; the run
    # of the same double integrators measures the centre of the vehicles left
    sc = parse_scenario(packaged_text("paper-sim2") + "\n[[events]]\ntime = 20.0\nlose = 3\n")
    cert = shoal.design(sc)
    verdict = cert.resilience.events[0]
    assert verdict.spanning_tree and verdict.stable and verdict.roots == (3,)
    ds = shoal.simulate(sc, certificate=cert)
    t = ds["time"].values
    at = int(np.searchsorted(t, 20.0))
    measured = ds["position"].values[at, 3] - ds["formation_position"].values[at, 3]
    np.testing.assert_allclose(verdict.centre_at_event[0], measured, atol=1e-9)
    offset = ds["position"].values[-1] - ds["formation_position"].values[-1]
    np.testing.assert_allclose(
        verdict.centre_at_end[0], offset[[0, 1, 3, 4]].mean(axis=0), atol=1e-7
    )


def test_a_large_fleet_is_judged_within_its_bounds():
    topology = families.random(1500, 3.0, seed=2)
    assert single_loss_visits(topology) > GRAPH_PASS_BUDGET
    formation = shoal.formation_from_expressions(1500, ["0", "0"])
    rng = np.random.default_rng(1)
    sc = shoal.make_scenario(
        "large",
        topology,
        formation,
        rng.uniform(-1, 1, (1500, 2)),
        np.zeros((1500, 2)),
        duration=1.0,
        dt=0.1,
    )
    block = shoal.design(sc, capability=False).resilience.as_json()
    assert block["vehicle_losses"] is None and block["critical_vehicles"] is None
    assert any("single losses not judged" in note for note in block["notes"])
    assert any(f"past {SPECTRUM_AGENTS} agents" in note for note in block["notes"])


def _distances(points):
    d = np.linalg.norm(points[:, None] - points[None], axis=-1)
    return np.sort(d[np.triu_indices(len(points), 1)])


@pytest.mark.parametrize("reform", ["keep-slots", "close-gaps"])
def test_the_fleet_left_keeps_its_slots_or_closes_the_gap(reform):
    # paper-sim1's offsets r (cos a_i - 1, sin a_i) sign(...), a_i = w t + 2 pi (i - 1)/N,
    # have one sign for all at t = 60 s: a regular N-gon of radius r = 7. Losing vehicle 3
    # leaves four pentagon vertices (keep-slots) or, built again for N = 4, a square
    # (close-gaps): the vehicles' distances are the polygon's
    sc = parse_scenario(
        packaged_text("paper-sim1") + f'\n[[events]]\ntime = 20.0\nlose = 3\nreform = "{reform}"\n'
    )
    cert = shoal.design(sc)
    assert cert.ok, cert.failures
    ds = shoal.simulate(sc, certificate=cert)
    assert ds["formation_error"].values[-1] < 1e-8
    left = ds["position"].values[-1][[0, 1, 3, 4]]
    k = np.array([0, 1, 3, 4]) if reform == "keep-slots" else np.arange(4)
    corners = 7.0 * np.exp(2j * np.pi * k / (5 if reform == "keep-slots" else 4))
    expected = _distances(np.column_stack([corners.real, corners.imag]))
    np.testing.assert_allclose(_distances(left), expected, atol=1e-7)


def test_close_gaps_refuses_per_agent_parameters_and_reform_without_a_loss():
    text = packaged_text("paper-sim1").replace("r = 7.0", "r = [7.0, 7.0, 7.0, 7.0, 7.0]")
    assert text != packaged_text("paper-sim1")
    with pytest.raises(shoal.ScenarioError, match="per-agent parameters"):
        parse_scenario(text + '\n[[events]]\ntime = 20.0\nlose = 3\nreform = "close-gaps"\n')
    with pytest.raises(shoal.ScenarioError, match="reform goes with lose"):
        parse_scenario(
            packaged_text("paper-sim1")
            + '\n[[events]]\ntime = 9.0\ncut = [1, 2]\nreform = "close-gaps"\n'
        )


def test_make_scenario_takes_events_and_refuses_close_gaps():
    formation = shoal.formation_from_expressions(5, ["0", "0"])
    args = ("made", families.cycle(5), formation, np.eye(5, 2), np.zeros((5, 2)))
    sc = shoal.make_scenario(*args, duration=10.0, events=[{"time": 5.0, "lose": 3}])
    assert sc.events.events[0].vehicle == 2
    with pytest.raises(shoal.ScenarioError, match=r"events\[0\]\.reform"):
        shoal.make_scenario(
            *args, duration=10.0, events=[{"time": 5.0, "lose": 3, "reform": "close-gaps"}]
        )
    with pytest.raises(shoal.ScenarioError, match=r"events\[0\]\.lose"):
        shoal.make_scenario(*args, duration=10.0, events=[{"time": 5.0, "lose": 7}])
