"""The scenario file's schema: one pydantic model per section, validated strictly.

Unknown keys are errors, a string is not a number (``duration = "60"``), a float is not an
integer (``agents = 4.0``). The ``[vehicle]`` table is validated by its kind's own options
(the registry in :mod:`shoal.scenario.registry`); ``[environment]`` by
:class:`~shoal.vehicles.currents.EnvironmentSpec`. The schema is documented in
``docs/scenarios.md``.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, Field, model_validator

from shoal.graph.events import MAX_EVENTS
from shoal.limits import MAX_AGENTS, MAX_DURATION, MAX_GAIN, MAX_STATE
from shoal.options import SEED, STRICT
from shoal.sim.integrators import INTEGRATORS
from shoal.vehicles.currents import EnvironmentSpec

#: The ``[topology] kind`` values, each with what it builds (``shoal list`` prints them).
TOPOLOGY_KINDS = {
    "cycle": "i hears i-1, 1 hears N",
    "path": "i hears i-1",
    "star": "all hear 1",
    "complete": "everyone hears everyone",
    "random": "a random digraph with a spanning tree, by mean_in_degree and seed",
    "edges": "[sender, receiver, weight] rows",
    "adjacency": "a matrix, row = receiver",
}


class TopologySpec(BaseModel):
    """``[topology]``."""

    model_config = STRICT
    kind: Literal[tuple(TOPOLOGY_KINDS)]  # type: ignore[valid-type]
    agents: int | None = Field(default=None, ge=1, le=MAX_AGENTS)
    weight: float = Field(default=1.0, gt=0, le=MAX_GAIN, allow_inf_nan=False)
    edges: list[list[float]] | None = None
    adjacency: list[list[float]] | None = None
    mean_in_degree: float | None = Field(default=None, ge=0, allow_inf_nan=False)
    seed: int | None = Field(default=None, ge=0, le=2**63 - 1)
    weights: list[float] | None = None


class FormationSpec(BaseModel):
    """``[formation]``."""

    model_config = STRICT
    parameters: dict[str, float | list[float]] = Field(default_factory=dict)
    position: list[str] | None = None
    velocity: list[str] | None = None
    shape: str | None = None


class GainsSpec(BaseModel):
    """``[gains]``."""

    model_config = STRICT
    K1: list[float] | None = None
    center_modes: list[str | float | list[float]] | None = None
    K2: list[float] | None = None


class RandomInitialSpec(BaseModel):
    """``initial.random``: theta_i(0) = (i if scale_by_index) * scale * U[0, 1]."""

    model_config = STRICT
    seed: int = SEED
    scale: float = Field(default=1.0, gt=0, le=MAX_STATE, allow_inf_nan=False)
    scale_by_index: bool = False


class InitialSpec(BaseModel):
    """``[initial]``."""

    model_config = STRICT
    position: list[list[float]] | None = None
    velocity: list[list[float]] | None = None
    random: RandomInitialSpec | None = None


class SimulationSpec(BaseModel):
    """``[simulation]``."""

    model_config = STRICT
    duration: float = Field(default=60.0, le=MAX_DURATION, allow_inf_nan=False)
    dt: float = Field(default=0.01, allow_inf_nan=False)
    output_dt: float | None = Field(default=None, allow_inf_nan=False)
    integrator: Literal[tuple(INTEGRATORS)] = "rk4"  # type: ignore[valid-type]


class SafetySpec(BaseModel):
    """``[safety]``: the collision filter (docs/safety.md); opt-in."""

    model_config = STRICT
    distance: float = Field(gt=0, le=MAX_STATE, allow_inf_nan=False)
    sensing: Literal["range", "messages"] = "range"
    sensing_range: float | None = Field(default=None, gt=0, le=MAX_STATE, allow_inf_nan=False)
    acceleration_limit: float | None = Field(default=None, gt=0, le=MAX_GAIN, allow_inf_nan=False)
    gain: float = Field(default=1.0, gt=0, le=MAX_GAIN, allow_inf_nan=False)
    tracking_error: float | None = Field(default=None, ge=0, le=MAX_STATE, allow_inf_nan=False)
    limit_command: bool = False


class EventSpec(BaseModel):
    """One ``[[events]]`` table: at ``time``, one of lose, cut or restore (1-based vehicles)."""

    model_config = STRICT
    time: float = Field(allow_inf_nan=False)
    lose: int | None = None
    cut: list[int] | None = None
    restore: list[int] | None = None
    reform: Literal["keep-slots", "close-gaps"] | None = None

    @model_validator(mode="after")
    def _one_change(self) -> EventSpec:
        given = [k for k, v in self._changes().items() if v is not None]
        if len(given) != 1:
            raise ValueError(f"needs exactly one of lose, cut, restore, not {given or 'none'}")
        if self.reform is not None and self.lose is None:
            raise ValueError("reform goes with lose (the fleet re-forms after a vehicle is lost)")
        return self

    @property
    def change(self) -> tuple[float, str, int | list[int], str]:
        """(time, kind, target, reform) as written (reform "keep-slots" by default)."""
        kind, target = next((k, v) for k, v in self._changes().items() if v is not None)
        return self.time, kind, target, self.reform or "keep-slots"

    def _changes(self) -> dict[str, int | list[int] | None]:
        return {"lose": self.lose, "cut": self.cut, "restore": self.restore}


class SwitchingSpec(BaseModel):
    """``[switching]``: graphs held in turn (each a list of [sender, receiver] links)."""

    model_config = STRICT
    graphs: list[list[list[int]]] = Field(min_length=2, max_length=8)
    dwell_time: float = Field(gt=0, le=MAX_DURATION, allow_inf_nan=False)


class ControllerSpec(BaseModel):
    """``[controller]``: a sampled-data controller, its command held between ticks."""

    model_config = STRICT
    period: float = Field(gt=0, le=MAX_DURATION, allow_inf_nan=False)


class ScenarioSpec(BaseModel):
    """The whole file."""

    model_config = STRICT
    name: str
    description: str = ""
    dimension: int = Field(default=2, ge=1, le=3)
    topology: TopologySpec
    formation: FormationSpec
    gains: GainsSpec = Field(default_factory=GainsSpec)
    initial: InitialSpec = Field(default_factory=InitialSpec)
    simulation: SimulationSpec = Field(default_factory=SimulationSpec)
    vehicle: dict[str, Any] = Field(default_factory=dict)
    channel: dict[str, Any] = Field(default_factory=dict)
    environment: EnvironmentSpec = Field(default_factory=EnvironmentSpec)
    safety: SafetySpec | None = None
    events: list[EventSpec] = Field(default_factory=list, max_length=MAX_EVENTS)
    switching: SwitchingSpec | None = None
    controller: ControllerSpec | None = None
