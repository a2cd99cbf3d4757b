"""A sweep chunk's scenarios: built in full once, and by their own tables alone after.

Most Monte Carlo sweeps vary only ``initial.*`` keys (seeds, scales, explicit states), and
gain studies ``gains.*`` keys. The rest of such a run's scenario is its chunk's base,
validated and built already: a run then costs the validation of its ``[initial]`` and
``[gains]`` tables and the draw of its states (about 0.05 ms) instead of the whole
scenario's (about 0.18 ms at paper-sim1). Neither table enters another section's build.
The scenario is the one :func:`shoal.scenario.load.build_scenario` builds from the same
data (the tests hold them equal); its errors are the same one-line errors.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from shoal.options import validated
from shoal.scenario.build import build_gains, build_initial
from shoal.scenario.load import Scenario, build_scenario
from shoal.scenario.schema import GainsSpec, InitialSpec
from shoal.sweep.spec import apply_values

#: The tables a run may change and still share the rest of its chunk's first scenario.
OWN_TABLES = ("initial", "gains")


class RunScenarios:
    """Builds the scenarios of one chunk's runs (one base), sharing what they share.

    Parameters
    ----------
    base : dict
        The base scenario's parsed TOML.
    sections : dict
        Built topologies, formations and vehicles by their section, kept across chunks
        (``build_scenario``'s ``cache``).
    """

    def __init__(self, base: dict[str, Any], sections: dict[Any, Any]) -> None:
        self.base = base
        self.sections = sections
        self.template: Scenario | None = None

    def build(self, values: dict[str, Any]) -> Scenario:
        """Run ``values``' scenario (dotted key -> value on the base).

        Parameters
        ----------
        values : dict
            The run's keys.
        """
        data = apply_values(self.base, values)
        if not all(key.split(".")[0] in OWN_TABLES for key in values):
            return build_scenario(data, cache=self.sections)
        if self.template is None:
            self.template = build_scenario(data, cache=self.sections)
            return self.template
        initial = validated(InitialSpec, data.get("initial", {}), "initial")
        gains = build_gains(validated(GainsSpec, data.get("gains", {}), "gains"))
        position, velocity = build_initial(initial, self.template.n_agents, self.template.dimension)
        return dataclasses.replace(
            self.template, gains=gains, initial_position=position, initial_velocity=velocity
        )


__all__ = ["OWN_TABLES", "RunScenarios"]
