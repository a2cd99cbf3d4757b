"""A sweep chunk's scenarios built from their own tables alone equal the full build."""

import tomllib

import numpy as np
import pytest

from shoal.errors import ScenarioError
from shoal.scenario.load import build_scenario, packaged_text
from shoal.sweep.run_scenarios import RunScenarios
from shoal.sweep.spec import apply_values

BASE = tomllib.loads(packaged_text("paper-sim2"))

RUNS = [
    {"initial.random.seed": 3},
    {"initial.random.seed": 4, "initial.random.scale": 7.5},
    {"initial.random.seed": 5, "initial.random.scale_by_index": True},
    {"initial.position": np.arange(10.0).reshape(5, 2).tolist()},
    {"initial.velocity": np.ones((5, 2)).tolist(), "initial.position": np.zeros((5, 2)).tolist()},
    {"initial.random.seed": 6, "gains.K2": [0.7, 1.3]},
    {"gains.K1": [-0.5, -1.0]},
]


def test_initial_and_gains_runs_are_the_scenarios_a_full_build_makes():
    # after the chunk's first run, a run that changes only initial.* and gains.* keys is
    # the template with its own states and gains: every field equal to build_scenario's
    # of the same data
    scenarios = RunScenarios(BASE, {})
    built = [scenarios.build(values) for values in RUNS]
    assert all(sc.topology is built[0].topology for sc in built)  # the template's, shared
    for values, sc in zip(RUNS, built, strict=True):
        want = build_scenario(apply_values(BASE, values))
        np.testing.assert_array_equal(sc.initial_position, want.initial_position)
        np.testing.assert_array_equal(sc.initial_velocity, want.initial_velocity)
        np.testing.assert_array_equal(sc.gains.K1, want.gains.K1)
        assert (sc.gains.K2 is None) == (want.gains.K2 is None)
        np.testing.assert_array_equal(sc.gains.K2, want.gains.K2)
        assert sc.gains.K1_source == want.gains.K1_source
        assert sc.simulation == want.simulation
        assert sc.channel == want.channel and sc.safety == want.safety


@pytest.mark.parametrize(
    "values",
    [
        {"initial.random.seed": -1},
        {"initial.random.scale": 0.0},
        {"initial.position": [[0.0, 1.0]]},
        {"initial.random.sed": 1},
        {"gains.K2": [0.5]},
        {"gains.K1": [-1.0, -1.0], "gains.center_modes": [-1.0, -2.0]},
    ],
)
def test_a_bad_value_fails_as_the_full_build_does(values):
    scenarios = RunScenarios(BASE, {})
    scenarios.build({"initial.random.seed": 1})  # the template
    with pytest.raises(ScenarioError) as fast:
        scenarios.build(values)
    with pytest.raises(ScenarioError) as full:
        build_scenario(apply_values(BASE, values))
    assert str(fast.value) == str(full.value)


def test_a_run_that_changes_another_key_is_built_in_full():
    scenarios = RunScenarios(BASE, {})
    scenarios.build({"initial.random.seed": 1})
    other = scenarios.build({"initial.random.seed": 2, "simulation.duration": 5.0})
    assert other.simulation.duration == 5.0
    assert scenarios.build({"initial.random.seed": 2}).simulation.duration == 60.0
