"""The formation expression language: a whitelist over Python's ``ast``, compiled to sympy.

Nothing in a scenario file is executed. The text is parsed with :func:`ast.parse` and the
tree is walked here: only numbers, declared names, whitelisted functions and arithmetic are
accepted, and the sympy expression is *built* node by node from that tree (sympy never
parses the text). Constants whose evaluation would explode (``9**9**9**9``) are refused
before they are computed.

Discontinuous primitives become *switches*: ``sign(g)`` is replaced by a symbol ``s`` that is
piecewise constant in time, the right-continuous sign of ``g`` (docs/theory.md §6). ``abs(g)`` is
``g * s``, ``min``/``max`` and the comparisons of ``piecewise`` are written with switches too.
Symbolic derivatives then hold exactly on every smooth piece, and the zeros of each ``g``
are the breakpoints where ``m_v'`` may jump.

Grammar (documented for users in docs/scenarios.md)::

    expr  := number | name | expr (+ - * / ** %) expr | -expr | +expr | call
    call  := f(expr, ...)   f in sin cos tan asin acos atan atan2 sinh cosh tanh exp log
                            sqrt abs sign min max piecewise
    piecewise(cond1, value1, cond2, value2, ..., otherwise)
    cond  := expr (< <= > >=) expr [chained] | cond and cond | cond or cond | not cond
"""

from __future__ import annotations

import ast
import math

import sympy

from shoal.errors import ScenarioError
from shoal.formation.grammar import (
    _UNARY,
    AGENT,
    COUNT,
    FUNCTIONS,
    MAX_CONSTANT_DIGITS,
    MAX_DEPTH,
    MAX_LENGTH,
    MAX_NODES,
    TIME,
    Switch,
    _describe,
)
from shoal.limits import MAX_SYMBOLIC_POWER


class ExpressionCompiler:
    """Compiles expression text to sympy, sharing switches across the expressions given.

    Parameters
    ----------
    parameters : iterable of str
        Declared parameter names (scalars or per-agent lists; the compiler does not care).
    """

    def __init__(self, parameters: frozenset[str] | set[str] | tuple[str, ...] = ()) -> None:
        # internal names: sympy's numeric printer puts every symbol's name into the
        # generated code's namespace, where a parameter called 'select' or 'less' would
        # replace the numpy function that piecewise() is printed with
        self.parameters = {name: sympy.Symbol(f"_p_{name}", real=True) for name in parameters}
        self.switches: list[Switch] = []
        self._switch_of: dict[sympy.Expr, sympy.Symbol] = {}
        self._text = ""
        self._where = ""

    # ------------------------------------------------------------------ public
    def compile(self, text: str, where: str) -> sympy.Expr:
        """Parse and validate ``text``; return its sympy expression.

        Parameters
        ----------
        text : str
            The expression, e.g. ``"r*sin(w*t + 2*pi*(i-1)/N)"``.
        where : str
            Key path for error messages, e.g. ``"formation.position[0]"``.

        Raises
        ------
        ScenarioError
            Quoting the expression and pointing at the offending token.
        """
        self._text, self._where = text, where
        if not isinstance(text, str):
            raise ScenarioError(where, f"expected an expression string, got {type(text).__name__}")
        if len(text) > MAX_LENGTH:
            raise ScenarioError(where, f"expression longer than {MAX_LENGTH} characters")
        if not text.strip():
            raise ScenarioError(where, "empty expression")
        try:
            tree = ast.parse(text.strip(), mode="eval")
        except SyntaxError as exc:
            col = (exc.offset or 1) - 1
            raise ScenarioError(where, f"syntax error in {text!r} at column {col + 1}") from None
        except (RecursionError, MemoryError, ValueError):
            raise ScenarioError(where, f"expression {text!r} is nested too deeply") from None
        for count, _ in enumerate(ast.walk(tree), start=1):
            if count > MAX_NODES:
                raise ScenarioError(where, f"expression has more than {MAX_NODES} terms")
        expr = self._build(tree.body, depth=0)
        if isinstance(expr, sympy.logic.boolalg.Boolean) and not isinstance(expr, sympy.Expr):
            raise ScenarioError(
                where, f"a condition is not a value in {text!r}; use piecewise(...)"
            )
        return expr

    @property
    def symbols(self) -> dict[str, sympy.Symbol]:
        """The parameter symbols by name."""
        return dict(self.parameters)

    # ------------------------------------------------------------------ helpers
    def _fail(self, node: ast.AST, message: str) -> ScenarioError:
        col = getattr(node, "col_offset", None)
        token = ast.get_source_segment(self._text.strip(), node) if col is not None else None
        at = f" at column {col + 1}" if col is not None else ""
        near = f" ({token!r})" if token and len(token) <= 40 else ""
        return ScenarioError(self._where, f"{message} in {self._text!r}{at}{near}")

    def _switch(self, argument: sympy.Expr) -> sympy.Symbol:
        argument = sympy.sympify(argument)
        if argument.is_number:
            value = float(argument)
            return sympy.Integer(0 if value == 0 else (1 if value > 0 else -1))
        if argument in self._switch_of:
            return self._switch_of[argument]
        symbol = sympy.Symbol(f"_switch{len(self.switches)}", real=True)
        self.switches.append(Switch(symbol, argument))
        self._switch_of[argument] = symbol
        return symbol

    # ------------------------------------------------------------------ tree walk
    def _build(self, node: ast.AST, depth: int) -> sympy.Basic:
        value = self._build_node(node, depth)
        if not isinstance(value, sympy.Expr):
            return value
        # every part must be finite: 1/0.0, log(0), tan(pi/2), tan(atan2(t, 0)) hold zoo
        if value.has(sympy.zoo, sympy.nan, sympy.oo, -sympy.oo):
            raise self._fail(node, "the value is infinite or undefined")
        # a constant part must stay in the range of a double: sympy keeps exp(10**10) exact,
        # and arithmetic on it (exp(10**10) % 3) then runs for minutes
        if value.is_number:
            try:
                exact = isinstance(value, sympy.Rational | sympy.Float)
                magnitude = abs(float(value)) if exact else abs(complex(value.evalf(15)))
            except (TypeError, ValueError, OverflowError):
                magnitude = math.inf
            if not magnitude < 10.0**MAX_CONSTANT_DIGITS:
                raise self._fail(node, "constant too large")
        # every part must be real: sqrt(-1), log(-1), (-8)**(1/3) are complex constants,
        # and sympy writes sqrt(-i) (i > 0) as I*sqrt(i)
        if value.has(sympy.I) or (value.is_number and _complex_constant(value)):
            raise self._fail(node, "the value is complex, not a real number")
        return value

    def _build_node(self, node: ast.AST, depth: int) -> sympy.Basic:
        if depth > MAX_DEPTH:
            raise self._fail(node, f"expression nested deeper than {MAX_DEPTH} levels")
        d = depth + 1
        if isinstance(node, ast.Constant):
            return self._constant(node)
        if isinstance(node, ast.Name):
            return self._name(node)
        if isinstance(node, ast.UnaryOp):
            if isinstance(node.op, ast.USub):
                return -self._value(node.operand, d)
            if isinstance(node.op, ast.UAdd):
                return self._value(node.operand, d)
            if isinstance(node.op, ast.Not):
                return sympy.Not(self._condition(node.operand, d))
            raise self._fail(node, "operator not allowed")
        if isinstance(node, ast.BinOp):
            return self._binary(node, d)
        if isinstance(node, ast.Call):
            return self._call(node, d)
        if isinstance(node, ast.Compare | ast.BoolOp):
            return self._condition(node, d)
        raise self._fail(node, f"{_describe(node)} not allowed")

    def _value(self, node: ast.AST, depth: int) -> sympy.Expr:
        value = self._build(node, depth)
        if not isinstance(value, sympy.Expr):
            raise self._fail(node, "a condition cannot be used as a value")
        return value

    def _constant(self, node: ast.Constant) -> sympy.Expr:
        value = node.value
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self._fail(node, f"{type(value).__name__} constant not allowed")
        if isinstance(value, float):
            if not math.isfinite(value):
                raise self._fail(node, "constant is not finite")
            return sympy.Float(value)
        if value and math.log10(abs(value)) > MAX_CONSTANT_DIGITS:
            raise self._fail(node, "constant too large")
        return sympy.Integer(value)

    def _name(self, node: ast.Name) -> sympy.Expr:
        name = node.id
        if name.startswith("_"):
            raise self._fail(node, f"name {name!r} not allowed (names may not start with '_')")
        if name == "t":
            return TIME
        if name == "i":
            return AGENT
        if name == "N":
            return COUNT
        if name == "pi":
            return sympy.pi
        if name == "e":
            return sympy.E
        if name in self.parameters:
            return self.parameters[name]
        if name in FUNCTIONS:
            raise self._fail(node, f"function {name!r} used without arguments")
        known = ", ".join(sorted(["t", "i", "N", "pi", "e", *self.parameters]))
        raise self._fail(node, f"unknown name {name!r} (known: {known})")

    def _binary(self, node: ast.BinOp, depth: int) -> sympy.Expr:
        left = self._value(node.left, depth)
        right = self._value(node.right, depth)
        op = node.op
        if isinstance(op, ast.Add):
            return left + right
        if isinstance(op, ast.Sub):
            return left - right
        if isinstance(op, ast.Mult):
            return left * right
        if isinstance(op, ast.Div):
            if right.is_zero:
                raise self._fail(node, "division by zero")
            return left / right
        if isinstance(op, ast.Pow):
            if left.is_number and right.is_number:
                _check_power(self, node, left, right)
            elif right.is_number and right.is_integer and abs(right) > MAX_SYMBOLIC_POWER:
                # (t + 1)**(10**10): its expansion and derivatives grow with the exponent
                raise self._fail(
                    node,
                    f"integer power above {MAX_SYMBOLIC_POWER} of a varying value "
                    "(expression growth)",
                )
            return left**right
        if isinstance(op, ast.Mod):
            if right.is_zero:
                raise self._fail(node, "modulo by zero")
            if not right.is_number:
                raise self._fail(node, "'%' needs a constant right-hand side")
            # x % c = x - c*floor(x/c): jumps where x/c crosses an integer; written with a
            # switch would need infinitely many, so only agent-index arithmetic is allowed.
            if left.has(TIME):
                raise self._fail(node, "'%' of a time-dependent value is not allowed")
            return sympy.Mod(left, right)
        raise self._fail(node, "operator not allowed")

    def _call(self, node: ast.Call, depth: int) -> sympy.Expr:
        if not isinstance(node.func, ast.Name):
            raise self._fail(node, "attribute access not allowed: only plain function calls")
        name = node.func.id
        if name not in FUNCTIONS:
            if name.startswith("_"):
                raise self._fail(node.func, f"name {name!r} not allowed")
            allowed = ", ".join(sorted(FUNCTIONS))
            raise self._fail(node.func, f"unknown function {name!r} (allowed: {allowed})")
        if node.keywords:
            raise self._fail(node, f"{name}() takes no keyword arguments")
        if any(isinstance(a, ast.Starred) for a in node.args):
            raise self._fail(node, f"{name}() takes no starred arguments")
        args = node.args
        if name == "piecewise":
            return self._piecewise(node, depth)
        values = [self._value(a, depth) for a in args]
        if name in _UNARY or name in ("abs", "sign"):
            if len(values) != 1:
                raise self._fail(node, f"{name}() takes exactly one argument")
            (x,) = values
            if name == "sign":
                return self._switch(x)
            if name == "abs":
                return x * self._switch(x)
            return _UNARY[name](x)
        if name == "atan2":
            if len(values) != 2:
                raise self._fail(node, "atan2() takes two arguments (y, x)")
            return sympy.atan2(values[0], values[1])
        # min / max of two or more values, as a chain of switched pairs
        if len(values) < 2:
            raise self._fail(node, f"{name}() takes at least two arguments")
        result = values[0]
        for other in values[1:]:
            s = self._switch(result - other)
            half_sum, half_gap = (result + other) / 2, (result - other) / 2
            result = half_sum + s * half_gap if name == "max" else half_sum - s * half_gap
        return result

    def _piecewise(self, node: ast.Call, depth: int) -> sympy.Expr:
        args = node.args
        if len(args) < 3 or len(args) % 2 == 0:
            raise self._fail(
                node, "piecewise() takes (cond1, value1, cond2, value2, ..., otherwise)"
            )
        pieces = []
        for k in range(0, len(args) - 1, 2):
            pieces.append((self._value(args[k + 1], depth), self._condition(args[k], depth)))
        pieces.append((self._value(args[-1], depth), sympy.true))
        return sympy.Piecewise(*pieces)

    def _condition(self, node: ast.AST, depth: int) -> sympy.Basic:
        if depth > MAX_DEPTH:
            raise self._fail(node, f"expression nested deeper than {MAX_DEPTH} levels")
        d = depth + 1
        if isinstance(node, ast.BoolOp):
            parts = [self._condition(v, d) for v in node.values]
            return sympy.And(*parts) if isinstance(node.op, ast.And) else sympy.Or(*parts)
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.Not):
            return sympy.Not(self._condition(node.operand, d))
        if isinstance(node, ast.Compare):
            terms = [self._value(node.left, d)] + [self._value(c, d) for c in node.comparators]
            parts = []
            for op, left, right in zip(node.ops, terms[:-1], terms[1:], strict=True):
                s = self._switch(left - right)
                if isinstance(op, ast.Lt):
                    parts.append(sympy.StrictLessThan(s, 0))
                elif isinstance(op, ast.LtE):
                    parts.append(sympy.LessThan(s, 0))
                elif isinstance(op, ast.Gt):
                    parts.append(sympy.StrictGreaterThan(s, 0))
                elif isinstance(op, ast.GtE):
                    parts.append(sympy.GreaterThan(s, 0))
                else:
                    raise self._fail(node, "only <, <=, > and >= comparisons are allowed")
            return sympy.And(*parts)
        raise self._fail(node, "expected a condition (a comparison)")


def _check_power(
    compiler: ExpressionCompiler, node: ast.AST, base: sympy.Expr, exponent: sympy.Expr
) -> None:
    """Refuse constant powers whose value would be astronomically large or small."""
    try:
        b = abs(complex(base))
        x = float(sympy.re(exponent))
    except (TypeError, ValueError, OverflowError):
        raise compiler._fail(node, "constant power out of range") from None
    if b == 0:
        if x < 0:
            raise compiler._fail(node, "zero to a negative power")
        return
    if abs(x * math.log10(b)) > MAX_CONSTANT_DIGITS:
        raise compiler._fail(node, "constant too large")


def _complex_constant(value: sympy.Expr) -> bool:
    """Whether the constant ``value`` is not a real number.

    sympy answers ``is_extended_real`` False for sqrt(-1), but None where it cannot decide:
    (-8)**pi is 8**pi (cos pi^2 + i sin pi^2). Undecided, the value is evaluated to 30
    digits and its imaginary part compared with its size (relative 1e-12: a real value
    that sympy cannot simplify evaluates with an imaginary part at the 30-digit floor).

    Parameters
    ----------
    value : sympy.Expr
        A number (``value.is_number``) whose magnitude was checked to fit a double.
    """
    real = value.is_extended_real
    if real is not None:
        return not real
    z = complex(value.evalf(30))
    return abs(z.imag) > 1e-12 * abs(z)
