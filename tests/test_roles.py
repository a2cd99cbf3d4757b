"""Metrics, figures and the sweep find a vehicle's variables by their declared role, never
by name (issue 11): renaming the variables of an AUV result changes nothing downstream."""

import numpy as np

import shoal
from shoal import roles
from shoal.output import figure_files, force_plots, metrics, plots
from shoal.scenario.load import packaged_text, parse_scenario

LIMITED_REMUS = (
    '\n[vehicle]\nmodel = "auv3dof"\nparameters = "remus100"\n'
    "limits = { surge = 40.0, sway = 40.0, yaw = 10.0 }\n"
)


def test_renamed_variables_give_the_same_summary_and_figures(tmp_path):
    text = packaged_text("paper-sim1").replace("duration = 60.0", "duration = 20.0")
    ds = shoal.simulate(parse_scenario(text + LIMITED_REMUS))
    assert roles.in_dataset(ds, roles.ACTUATOR) == "force"
    want = metrics.summary(ds)
    assert want["saturation_time"]["sway"] > 1.0  # the limits were reached
    renamed = ds.rename(
        {"force": "thrust", "saturated": "at_limit", "body_velocity": "nu", "heading": "psi"}
    )
    got = metrics.summary(renamed)
    for key in ("saturation_time", "saturation_fraction", "energy", "peak_force"):
        assert got[key] == want[key], key
    assert set(got["peak_force"]) == {"surge", "sway", "yaw"}  # from the declared channels
    written = {p.name for p in figure_files.save_figures(renamed, tmp_path, ["png"])}
    assert "forces.png" in written  # the effort is found by its role
    fig = force_plots.forces(renamed)
    assert [ax.get_ylabel() for ax in fig.axes] == ["surge (N)", "sway (N)", "yaw (N m)"]
    plots.plt.close(fig)
    # without the role, nothing treats the variable as actuator effort
    renamed["thrust"].attrs.pop("role")
    assert "peak_force" not in metrics.summary(renamed)
    assert np.isfinite(want["energy"]) and want["energy"] > 0
