"""Scenario files: the TOML schema, its validation, and the packaged scenarios.

A scenario is read with :mod:`tomllib`, validated with pydantic (unknown keys are errors),
then built into plain values: a :class:`~shoal.graph.Topology`, a formation, gains,
initial states and simulation settings. Every error is a
:class:`~shoal.errors.ScenarioError` naming the key path (``formation.position[1]``).
Nothing a scenario contains is executed: expressions go through the whitelist of
:mod:`shoal.formation.expressions`. The schema is documented in ``docs/scenarios.md``.
"""

from __future__ import annotations

import inspect
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from shoal import graph
from shoal.errors import ScenarioError
from shoal.formation import SHAPES, Formation, formation_from_expressions
from shoal.graph import Topology
from shoal.limits import (
    MAX_AGENTS,
    MAX_DURATION,
    MAX_GAIN,
    MAX_STATE,
    check_agent_steps,
    check_steps,
)
from shoal.theory import k1_from_modes
from shoal.vehicles import DoubleIntegrator, VehicleModel
from shoal.vehicles.auv3dof import AUV3DOF, Current, GaussMarkov
from shoal.vehicles.hulls import Hull, check_hull, hull, hull_from_table

# strict: a string is not a number ("60"), a float is not an integer (agents = 4.0)
_STRICT = ConfigDict(extra="forbid", frozen=True, strict=True)
_SEED = Field(ge=0, le=2**63 - 1)


class TopologySpec(BaseModel):
    """``[topology]``."""

    model_config = _STRICT
    kind: Literal["cycle", "path", "star", "complete", "random", "edges", "adjacency"]
    agents: int | None = Field(default=None, ge=1, le=MAX_AGENTS)
    weight: float = Field(default=1.0, gt=0, le=MAX_GAIN, allow_inf_nan=False)
    edges: list[list[float]] | None = None
    adjacency: list[list[float]] | None = None
    mean_in_degree: float | None = Field(default=None, ge=0, allow_inf_nan=False)
    seed: int | None = Field(default=None, ge=0, le=2**63 - 1)
    weights: list[float] | None = None


class FormationSpec(BaseModel):
    """``[formation]``."""

    model_config = _STRICT
    parameters: dict[str, float | list[float]] = Field(default_factory=dict)
    position: list[str] | None = None
    velocity: list[str] | None = None
    shape: str | None = None


class GainsSpec(BaseModel):
    """``[gains]``."""

    model_config = _STRICT
    K1: list[float] | None = None
    center_modes: list[str | float | list[float]] | None = None
    K2: list[float] | None = None


class RandomInitialSpec(BaseModel):
    """``initial.random``: theta_i(0) = (i if scale_by_index) * scale * U[0, 1]."""

    model_config = _STRICT
    seed: int = _SEED
    scale: float = Field(default=1.0, gt=0, le=MAX_STATE, allow_inf_nan=False)
    scale_by_index: bool = False


class InitialSpec(BaseModel):
    """``[initial]``."""

    model_config = _STRICT
    position: list[list[float]] | None = None
    velocity: list[list[float]] | None = None
    random: RandomInitialSpec | None = None


class SimulationSpec(BaseModel):
    """``[simulation]``."""

    model_config = _STRICT
    duration: float = Field(default=60.0, le=MAX_DURATION, allow_inf_nan=False)
    dt: float = Field(default=0.01, allow_inf_nan=False)
    output_dt: float | None = Field(default=None, allow_inf_nan=False)
    integrator: Literal["rk4", "adaptive"] = "rk4"


class InnerLoopSpec(BaseModel):
    """``vehicle.inner_loop``: the heading loop of the computed-torque inner loop."""

    model_config = _STRICT
    heading_natural_frequency: float = Field(default=1.0, gt=0, allow_inf_nan=False)
    heading_damping: float = Field(default=1.0, gt=0, allow_inf_nan=False)
    max_turn_rate: float = Field(default=0.5, gt=0, allow_inf_nan=False)


class LimitsSpec(BaseModel):
    """``vehicle.limits``: actuator limits per channel (N, N, N m)."""

    model_config = _STRICT
    surge: float = Field(gt=0, allow_inf_nan=False)
    sway: float = Field(gt=0, allow_inf_nan=False)
    yaw: float = Field(gt=0, allow_inf_nan=False)


class UncertaintySpec(BaseModel):
    """``vehicle.uncertainty``: scale factors applied to the plant only."""

    model_config = _STRICT
    mass: float = Field(default=1.0, gt=0, allow_inf_nan=False)
    added_mass: float = Field(default=1.0, gt=0, allow_inf_nan=False)
    damping: float = Field(default=1.0, gt=0, allow_inf_nan=False)


class FixedHeadingSpec(BaseModel):
    """``vehicle.heading = { fixed = RADIANS }``."""

    model_config = _STRICT
    fixed: float = Field(ge=-1e6, le=1e6, allow_inf_nan=False)


class VehicleSpec(BaseModel):
    """``[vehicle]``."""

    model_config = _STRICT
    model: Literal["double-integrator", "auv3dof"] = "double-integrator"
    parameters: str | dict[str, float | dict[str, float]] | None = None
    heading: Literal["course"] | FixedHeadingSpec = "course"
    inner_loop: InnerLoopSpec = Field(default_factory=InnerLoopSpec)
    limits: LimitsSpec | None = None
    uncertainty: UncertaintySpec = Field(default_factory=UncertaintySpec)
    initial_heading: list[float] | None = None


class GaussMarkovSpec(BaseModel):
    """``environment.current.gauss_markov``."""

    model_config = _STRICT
    mu: float = Field(ge=0, allow_inf_nan=False)
    sigma: float = Field(ge=0, allow_inf_nan=False)
    seed: int = _SEED
    min: float = Field(default=0.0, ge=0, allow_inf_nan=False)
    max: float = Field(default=1.0, gt=0, allow_inf_nan=False)


class CurrentSpec(BaseModel):
    """``environment.current``: speed (m/s) and direction (degrees from north)."""

    model_config = _STRICT
    speed: float = Field(ge=0, le=MAX_STATE, allow_inf_nan=False)
    direction: float = Field(ge=-1e6, le=1e6, allow_inf_nan=False)
    gauss_markov: GaussMarkovSpec | None = None


class EnvironmentSpec(BaseModel):
    """``[environment]``."""

    model_config = _STRICT
    current: CurrentSpec | None = None
    current_feedforward: bool = False


class ScenarioSpec(BaseModel):
    """The whole file."""

    model_config = _STRICT
    name: str
    description: str = ""
    dimension: int = Field(default=2, ge=1, le=3)
    topology: TopologySpec
    formation: FormationSpec
    gains: GainsSpec
    initial: InitialSpec
    simulation: SimulationSpec = Field(default_factory=SimulationSpec)
    vehicle: VehicleSpec = Field(default_factory=VehicleSpec)
    environment: EnvironmentSpec = Field(default_factory=EnvironmentSpec)


@dataclass(frozen=True)
class Gains:
    """K1 and, when given, K2 (else Theorem 2 designs it).

    Attributes
    ----------
    K1 : numpy.ndarray
        [k11, k12].
    K2 : numpy.ndarray or None
        [k21, k22], or None for the Theorem-2 gain.
    K1_source : str
        "given" or "center_modes".
    """

    K1: np.ndarray
    K2: np.ndarray | None
    K1_source: str = "given"


@dataclass(frozen=True)
class SimulationSettings:
    """Duration, step, output step (s) and integrator."""

    duration: float
    dt: float
    output_dt: float
    integrator: str = "rk4"


@dataclass(frozen=True, eq=False)
class Scenario:
    """A validated scenario: everything the design and the simulator need.

    Attributes
    ----------
    name, description : str
    dimension : int
        Number of axes n.
    topology : Topology
        Receiver-row convention.
    formation : Formation
    gains : Gains
    initial_position, initial_velocity : numpy.ndarray
        theta(0), shaped (agent, axis).
    simulation : SimulationSettings
    source : str
        The TOML text it came from ("" when built in Python).
    """

    name: str
    dimension: int
    topology: Topology
    formation: Formation
    gains: Gains
    initial_position: np.ndarray
    initial_velocity: np.ndarray
    simulation: SimulationSettings
    description: str = ""
    source: str = field(default="", repr=False)
    vehicle: VehicleModel = field(default_factory=DoubleIntegrator)

    @property
    def hull(self) -> Hull | None:
        """The nominal hull of a 3-DOF AUV fleet (None for the double integrator)."""
        return self.vehicle.controller if isinstance(self.vehicle, AUV3DOF) else None

    @property
    def n_agents(self) -> int:
        """N."""
        return self.topology.n_agents


# ---------------------------------------------------------------------------- loading
def packaged_names() -> list[str]:
    """Names of the scenarios shipped with shoal."""
    folder = resources.files("shoal") / "scenarios"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def packaged_text(name: str) -> str:
    """The TOML text of a packaged scenario."""
    return (resources.files("shoal") / "scenarios" / f"{name}.toml").read_text(encoding="utf-8")


def load_scenario(path_or_name: str | Path) -> Scenario:
    """Load and validate a scenario file, or a packaged scenario by name.

    Parameters
    ----------
    path_or_name : str or Path
        A path to a ``.toml`` file, or the name of a packaged scenario (``paper-sim1``).

    Raises
    ------
    ScenarioError
        Missing file, bad TOML, or any invalid value, with its key path.

    Examples
    --------
    >>> sc = load_scenario("paper-sim1")
    >>> sc.n_agents, sc.dimension
    (5, 2)
    """
    path = Path(path_or_name)
    if path.is_file():
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise ScenarioError(str(path), f"cannot read: {exc}") from None
        return parse_scenario(text, origin=str(path))
    name = str(path_or_name)
    if name in packaged_names():
        return parse_scenario(packaged_text(name), origin=name)
    if path.suffix == ".toml" or path.parent != Path("."):
        raise ScenarioError(str(path), "no such scenario file")
    raise ScenarioError(
        name,
        f"no scenario file or packaged scenario by this name (packaged: {', '.join(packaged_names())})",
    )


def parse_scenario(text: str, origin: str = "<string>") -> Scenario:
    """Validate TOML text and build the scenario; see :func:`load_scenario`.

    Parameters
    ----------
    text : str
        The TOML text.
    origin : str
        Where it came from, for error messages.

    Raises
    ------
    ScenarioError
        Bad TOML or any invalid value, with its key path.
    """
    return build_scenario(read_toml(text, origin), source=text)


#: Largest accepted scenario or sweep file (characters).
MAX_FILE_CHARS = 50_000_000


def read_toml(text: str, origin: str) -> dict[str, Any]:
    """Parse TOML text; every failure (syntax, nesting too deep, size) is a ScenarioError.

    Parameters
    ----------
    text : str
        The TOML text.
    origin : str
        Where it came from, for error messages.
    """
    if len(text) > MAX_FILE_CHARS:
        raise ScenarioError(origin, f"file larger than {MAX_FILE_CHARS} characters")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(origin, f"invalid TOML: {exc}") from None
    except RecursionError:
        raise ScenarioError(origin, "invalid TOML: arrays or tables nested too deeply") from None


def build_scenario(
    data: dict[str, Any], source: str = "", cache: dict[Any, Any] | None = None
) -> Scenario:
    """Validate a scenario given as a dict (the parsed TOML) and build it.

    Parameters
    ----------
    data : dict
        The parsed TOML.
    source : str
        The text it came from, kept on the scenario.
    cache : dict, optional
        Built topologies, formations and vehicles by their validated section: scenarios
        that share a section (the runs of a sweep) share the object, built once.
    """
    try:
        spec = ScenarioSpec.model_validate(data)
    except ValidationError as exc:
        raise _first_error(exc) from None

    if spec.vehicle.model == "auv3dof" and spec.dimension != 2:
        raise ScenarioError(
            "dimension",
            f"the 3-DOF AUV moves in the horizontal plane: needs 2, got {spec.dimension}",
        )

    simulation = _build_simulation(spec.simulation)

    def built(key: tuple[Any, ...], make: Any) -> Any:
        if cache is None:
            return make()
        if key not in cache:
            cache[key] = make()
        return cache[key]

    topology = built(
        ("topology", spec.topology.model_dump_json()), lambda: _build_topology(spec.topology)
    )
    n, dim = topology.n_agents, spec.dimension
    check_agent_steps(n, simulation.duration, simulation.dt, "simulation.duration")
    formation = built(
        ("formation", spec.formation.model_dump_json(), n, dim),
        lambda: _build_formation(spec.formation, n, dim),
    )
    gains = _build_gains(spec.gains)
    position, velocity = _build_initial(spec.initial, n, dim)
    vehicle = built(
        (
            "vehicle",
            spec.vehicle.model_dump_json(),
            spec.environment.model_dump_json(),
            n,
            simulation.duration,
        ),
        lambda: _build_vehicle(spec.vehicle, spec.environment, n, simulation.duration),
    )
    return Scenario(
        name=spec.name,
        dimension=dim,
        topology=topology,
        formation=formation,
        gains=gains,
        initial_position=position,
        initial_velocity=velocity,
        simulation=simulation,
        description=spec.description,
        source=source,
        vehicle=vehicle,
    )


def _first_error(exc: ValidationError) -> ScenarioError:
    err = exc.errors()[0]
    where = ""
    for part in err["loc"]:
        if isinstance(part, int):
            where += f"[{part}]"
        elif where:
            where += f".{part}"
        else:
            where = str(part)
    kind = err["type"]
    if kind == "extra_forbidden":
        return ScenarioError(where, "unknown key")
    if kind == "missing":
        return ScenarioError(where, "required key is missing")
    got = err.get("input")
    shown = (
        repr(got) if not isinstance(got, dict | list) or len(repr(got)) < 60 else type(got).__name__
    )
    return ScenarioError(where, f"{err['msg'].lower()} (got {shown})")


def _build_topology(spec: TopologySpec) -> Topology:
    kind = spec.kind
    used = {
        k
        for k in ("edges", "adjacency", "mean_in_degree", "seed", "weights")
        if getattr(spec, k) is not None
    }
    allowed = {
        "edges": {"edges"},
        "adjacency": {"adjacency"},
        "random": {"mean_in_degree", "seed", "weights"},
    }
    extra = used - allowed.get(kind, set())
    if extra:
        key = sorted(extra)[0]
        raise ScenarioError(f"topology.{key}", f"not used by kind = {kind!r}")
    if kind == "edges":
        if spec.edges is None:
            raise ScenarioError("topology.edges", "required for kind = 'edges'")
        # TOML integers arrive as floats through the schema; from_edges rejects the rest
        rows = [
            [int(v) if k < 2 and float(v).is_integer() else v for k, v in enumerate(e)]
            for e in spec.edges
        ]
        topology = Topology.from_edges(rows, spec.agents, where="topology.edges")
    elif kind == "adjacency":
        if spec.adjacency is None:
            raise ScenarioError("topology.adjacency", "required for kind = 'adjacency'")
        rows = spec.adjacency
        if any(len(r) != len(rows) for r in rows):
            bad = next(k for k, r in enumerate(rows) if len(r) != len(rows))
            raise ScenarioError(
                f"topology.adjacency[{bad}]",
                f"expected {len(rows)} entries (square, row = receiver), got {len(rows[bad])}",
            )
        topology = Topology.from_adjacency(rows, where="topology.adjacency")
        if spec.agents is not None and spec.agents != topology.n_agents:
            raise ScenarioError(
                "topology.agents",
                f"says {spec.agents} but the adjacency matrix has {topology.n_agents} rows",
            )
    else:
        if spec.agents is None:
            raise ScenarioError("topology.agents", f"required for kind = {kind!r}")
        n = spec.agents
        if kind == "random":
            weights = (1.0, 1.0)
            if spec.weights is not None:
                if len(spec.weights) != 2:
                    raise ScenarioError(
                        "topology.weights", f"expected [low, high], got {len(spec.weights)} numbers"
                    )
                weights = (spec.weights[0], spec.weights[1])
            mean = spec.mean_in_degree if spec.mean_in_degree is not None else min(2.0, n - 1)
            topology = graph.random(n, mean, weights, spec.seed)
        else:
            builder = {
                "cycle": graph.cycle,
                "path": graph.path,
                "star": graph.star,
                "complete": graph.complete,
            }[kind]
            if kind == "cycle" and n < 2:
                raise ScenarioError("topology.agents", "a cycle needs at least 2 agents")
            topology = builder(n, spec.weight)
    if spec.agents is not None and spec.agents != topology.n_agents:
        raise ScenarioError(
            "topology.agents", f"says {spec.agents} but the edges imply {topology.n_agents}"
        )
    return topology


def _build_formation(spec: FormationSpec, n: int, dim: int) -> Formation:
    if spec.shape is not None:
        if spec.position is not None or spec.velocity is not None:
            raise ScenarioError(
                "formation.shape", "give either shape or position expressions, not both"
            )
        if spec.shape not in SHAPES:
            raise ScenarioError(
                "formation.shape",
                f"unknown shape {spec.shape!r} (known: {', '.join(sorted(SHAPES))})",
            )
        if dim != 2:
            raise ScenarioError(
                "formation.shape", "the shape library is planar: needs dimension = 2"
            )
        kwargs = {}
        for key, value in spec.parameters.items():
            if not isinstance(value, int | float):
                raise ScenarioError(f"formation.parameters.{key}", "shape parameters are numbers")
            kwargs[key] = value
        builder = SHAPES[spec.shape]
        accepted = set(inspect.signature(builder).parameters) - {"n_agents"}
        for key in kwargs:
            if key not in accepted:
                raise ScenarioError(
                    f"formation.parameters.{key}",
                    f"unknown parameter of shape {spec.shape!r} (accepted: {', '.join(sorted(accepted))})",
                )
        return builder(n, **kwargs)
    if spec.position is None:
        raise ScenarioError(
            "formation.position", "required key is missing (or give formation.shape)"
        )
    if len(spec.position) != dim:
        raise ScenarioError(
            "formation.position",
            f"expected {dim} expressions (dimension = {dim}), got {len(spec.position)}",
        )
    return formation_from_expressions(
        n, spec.position, spec.velocity, spec.parameters, where="formation"
    )


def _parse_mode(value: Any, where: str) -> complex:
    if isinstance(value, int | float):
        return complex(value)
    if isinstance(value, list):
        if len(value) != 2:
            raise ScenarioError(where, "a mode as a list is [real, imaginary]")
        return complex(float(value[0]), float(value[1]))
    try:
        # complex() parses a literal; it evaluates nothing.
        z = complex(str(value).replace(" ", "").replace("i", "j"))
    except ValueError:
        raise ScenarioError(
            where, f"expected a complex number like '-0.6+1.28j', got {value!r}"
        ) from None
    if not (math.isfinite(z.real) and math.isfinite(z.imag)):
        raise ScenarioError(where, "mode must be finite")
    return z


def _build_gains(spec: GainsSpec) -> Gains:
    if (spec.K1 is None) == (spec.center_modes is None):
        raise ScenarioError("gains.K1", "give exactly one of K1 or center_modes")
    if spec.K1 is not None:
        if len(spec.K1) != 2:
            raise ScenarioError("gains.K1", f"expected [k11, k12], got {len(spec.K1)} numbers")
        k1 = _bounded_gain(spec.K1, "gains.K1")
        source = "given"
    else:
        modes = spec.center_modes or []
        if len(modes) != 2:
            raise ScenarioError("gains.center_modes", f"expected two modes, got {len(modes)}")
        k1 = k1_from_modes(
            [_parse_mode(m, f"gains.center_modes[{k}]") for k, m in enumerate(modes)]
        )
        source = "center_modes"
    k2 = None
    if spec.K2 is not None:
        if len(spec.K2) != 2:
            raise ScenarioError("gains.K2", f"expected [k21, k22], got {len(spec.K2)} numbers")
        k2 = _bounded_gain(spec.K2, "gains.K2")
    return Gains(k1, k2, source)


def _bounded_gain(values: list[float], where: str) -> np.ndarray:
    gain = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(gain)):
        raise ScenarioError(where, "must be finite")
    if np.abs(gain).max() > MAX_GAIN:
        raise ScenarioError(where, f"|k| must be at most {MAX_GAIN:g}, got {list(values)}")
    return gain


def _build_initial(spec: InitialSpec, n: int, dim: int) -> tuple[np.ndarray, np.ndarray]:
    explicit = spec.position is not None or spec.velocity is not None
    if spec.random is not None:
        if explicit:
            raise ScenarioError(
                "initial.random", "give either random or position/velocity, not both"
            )
        rng = np.random.default_rng(spec.random.seed)
        draw = rng.random((n, 2, dim)) * spec.random.scale
        if spec.random.scale_by_index:
            draw *= np.arange(1, n + 1)[:, None, None]
        return draw[:, 0, :].copy(), draw[:, 1, :].copy()
    out = []
    for key in ("position", "velocity"):
        value = getattr(spec, key)
        if value is None:
            raise ScenarioError(
                f"initial.{key}", "required key is missing (or give initial.random)"
            )
        if len(value) != n:
            raise ScenarioError(
                f"initial.{key}", f"expected {n} rows (one per agent), got {len(value)}"
            )
        for k, row in enumerate(value):
            if len(row) != dim:
                raise ScenarioError(
                    f"initial.{key}[{k}]",
                    f"expected {dim} numbers (dimension = {dim}), got {len(row)}",
                )
            bad = [v for v in row if not math.isfinite(v)]
            if bad:
                raise ScenarioError(f"initial.{key}[{k}]", f"expected finite numbers, got {bad[0]}")
            big = [v for v in row if abs(v) > MAX_STATE]
            if big:
                raise ScenarioError(
                    f"initial.{key}[{k}]", f"|value| must be at most {MAX_STATE:g}, got {big[0]}"
                )
        out.append(np.asarray(value, dtype=float))
    return out[0], out[1]


def _build_simulation(spec: SimulationSpec) -> SimulationSettings:
    output_dt = spec.output_dt if spec.output_dt is not None else spec.dt
    check_steps(spec.duration, spec.dt, output_dt, prefix="simulation.")
    return SimulationSettings(
        float(spec.duration), float(spec.dt), float(output_dt), spec.integrator
    )


def _build_vehicle(
    spec: VehicleSpec, env: EnvironmentSpec, n: int, duration: float
) -> VehicleModel:
    if spec.model == "double-integrator":
        for key in ("parameters", "limits", "initial_heading"):
            if getattr(spec, key) is not None:
                raise ScenarioError(f"vehicle.{key}", "applies to model = 'auv3dof' only")
        if env.current is not None:
            raise ScenarioError(
                "environment.current", "acts on the hull: needs vehicle.model = 'auv3dof'"
            )
        return DoubleIntegrator()
    if spec.parameters is None:
        raise ScenarioError(
            "vehicle.parameters",
            "required for model = 'auv3dof' (remus100, cybership2, diag185, or a table)",
        )
    if isinstance(spec.parameters, str):
        nominal = hull(spec.parameters)
    else:
        nominal = hull_from_table(dict(spec.parameters), "vehicle.parameters")
    check_hull(nominal, "vehicle.parameters")
    unc = spec.uncertainty
    plant = nominal.scaled(unc.mass, unc.added_mass, unc.damping)
    check_hull(plant, "vehicle.uncertainty")
    heading: str | float = "course" if spec.heading == "course" else spec.heading.fixed  # type: ignore[union-attr]
    initial = None
    if spec.initial_heading is not None:
        if len(spec.initial_heading) != n:
            raise ScenarioError(
                "vehicle.initial_heading",
                f"expected {n} headings (one per agent), got {len(spec.initial_heading)}",
            )
        if not all(math.isfinite(h) for h in spec.initial_heading):
            raise ScenarioError("vehicle.initial_heading", "expected finite numbers (radians)")
        initial = np.asarray(spec.initial_heading, dtype=float)
    current = None
    if env.current is not None:
        c = env.current
        gm = None
        if c.gauss_markov is not None:
            g = c.gauss_markov
            if g.max <= g.min:
                raise ScenarioError(
                    "environment.current.gauss_markov.max",
                    f"must exceed min ({g.min}), got {g.max}",
                )
            if not g.min <= c.speed <= g.max:
                raise ScenarioError(
                    "environment.current.speed",
                    f"must lie in [min, max] = [{g.min}, {g.max}], got {c.speed}",
                )
            gm = GaussMarkov(g.mu, g.sigma, g.seed, g.min, g.max)
        current = Current(c.speed, math.radians(c.direction), gm, horizon=duration)
    elif env.current_feedforward:
        raise ScenarioError("environment.current_feedforward", "needs environment.current")
    limits = None if spec.limits is None else (spec.limits.surge, spec.limits.sway, spec.limits.yaw)
    loop = spec.inner_loop
    return AUV3DOF(
        plant=plant,
        controller=nominal,
        heading=heading,
        heading_natural_frequency=loop.heading_natural_frequency,
        heading_damping=loop.heading_damping,
        max_turn_rate=loop.max_turn_rate,
        limits=limits,
        current=current,
        feedforward=env.current_feedforward,
        initial_heading=initial,
    )
