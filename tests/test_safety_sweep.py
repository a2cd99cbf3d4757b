"""Sweeps of a filtered scenario: the safety columns equal what a separate run reports."""

import math

import shoal
from shoal.output.safety_summary import safety_summary
from shoal.scenario.load import build_scenario, packaged_text
from shoal.sweep.report import outcome_of
from shoal.sweep.run_scenarios import RunScenarios
from shoal.sweep.runner import SAFETY_METRICS, _design, run_chunk
from shoal.sweep.spec import parse_sweep

#: Two starts of paper-sim2 (the second spread six times wider, so faster).
TWO_STARTS = '"initial.random" = [{ seed = 0, scale = 1.0 }, { seed = 1, scale = 6.0 }]\n'


def filtered_sweep(folder, vary, safety="", duration=20.0):
    """A sweep over paper-sim2 with a [safety] filter (D = 0.25 m, a = 2 m/s^2)."""
    base = folder / "safe.toml"
    base.write_text(
        packaged_text("paper-sim2").replace("duration = 60.0", f"duration = {duration}")
        + "\n[safety]\ndistance = 0.25\nacceleration_limit = 2.0\n"
        + safety
    )
    return parse_sweep(f'base = "{base}"\n[vary]\n{vary}', folder=folder)


def test_safety_columns_equal_separate_runs(tmp_path):
    sweep = filtered_sweep(
        tmp_path,
        '"safety.distance" = [0.2, 0.25]\n"safety.gain" = [1.0, 3.0]\n',
        "sensing_range = 30.0\n",
    )
    rows = run_chunk(sweep.base_data, list(enumerate(sweep.runs)))
    assert len(rows) == 4
    for k, row in enumerate(rows):
        assert row["status"] == "ok"
        ds = shoal.simulate(build_scenario(sweep.scenario_data(k)))
        want = safety_summary(ds, True)
        assert row["safety_violations"] == want["violations"] == 0
        assert math.isclose(row["safety_active_fraction"], want["active_fraction"], rel_tol=1e-12)
        assert row["safety_infeasible_steps"] == want["infeasible_steps"]
        assert row["safety_active_fraction"] > 0  # the filter acted in every run
    outcome = outcome_of(sweep, [rows], 1, 1.0, 1)
    assert outcome.columns[-len(SAFETY_METRICS) :] == list(SAFETY_METRICS)


def test_a_sweep_without_safety_has_no_safety_columns():
    sweep = parse_sweep('base = "paper-sim1"\n[vary]\n"formation.parameters.r" = [6.0, 7.0]\n')
    rows = run_chunk(sweep.base_data, list(enumerate(sweep.runs)))
    outcome = outcome_of(sweep, [rows], 1, 1.0, 1)
    assert not set(SAFETY_METRICS) & set(outcome.columns)


def test_runs_from_other_starts_get_their_own_filter(tmp_path):
    # the filter's default sensing range is judged from the start's speeds: runs of a sweep
    # over initial states each get their own (the design cache must not share the first's),
    # and each run's columns are what a separate run of it reports
    sweep = filtered_sweep(tmp_path, TWO_STARTS.replace("seed = 1", "seed = 0"), duration=10.0)
    ranges = []
    scenarios, designs = RunScenarios(sweep.base_data, {}), {}  # as a chunk builds them
    for k in range(2):
        ranges.append(
            shoal.design(build_scenario(sweep.scenario_data(k))).safety.safety.sensing_range
        )
        shared = _design(scenarios.build(sweep.runs[k]), designs)
        assert shared.safety.safety.sensing_range == ranges[-1]
    assert ranges[1] > 1.2 * ranges[0]  # faster starts, a longer reach (measured 106 and 76 m)
    rows = run_chunk(sweep.base_data, list(enumerate(sweep.runs)))
    for k, row in enumerate(rows):
        want = safety_summary(shoal.simulate(build_scenario(sweep.scenario_data(k))), True)
        assert math.isclose(row["safety_active_fraction"], want["active_fraction"], rel_tol=1e-12)
        assert row["safety_infeasible_steps"] == want["infeasible_steps"]


def test_runs_with_a_given_sensing_range_share_one_design(tmp_path):
    # a given sensing_range leaves nothing of the filter to the start: one design a chunk
    sweep = filtered_sweep(tmp_path, TWO_STARTS, "sensing_range = 90.0\n")
    scenarios, designs = RunScenarios(sweep.base_data, {}), {}
    first, second = (_design(scenarios.build(values), designs) for values in sweep.runs)
    assert first is second and first.safety.safety.sensing_range == 90.0
