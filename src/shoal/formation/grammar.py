"""The language of formation expressions: its symbols, its functions and its limits.

``t``, ``i`` and ``N`` (time, agent from 1, fleet size), the functions an expression may
call, the size limits every expression is checked against before it is compiled, and the
names of the Python constructs it refuses (:mod:`shoal.formation.expressions` parses).
"""

from __future__ import annotations

import ast
from dataclasses import dataclass

import sympy

#: Longest accepted expression, in characters.
MAX_LENGTH = 2000


#: Deepest accepted syntax tree.
MAX_DEPTH = 40


#: Most accepted syntax-tree nodes.
MAX_NODES = 1000


#: Largest accepted decimal exponent of a constant (|x| < 10**MAX_CONSTANT_DIGITS).
MAX_CONSTANT_DIGITS = 300


TIME = sympy.Symbol("t", real=True)


AGENT = sympy.Symbol("i", real=True, positive=True)


COUNT = sympy.Symbol("N", real=True, positive=True)


RESERVED = frozenset({"t", "i", "N", "pi", "e"})


_UNARY = {
    "sin": sympy.sin,
    "cos": sympy.cos,
    "tan": sympy.tan,
    "asin": sympy.asin,
    "acos": sympy.acos,
    "atan": sympy.atan,
    "sinh": sympy.sinh,
    "cosh": sympy.cosh,
    "tanh": sympy.tanh,
    "exp": sympy.exp,
    "log": sympy.log,
    "sqrt": sympy.sqrt,
}


FUNCTIONS = frozenset({*_UNARY, "atan2", "abs", "sign", "min", "max", "piecewise"})


@dataclass(frozen=True)
class Switch:
    """A piecewise-constant symbol: the right-continuous sign of ``argument``.

    Attributes
    ----------
    symbol : sympy.Symbol
        Stands for the switch value (+1, -1, or 0 where ``argument`` vanishes identically).
    argument : sympy.Expr
        The function of t (and of the agent) whose zeros are the breakpoints. It may contain
        earlier switches (never later ones).
    """

    symbol: sympy.Symbol
    argument: sympy.Expr


def _describe(node: ast.AST) -> str:
    names = {
        ast.Attribute: "attribute access",
        ast.Subscript: "subscript",
        ast.Lambda: "lambda",
        ast.ListComp: "comprehension",
        ast.GeneratorExp: "comprehension",
        ast.SetComp: "comprehension",
        ast.DictComp: "comprehension",
        ast.List: "list",
        ast.Tuple: "tuple",
        ast.Dict: "dict",
        ast.Set: "set",
        ast.IfExp: "if-expression (use piecewise)",
        ast.NamedExpr: "assignment",
        ast.JoinedStr: "string",
        ast.Await: "await",
        ast.Yield: "yield",
        ast.Starred: "starred expression",
        ast.Slice: "slice",
    }
    for kind, label in names.items():
        if isinstance(node, kind):
            return label
    return type(node).__name__
