"""One reproduced scenario: its certificate, its run and its metrics.

The value :mod:`shoal.reproduce.paper` produces and the report writers
(:mod:`shoal.reproduce.report`, :mod:`shoal.reproduce.sea`) read, in a module of its own
so that neither side imports the other.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import xarray as xr

from shoal.mission.design_result import Design


@dataclass(frozen=True)
class Reproduction:
    """One packaged paper scenario, designed and simulated.

    Attributes
    ----------
    name : str
        The packaged scenario's name.
    design : Design
        Its certificate.
    result : xarray.Dataset
        Its simulation.
    metrics : dict
        Its summary metrics.
    warnings : list of str
        Design and run warnings.
    """

    name: str
    design: Design
    result: xr.Dataset
    metrics: dict[str, Any]
    warnings: list[str]
