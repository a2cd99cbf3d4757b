"""shoal: design, certify and simulate time-varying formation control for AUV fleets.

The method is consensus-based time-varying formation control over directed graphs
(Shao, Wan, Xu, Appl. Sci. 2024, 14, 6377; Dong et al., IEEE TCST 2015), as corrected in
docs/theory.md. Graphs use the receiver-row convention: W[i, j] > 0 means agent i
hears agent j.

Examples
--------
>>> import shoal
>>> sc = shoal.load_scenario("paper-sim1")
>>> shoal.design(sc).ok
True
>>> ds = shoal.simulate(sc)                      # an xarray.Dataset
>>> float(ds.formation_error[-1]) < 1e-6
True
"""

from typing import Any

from shoal import graph
from shoal._version import __version__
from shoal.certify.center import formation_center
from shoal.certify.feasibility import feasibility
from shoal.certify.theory import (
    center_modes,
    hurwitz_conditions,
    k1_from_modes,
    stability,
    theorem2_gain,
)
from shoal.errors import (
    ArgumentError,
    FrameError,
    InternalConsistencyError,
    ScenarioError,
    ShoalError,
)
from shoal.formation import (
    CallableFormation,
    ExpressionFormation,
    Formation,
    FormationState,
    formation_from_expressions,
)
from shoal.graph.topology import Topology
from shoal.mission.design import design
from shoal.mission.design_result import Design
from shoal.scenario.load import (
    Scenario,
    load_scenario,
    packaged_names,
    parse_scenario,
)
from shoal.scenario.make import make_scenario


def __getattr__(name: str) -> Any:
    # the simulator (and xarray, pandas with it: about 0.4 s) loads on first use, so that
    # `shoal design` and sweep workers, which never build a Dataset, do not pay for it
    if name == "simulate":
        from shoal.mission.simulation import simulate

        return simulate
    if name == "read_result":  # a saved result.nc, as simulate returned it
        from shoal.output.io import read_result

        return read_result
    if name == "save_figures":  # the figures simulate draws, from any result
        from shoal.output.figure_files import save_figures

        return save_figures
    raise AttributeError(f"module 'shoal' has no attribute {name!r}")


__all__ = [
    "ArgumentError",
    "CallableFormation",
    "Design",
    "ExpressionFormation",
    "Formation",
    "FormationState",
    "FrameError",
    "InternalConsistencyError",
    "Scenario",
    "ScenarioError",
    "ShoalError",
    "Topology",
    "__version__",
    "center_modes",
    "design",
    "feasibility",
    "formation_center",
    "formation_from_expressions",
    "graph",
    "hurwitz_conditions",
    "k1_from_modes",
    "load_scenario",
    "make_scenario",
    "packaged_names",
    "parse_scenario",
    "read_result",
    "save_figures",
    "simulate",
    "stability",
    "theorem2_gain",
]
