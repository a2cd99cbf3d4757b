"""Sweeps of a filtered scenario: the safety columns equal what a separate run reports."""

import math

import shoal
from shoal.output.safety_summary import safety_summary
from shoal.scenario.load import build_scenario, packaged_text
from shoal.sweep.report import outcome_of
from shoal.sweep.runner import SAFETY_METRICS, run_chunk
from shoal.sweep.spec import parse_sweep


def test_safety_columns_equal_separate_runs(tmp_path):
    base = tmp_path / "safe.toml"
    base.write_text(
        packaged_text("paper-sim2").replace("duration = 60.0", "duration = 20.0")
        + "\n[safety]\ndistance = 0.25\nacceleration_limit = 2.0\nsensing_range = 30.0\n"
    )
    sweep = parse_sweep(
        f'base = "{base}"\n[vary]\n"safety.distance" = [0.2, 0.25]\n"safety.gain" = [1.0, 3.0]\n',
        folder=tmp_path,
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
