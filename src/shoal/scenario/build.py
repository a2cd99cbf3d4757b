"""Building a validated scenario's section values: topology, formation, gains, states, settings.

The vehicle and the channel are built by their kinds' registry entries
(:mod:`shoal.scenario.registry`). Every error is a :class:`~shoal.errors.ScenarioError`
naming the key path.
"""

from __future__ import annotations

import inspect
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from shoal import graph
from shoal.certify.theory import k1_from_modes
from shoal.errors import ScenarioError
from shoal.formation import SHAPES, Formation, formation_from_expressions
from shoal.graph.topology import Topology
from shoal.limits import MAX_GAIN, MAX_STATE, check_steps
from shoal.scenario.schema import (
    FormationSpec,
    GainsSpec,
    InitialSpec,
    RandomInitialSpec,
    SimulationSpec,
    TopologySpec,
)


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
    """Duration, step, output step (s) and integrator.

    Attributes
    ----------
    duration : float
        Simulated time (s).
    dt : float
        The fixed step (s), also the adaptive run's first step.
    output_dt : float
        Spacing of the saved samples (s), a multiple of dt.
    integrator : str
        A name of :data:`shoal.sim.integrators.INTEGRATORS`.
    """

    duration: float
    dt: float
    output_dt: float
    integrator: str = "rk4"


def build_topology(spec: TopologySpec) -> Topology:
    """The ``[topology]`` section's graph (receiver rows: W[i, j] > 0 means i hears j).

    Parameters
    ----------
    spec : TopologySpec
        The validated ``[topology]`` section.
    """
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


def build_formation(spec: FormationSpec, n: int, dim: int) -> Formation:
    """The ``[formation]`` section's formation: a packaged shape or position expressions.

    Parameters
    ----------
    spec : FormationSpec
        The validated ``[formation]`` section.
    n : int
        Number of agents.
    dim : int
        Number of axes.
    """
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


#: The centre's modes when ``[gains]`` gives neither K1 nor center_modes: both at -0.2 1/s
#: (K1 = [-0.04, -0.4]), so an offset of the centre from the formation decays, critically
#: damped, within about 20 s and the formation's own motion is the fleet's.
DEFAULT_CENTER_MODES = (-0.2, -0.2)


def build_gains(spec: GainsSpec) -> Gains:
    """K1 given, placed by the centre's modes or by default, and K2 when given (``[gains]``).

    Without K1 and center_modes the modes are DEFAULT_CENTER_MODES; K2 is then designed by
    Theorem 2 when absent (:func:`shoal.design`).

    Parameters
    ----------
    spec : GainsSpec
        The validated ``[gains]`` section.
    """
    if spec.K1 is not None and spec.center_modes is not None:
        raise ScenarioError("gains.K1", "give exactly one of K1 or center_modes")
    if spec.K1 is None and spec.center_modes is None:
        # the documented default: the centre's offset decays, critically damped, in ~20 s
        k1 = k1_from_modes([complex(m) for m in DEFAULT_CENTER_MODES])
        source = "default center_modes"
    elif spec.K1 is not None:
        k1 = checked_gain(spec.K1, "gains.K1")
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
        k2 = checked_gain(spec.K2, "gains.K2")
    return Gains(k1, k2, source)


def checked_gain(values: Any, where: str) -> np.ndarray:
    """A gain pair [k1, k2]: two finite numbers of at most MAX_GAIN in size.

    Parameters
    ----------
    values : array_like
        The pair (K1 or K2).
    where : str
        Its key or argument name, for errors.

    Raises
    ------
    ScenarioError
        Naming ``where``.
    """
    if isinstance(values, str | bytes) or values is None:
        raise ScenarioError(where, f"expected two numbers, got {values!r}")
    try:
        gain = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ScenarioError(where, f"expected two numbers, got {values!r}") from None
    if gain.shape != (2,):
        pair = "[k11, k12]" if where.endswith("K1") else "[k21, k22]"
        raise ScenarioError(where, f"expected {pair}, got {gain.size} numbers")
    if not np.all(np.isfinite(gain)):
        raise ScenarioError(where, "must be finite")
    if np.abs(gain).max() > MAX_GAIN:
        raise ScenarioError(where, f"|k| must be at most {MAX_GAIN:g}, got {list(values)}")
    return gain


def build_initial(spec: InitialSpec, n: int, dim: int) -> tuple[np.ndarray, np.ndarray]:
    """theta(0): explicit positions and velocities, or seeded random ones (``[initial]``).

    Without any key, seeded random ones: ``random = { seed = 1 }`` (uniform in [0, 1) m and
    m/s).

    Parameters
    ----------
    spec : InitialSpec
        The validated ``[initial]`` section.
    n : int
        Number of agents.
    dim : int
        Number of axes.
    """
    explicit = spec.position is not None or spec.velocity is not None
    if spec.random is None and not explicit:
        # the documented default: seeded uniform positions and velocities in [0, 1)
        spec = InitialSpec(random=RandomInitialSpec(seed=1))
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


def build_simulation(spec: SimulationSpec) -> SimulationSettings:
    """Duration, step, output step and integrator (``[simulation]``).

    Parameters
    ----------
    spec : SimulationSpec
        The validated ``[simulation]`` section.
    """
    output_dt = spec.output_dt if spec.output_dt is not None else spec.dt
    check_steps(spec.duration, spec.dt, output_dt, prefix="simulation.")
    return SimulationSettings(
        float(spec.duration), float(spec.dt), float(output_dt), spec.integrator
    )
