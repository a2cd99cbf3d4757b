"""An :class:`~shoal.formation.core.ExpressionFormation` from text, and its value checks.

:func:`formation_from_expressions` parses one expression per axis (in t, i, N, the
parameters and the functions of :mod:`shoal.formation.expressions`), differentiates it
exactly and refuses, before any work, what would crash or stall later: complex or infinite
values, division by zero, distributions where a switch is meant, and expressions whose
growth or breakpoint density would exhaust memory.
"""

from __future__ import annotations

import unicodedata
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import sympy

from shoal.errors import ScenarioError
from shoal.formation.base import Formation
from shoal.formation.core import ExpressionFormation
from shoal.formation.expressions import ExpressionCompiler
from shoal.formation.grammar import RESERVED, TIME
from shoal.limits import MAX_FORMATION


def formation_from_expressions(
    n_agents: int,
    position: Sequence[str],
    velocity: Sequence[str] | None = None,
    parameters: Mapping[str, float | Sequence[float]] | None = None,
    where: str = "formation",
) -> ExpressionFormation:
    """Build a formation from expression text, one expression per axis.

    Parameters
    ----------
    n_agents : int
        N.
    position : sequence of str
        m_ix per axis, in t, i (1-based), N, the parameters, and the functions of
        :mod:`shoal.formation.expressions`.
    velocity : sequence of str, optional
        m_iv per axis; when absent, the exact derivative of ``position``.
    parameters : mapping, optional
        Name -> number, or a list of N numbers (each agent's own value).
    where : str
        Key path prefix for error messages.

    Raises
    ------
    ScenarioError
        For any invalid expression or parameter, naming the key.

    Examples
    --------
    >>> f = formation_from_expressions(3, ["r*cos(2*pi*(i-1)/N)", "r*sin(2*pi*(i-1)/N)"],
    ...                                parameters={"r": 2.0})
    >>> f.evaluate(0.0).position.shape
    (3, 2)
    """
    parameters = dict(parameters or {})
    values: dict[str, float | np.ndarray] = {}
    written: dict[str, str] = {}
    for given, value in parameters.items():
        loc = f"{where}.parameters.{given}"
        if not isinstance(given, str) or not given.isidentifier() or given.startswith("_"):
            raise ScenarioError(loc, "parameter names must be identifiers not starting with '_'")
        # Python's parser reads identifiers in NFKC form (fullwidth 'ａ' is 'a'), and so do
        # the expressions: two names that normalise alike would be one name there
        name = unicodedata.normalize("NFKC", given)
        if name in written:
            raise ScenarioError(
                loc, f"{given!r} is the same name as {written[name]!r} once normalised (NFKC)"
            )
        if name in RESERVED or name in _function_names():
            raise ScenarioError(loc, f"{given!r} is reserved")
        written[name] = given
        values[name] = _parameter_value(value, n_agents, loc)
    if isinstance(position, str) or not isinstance(position, Sequence) or not position:
        raise ScenarioError(f"{where}.position", "expected a list of expressions, one per axis")
    compiler = ExpressionCompiler(tuple(values))
    pos = tuple(compiler.compile(text, f"{where}.position[{k}]") for k, text in enumerate(position))
    if velocity is not None:
        if (
            isinstance(velocity, str)
            or not isinstance(velocity, Sequence)
            or len(velocity) != len(position)
        ):
            raise ScenarioError(
                f"{where}.velocity",
                f"expected {len(position)} expressions, one per axis like position",
            )
        vel = tuple(
            compiler.compile(text, f"{where}.velocity[{k}]") for k, text in enumerate(velocity)
        )
    else:
        vel = tuple(sympy.diff(p, TIME) for p in pos)
    formation = ExpressionFormation(
        n_agents=n_agents,
        position=pos,
        velocity=vel,
        switches=tuple(compiler.switches),
        parameters=values,
        symbols=compiler.symbols,
        velocity_given=velocity is not None,
        source={
            "position": list(position),
            "velocity": None if velocity is None else list(velocity),
            "parameters": {
                k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in values.items()
            },
        },
    )
    _check_finite_at_start(formation, where)
    return formation


def _function_names() -> frozenset[str]:
    from shoal.formation.grammar import FUNCTIONS

    return FUNCTIONS


def _parameter_value(value: Any, n_agents: int, where: str) -> float | np.ndarray:
    if isinstance(value, bool):
        raise ScenarioError(where, "expected a number or a list of N numbers, got a boolean")
    if isinstance(value, int | float):
        if not np.isfinite(value):
            raise ScenarioError(where, f"expected a finite number, got {value}")
        return float(value)
    if isinstance(value, Sequence) and not isinstance(value, str):
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ScenarioError(where, "expected a list of numbers") from None
        if arr.shape != (n_agents,):
            raise ScenarioError(
                where, f"expected one number per agent ({n_agents}), got shape {arr.shape}"
            )
        if not np.all(np.isfinite(arr)):
            raise ScenarioError(where, "expected finite numbers")
        return arr
    raise ScenarioError(
        where, f"expected a number or a list of N numbers, got {type(value).__name__}"
    )


def _check_finite_at_start(formation: ExpressionFormation, where: str) -> None:
    for axis, expr in enumerate(formation.position):
        for atom in expr.atoms(sympy.Number):
            if not np.isfinite(float(atom)) or abs(float(atom)) > 1e300:
                raise ScenarioError(f"{where}.position[{axis}]", "constant out of range")
    _check_no_distributions(formation, where)
    try:
        state = formation.evaluate(0.0)
    except (NameError, KeyError, TypeError, ValueError, ArithmeticError) as exc:
        raise ScenarioError(
            f"{where}.position", f"cannot be evaluated numerically ({type(exc).__name__}: {exc})"
        ) from None
    labels = {"position": "m_x", "velocity": "m_v", "acceleration": "m_v'"}
    for name, label in labels.items():
        arr = getattr(state, name)
        if not np.all(np.isfinite(arr)):
            agent, axis = np.argwhere(~np.isfinite(arr))[0]
            key = "velocity" if (name != "position" and formation.velocity_given) else "position"
            raise ScenarioError(
                f"{where}.{key}[{axis}]", f"{label} is not finite at t = 0 for agent {agent + 1}"
            )


def check_formation_values(
    formation: Formation, horizon: float, where: str = "formation", samples: int = 2001
) -> None:
    """Refuse a formation that is not finite, or leaves the engine's range, on [0, horizon].

    m_x, m_v and m_v' are sampled at ``samples`` times (fewer for very large fleets, at
    most about 2e7 values) and at both sides of every breakpoint. A value that is NaN
    (``sqrt(t - 10)`` before t = 10), infinite (``exp(exp(t))``) or beyond
    :data:`~shoal.limits.MAX_FORMATION` would make every run diverge.

    Parameters
    ----------
    formation : Formation
    horizon : float
        The end of the simulated span (s).
    where : str
        Key path prefix for error messages.
    samples : int
        Sample times on [0, horizon].

    Raises
    ------
    ScenarioError
        Naming the axis, the quantity, the time and the agent.
    """
    # an expression formation remembers the spans it has passed (a batch or a callable
    # formation is checked every time)
    expression = formation if isinstance(formation, ExpressionFormation) else None
    cache = None if expression is None else expression._cache
    key = ("checked", float(horizon))
    if cache is not None and key in cache:
        return
    per_time = max(1, formation.n_agents * formation.dimension)
    count = int(max(16, min(samples, 2e7 // per_time)))
    times = np.linspace(0.0, horizon, count)
    bp = formation.breakpoints(0.0, horizon)
    if bp.size:
        gap = 1e-9 * (1.0 + np.abs(bp))
        times = np.unique(np.concatenate([times, bp - gap, bp + gap]))
    labels = {"position": "m_x", "velocity": "m_v", "acceleration": "m_v'"}
    block = max(1, int(2e6 // per_time))
    for lo in range(0, times.size, block):
        chunk = times[lo : lo + block]
        state = formation.evaluate(chunk)
        for name, label in labels.items():
            values = getattr(state, name)
            bad = ~np.isfinite(values) | (np.abs(values) > MAX_FORMATION)
            if bad.any():
                k, agent, axis = np.argwhere(bad)[0]
                value = values[k, agent, axis]
                velocity_given = expression is not None and expression.velocity_given
                field_name = "velocity" if name != "position" and velocity_given else "position"
                what = (
                    "is not a finite real number"
                    if not np.isfinite(value)
                    else f"reaches {value:.3g}"
                )
                limit = "" if not np.isfinite(value) else f" (beyond {MAX_FORMATION:g})"
                raise ScenarioError(
                    f"{where}.{field_name}[{axis}]",
                    f"{label} {what} at t = {chunk[k]:.6g} s for agent {agent + 1}{limit}",
                )
    if cache is not None:
        cache[key] = True


def _check_no_distributions(formation: ExpressionFormation, where: str) -> None:
    """Refuse an m_v' that sympy writes with a Dirac delta (or a step function).

    sympy simplifies some inputs into its own |x| or sign(x) (sqrt(t**2) is |t|), which are
    not shoal's switches: their derivatives hold DiracDelta, which has no numeric value.
    Written with abs() or sign() in the expression, the same part is a switch with exact
    derivatives on each piece.
    """
    parts = (
        ("position", formation.position),
        ("velocity", formation.velocity),
        ("acceleration", formation.acceleration),
    )
    for name, exprs in parts:
        for axis, expr in enumerate(exprs):
            key = "velocity" if name != "position" and formation.velocity_given else "position"
            if expr.has(sympy.zoo, sympy.nan, sympy.oo, -sympy.oo):
                raise ScenarioError(
                    f"{where}.{key}[{axis}]", "its derivative is infinite or undefined"
                )
            if expr.has(sympy.DiracDelta, sympy.Heaviside):
                raise ScenarioError(
                    f"{where}.{key}[{axis}]",
                    "its derivative holds a Dirac delta: sympy rewrote part of it as |x| or "
                    "sign(x) (sqrt(x**2) is |x|); write abs(...) or sign(...) of that part, "
                    "which shoal switches on",
                )
