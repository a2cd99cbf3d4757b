"""Separable formations: m_i(t) = sum_q c_iq phi_q(t), found symbolically.

Most formations users write are a shape moved in time: a rotation cos(w t + phase_i), a
translation, a breathing scale. Each of m_x, m_v and m_v' is then a short sum of products of
an agent-only coefficient and a time-only basis function. The engine evaluates such a
formation with a few multiply-adds per agent instead of a transcendental function per agent
and stage time, which is what makes a 10^4-agent fleet cheap (benchmarks/bench_engine.py).

The split is exact algebra: sums inside sin and cos are separated by the angle-addition
identities, exponentials of sums by exp(a + b) = exp(a) exp(b), and the result is expanded
into terms. Formations with switches, or with a term that mixes t and the agent (cos(t i)),
are not separable and stay on the direct path.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy

from shoal.formation.core import ExpressionFormation
from shoal.formation.grammar import AGENT, COUNT, TIME

#: More basis functions than this and the direct evaluation is as cheap.
MAX_BASIS = 16


@dataclass(frozen=True)
class SeparableFormation:
    """The separable form of an expression formation.

    Attributes
    ----------
    basis_exprs : tuple of sympy.Expr
        phi_q(t), time-only.
    coefficients : numpy.ndarray
        c[i, axis, component, q] with component 0, 1, 2 = m_x, m_v, m_v'.
    """

    basis_exprs: tuple[sympy.Expr, ...]
    coefficients: np.ndarray
    _basis: Callable[..., Any]

    def basis(self, t: np.ndarray) -> np.ndarray:
        """phi_q at times ``t`` (T,), shaped (T, Q).

        Parameters
        ----------
        t : numpy.ndarray
            Times (s), shaped (T,).
        """
        t = np.asarray(t, dtype=float)
        if not self.basis_exprs:  # a formation at rest at the origin: no basis functions
            return np.zeros((*t.shape, 0))
        values = self._basis(t)
        return np.stack([np.broadcast_to(np.asarray(v, float), t.shape) for v in values], axis=-1)


def separate(formation: ExpressionFormation) -> SeparableFormation | None:
    """The separable form of ``formation``, or None when it has none (or too many terms).

    Parameters
    ----------
    formation : ExpressionFormation
        The formation to write as sum_q c_iq phi_q(t).

    Examples
    --------
    >>> from shoal.formation import formation_from_expressions
    >>> f = formation_from_expressions(3, ["2*cos(t + 2*pi*i/N)", "t"])
    >>> s = separate(f)
    >>> s.basis_exprs, s.coefficients.shape
    ((sin(t), cos(t), t, 1), (3, 2, 3, 4))
    """
    if formation.switches:
        return None
    per_agent = {AGENT}
    constants: dict[sympy.Symbol, Any] = {COUNT: formation.n_agents}
    for name, symbol in formation.symbols.items():
        value = formation.parameters[name]
        if isinstance(value, np.ndarray):
            per_agent.add(symbol)
        else:
            constants[symbol] = sympy.Float(float(value), 17)
    components = (formation.position, formation.velocity, formation.acceleration)
    basis: list[sympy.Expr] = []
    terms: dict[tuple[int, int, int], sympy.Expr] = {}
    for c, exprs in enumerate(components):
        for axis, expr in enumerate(exprs):
            split = _split_sums(sympy.sympify(expr).subs(constants))
            if _expanded_terms(split) > 4 * MAX_BASIS:
                return None
            for term in sympy.Add.make_args(sympy.expand(split, trig=False)):
                if term == 0:
                    continue
                coeff, time_part = term.as_independent(TIME, as_Add=False)
                if time_part.free_symbols & per_agent:
                    return None
                if time_part not in basis:
                    if len(basis) == MAX_BASIS:
                        return None
                    basis.append(time_part)
                key = (axis, c, basis.index(time_part))
                terms[key] = terms.get(key, sympy.Integer(0)) + coeff
    agents = np.arange(formation.n_agents)
    params = [formation.parameters[name] for name in formation.symbols]
    per_agent_args = [AGENT, *[s for s in formation.symbols.values() if s in per_agent]]
    per_agent_values = [agents + 1.0, *[p for p in params if isinstance(p, np.ndarray)]]
    coefficients = np.zeros((formation.n_agents, formation.dimension, 3, len(basis)))
    for (axis, c, q), coeff in terms.items():
        func = sympy.lambdify(per_agent_args, coeff, modules="numpy", dummify=True)
        coefficients[:, axis, c, q] = np.broadcast_to(
            np.asarray(func(*per_agent_values), dtype=float), agents.shape
        )
    if not np.all(np.isfinite(coefficients)):
        return None
    return SeparableFormation(
        tuple(basis), coefficients, sympy.lambdify([TIME], list(basis), modules="numpy")
    )


def _expanded_terms(expr: sympy.Expr) -> int:
    """An upper estimate of the terms ``sympy.expand`` makes of ``expr``, without expanding.

    A power (a_1 + ... + a_k)**n expands into C(n + k - 1, k - 1) terms, a product into
    the product of its factors' counts: estimated first, so that a power of a long sum is
    never expanded (it is not separable into a few terms anyway).
    """
    if isinstance(expr, sympy.Add):
        return sum(_expanded_terms(a) for a in expr.args)
    if isinstance(expr, sympy.Mul):
        count = 1
        for a in expr.args:
            count *= _expanded_terms(a)
            if count > 10**6:
                break
        return count
    if isinstance(expr, sympy.Pow) and expr.exp.is_Integer and int(expr.exp) > 1:
        k = _expanded_terms(expr.base)
        return math.comb(int(expr.exp) + k - 1, k - 1) if k > 1 else 1
    return 1


def _split_sums(expr: sympy.Expr) -> sympy.Expr:
    """Separate time and agent inside sin, cos and exp by the addition identities."""

    def parts(arg: sympy.Expr) -> tuple[sympy.Expr, sympy.Expr]:
        timed = [a for a in sympy.Add.make_args(arg) if a.has(TIME)]
        return sympy.Add(*timed), sympy.Add(
            *[a for a in sympy.Add.make_args(arg) if not a.has(TIME)]
        )

    def splittable(node: sympy.Basic) -> bool:
        if not isinstance(node, (sympy.sin, sympy.cos, sympy.exp)):
            return False
        timed, rest = parts(sympy.expand(node.args[0]))
        return timed != 0 and rest != 0

    def split(node: sympy.Basic) -> sympy.Expr:
        timed, rest = parts(sympy.expand(node.args[0]))
        if isinstance(node, sympy.exp):
            return sympy.exp(timed) * sympy.exp(rest)
        if isinstance(node, sympy.sin):
            return sympy.sin(timed) * sympy.cos(rest) + sympy.cos(timed) * sympy.sin(rest)
        return sympy.cos(timed) * sympy.cos(rest) - sympy.sin(timed) * sympy.sin(rest)

    return expr.replace(splittable, split)
