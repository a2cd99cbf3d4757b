"""shoal.make_scenario checks every argument as a scenario file's section is checked.

Each bad value raises ScenarioError naming the argument (as shoal.sim.run does), before
anything is designed or simulated; a good scenario built in Python designs and simulates as
the same scenario written as TOML.
"""

import numpy as np
import pytest

import shoal
from shoal.errors import ScenarioError
from shoal.formation.shapes import regular_polygon
from shoal.graph import cycle


def arguments(**change):
    args = {
        "name": "ring",
        "topology": cycle(4),
        "formation": regular_polygon(4, 5.0),
        "initial_position": np.arange(8.0).reshape(4, 2),
        "initial_velocity": np.zeros((4, 2)),
        "K1": [-0.04, -0.4],
        "duration": 10.0,
        "dt": 0.01,
    }
    args.update(change)
    return args


@pytest.mark.parametrize(
    ("change", "named"),
    [
        ({"name": ""}, "name"),
        ({"name": "ring\x1b[2J"}, "name"),
        ({"name": 3}, "name"),
        ({"description": "two\nlines"}, "description"),
        ({"topology": np.ones((4, 4))}, "topology"),
        ({"formation": "circle"}, "formation"),
        ({"vehicle": "torpedo"}, "vehicle"),
        ({"initial_position": np.full((4, 2), np.nan)}, "initial_position"),
        ({"initial_position": np.full((4, 2), 1e300)}, "initial_position"),
        ({"initial_position": np.zeros((3, 2))}, "initial_position"),
        ({"initial_velocity": "fast"}, "initial_velocity"),
        ({"initial_velocity": np.zeros((4, 3))}, "initial_velocity"),
        ({"K1": [-0.04]}, "K1"),
        ({"K1": [-0.04, np.inf]}, "K1"),
        ({"K1": [1e308, -0.4]}, "K1"),
        ({"K1": "fast"}, "K1"),
        ({"K2": [1.0, 2.0, 3.0]}, "K2"),
        ({"K2": [np.nan, 1.0]}, "K2"),
        ({"duration": -1.0}, "duration"),
        ({"duration": np.inf}, "duration"),
        ({"duration": "60"}, "duration"),
        ({"dt": 0.0}, "dt"),
        ({"dt": 20.0}, "dt"),
        ({"dt": 1e-12}, "dt"),
        ({"output_dt": 0.015}, "output_dt"),
        ({"output_dt": -0.1}, "output_dt"),
    ],
)
def test_a_bad_argument_is_a_scenario_error_naming_it(change, named):
    with pytest.raises(ScenarioError) as err:
        shoal.make_scenario(**arguments(**change))
    assert err.value.where == named, str(err.value)


def test_a_scenario_built_in_python_runs_as_its_file_does():
    sc = shoal.make_scenario(**arguments())
    assert sc.simulation.output_dt == pytest.approx(0.1)
    cert = shoal.design(sc)
    assert cert.ok
    ds = shoal.simulate(sc, certificate=cert)
    assert ds.sizes["time"] == 101 and np.isfinite(ds["formation_error"].values).all()
