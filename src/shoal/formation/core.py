"""Time-varying formations m_i(t) = [m_ix, m_iv] per axis (paper §2.3, docs/theory.md §2).

A formation is anything that returns m_x, m_v and m_v' for all agents at time t, as arrays
shaped (..., agent, axis), and the breakpoints on [t0, t1] where m_v' may jump. Two kinds
live in this package: :class:`ExpressionFormation` here (text expressions, exact symbolic
derivatives; :mod:`shoal.formation.building` makes one from text and checks its values)
and :class:`~shoal.formation.callable_formation.CallableFormation` (Python functions).

Evaluating a smooth piece (docs/theory.md §6): an integrator step lands on the breakpoints and
passes ``reference`` = a time inside the current piece (the step's midpoint); every switch
(``sign``, ``abs``, ``min``, ``max``, piecewise conditions) then takes that piece's value at
both ends of the step. Without ``reference`` a switch is right-continuous at t.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import sympy

from shoal.errors import ScenarioError
from shoal.formation.base import Formation, FormationState
from shoal.formation.grammar import AGENT, COUNT, TIME, Switch

#: Time step of the scan for switch zero crossings (s); a crossing pair closer than this
#: in time may be missed.
BREAKPOINT_SCAN_STEP = 0.005
#: Most scan times (the span over the scan step: 1e5 s of a formation with switches) and
#: most switch evaluations (scan times x agents) in the scan.
MAX_SCAN_TIMES = 20_000_000
MAX_SCAN_VALUES = 2_000_000_000
#: Most breakpoints on the simulated span (each is an extra integrator step).
MAX_BREAKPOINTS = 1_000_000


def position_derivative(
    formation: Formation, t: np.ndarray, reference: np.ndarray | None = None
) -> np.ndarray:
    """d/dt m_x at times ``t`` (T,), shaped (T, agent, axis).

    Exact for expression formations; a fourth-order central difference (step 1e-3 s)
    inside the piece for others.

    Parameters
    ----------
    formation : Formation
        The formation whose position offsets are differentiated.
    t : numpy.ndarray
        Times (s), shaped (T,).
    reference : numpy.ndarray, optional
        A time inside the smooth piece to evaluate, shaped like ``t``: switches take their
        sign there (right-continuous at ``t`` without it).
    """
    if isinstance(formation, ExpressionFormation):
        return formation.position_rate(t, reference)
    t = np.asarray(t, dtype=float)
    ref = t if reference is None else np.asarray(reference, dtype=float)
    h = 1e-3
    f = [formation.evaluate(t + k * h, ref).position for k in (-2, -1, 1, 2)]
    return (f[0] - 8 * f[1] + 8 * f[2] - f[3]) / (12 * h)


# ---------------------------------------------------------------------------- expressions
@dataclass(frozen=True)
class _Compiled:
    """A sympy expression per axis and its numpy function of (t, i, N, params, switches)."""

    exprs: tuple[sympy.Expr, ...]
    funcs: tuple[Callable[..., Any], ...]


@dataclass(frozen=True, eq=False)
class ExpressionFormation:
    """A formation written as expressions in t, i (1-based agent), N and named parameters.

    Parameters
    ----------
    n_agents : int
        N.
    position : sequence of sympy.Expr
        m_ix per axis.
    velocity : sequence of sympy.Expr
        m_iv per axis (given, or the exact derivative of ``position``).
    switches : sequence of Switch
        The piecewise-constant symbols the expressions use, inner before outer.
    parameters : mapping
        Parameter values: a float, or a length-N array (each agent's own value).
    symbols : mapping
        The sympy symbol of each parameter.
    velocity_given : bool
        Whether ``velocity`` came from the user (else it was derived exactly).
    source : mapping
        The original text, for reports.

    Notes
    -----
    Build one with :func:`~shoal.formation.building.formation_from_expressions`.
    """

    n_agents: int
    position: tuple[sympy.Expr, ...]
    velocity: tuple[sympy.Expr, ...]
    switches: tuple[Switch, ...]
    parameters: Mapping[str, float | np.ndarray]
    symbols: Mapping[str, sympy.Symbol]
    velocity_given: bool = False
    source: Mapping[str, Any] = field(default_factory=dict)
    _cache: dict[str, Any] = field(default_factory=dict, repr=False)

    @property
    def dimension(self) -> int:
        """Number of axes n."""
        return len(self.position)

    @property
    def acceleration(self) -> tuple[sympy.Expr, ...]:
        """m_iv' per axis, differentiating with every switch held constant (exact per piece)."""
        if "acc" not in self._cache:
            self._cache["acc"] = tuple(sympy.diff(v, TIME) for v in self.velocity)
        return self._cache["acc"]

    @property
    def position_rates(self) -> tuple[sympy.Expr, ...]:
        """d/dt m_ix per axis (exact per piece)."""
        if "rate" not in self._cache:
            self._cache["rate"] = tuple(sympy.diff(p, TIME) for p in self.position)
        return self._cache["rate"]

    @property
    def mismatch(self) -> tuple[sympy.Expr, ...]:
        """delta_i = m_iv - d/dt m_ix per axis (Theorem 1, condition 1)."""
        if "delta" not in self._cache:
            self._cache["delta"] = tuple(
                v - r for v, r in zip(self.velocity, self.position_rates, strict=True)
            )
        return self._cache["delta"]

    # ------------------------------------------------------------------ numerics
    def _arguments(self) -> list[sympy.Symbol]:
        return [TIME, AGENT, COUNT, *self.symbols.values(), *(s.symbol for s in self.switches)]

    def _compile(self, key: str, exprs: Sequence[sympy.Expr]) -> _Compiled:
        slot = f"numpy:{key}"
        if slot not in self._cache:
            args = self._arguments()
            # dummify: a parameter named like a numpy function (select, where) cannot
            # shadow the generated code's own calls
            funcs = tuple(
                sympy.lambdify(args, e, modules="numpy", cse=True, dummify=True) for e in exprs
            )
            self._cache[slot] = _Compiled(tuple(exprs), funcs)
        return self._cache[slot]

    def _switch_funcs(self) -> list[Callable[..., Any]]:
        if "switch" not in self._cache:
            # switch k's argument may hold only switches 0..k-1 (inner before outer)
            base = [TIME, AGENT, COUNT, *self.symbols.values()]
            inner = [s.symbol for s in self.switches]
            self._cache["switch"] = [
                sympy.lambdify(base + inner[:k], s.argument, modules="numpy", dummify=True)
                for k, s in enumerate(self.switches)
            ]
        return self._cache["switch"]

    def _agent_values(self, agents: np.ndarray) -> list[Any]:
        values = []
        for name in self.symbols:
            v = self.parameters[name]
            values.append(v[agents] if isinstance(v, np.ndarray) else v)
        return values

    def _switch_values(
        self, t: np.ndarray, agents: np.ndarray, params: list[Any], probe: bool = True
    ) -> list[np.ndarray]:
        """Switch values at (t, agent) (broadcast arrays).

        With ``probe`` a switch is right-continuous at a zero of its argument; without it
        (``t`` is a reference time inside a smooth piece) the sign at ``t`` is taken as is.
        """
        values: list[np.ndarray] = []
        for func in self._switch_funcs():
            g = np.asarray(func(t, agents + 1, self.n_agents, *params, *values), dtype=float)
            s = np.sign(g)
            if not probe:
                values.append(
                    np.broadcast_to(s, np.broadcast_shapes(np.shape(t), np.shape(agents)))
                )
                continue
            # Right-continuity at a zero of g (e.g. exactly on a breakpoint): probe just
            # to the right, where |g| grows past its value at t.
            step = 1e-9 * (1.0 + np.abs(t))
            g_right = np.asarray(
                func(t + step, agents + 1, self.n_agents, *params, *values), dtype=float
            )
            near = np.abs(g) < np.abs(g_right - g)
            if np.any(near):
                s = np.where(near, np.sign(g_right), s)
            values.append(np.broadcast_to(s, np.broadcast_shapes(np.shape(t), np.shape(agents))))
        return values

    def _evaluate(
        self, keys: Sequence[tuple[str, Sequence[sympy.Expr]]], t: Any, reference: Any
    ) -> list[np.ndarray]:
        # NaN and overflow are checked for (check_formation_values), not warned about
        with np.errstate(all="ignore"):
            return self._evaluate_quietly(keys, t, reference)

    def _evaluate_quietly(
        self, keys: Sequence[tuple[str, Sequence[sympy.Expr]]], t: Any, reference: Any
    ) -> list[np.ndarray]:
        """Each (key, expressions) of ``keys`` at ``t``, the switches evaluated once for all."""
        t_arr = np.asarray(t, dtype=float)
        scalar = t_arr.ndim == 0
        tt = np.atleast_1d(t_arr)[:, None]
        agents = np.arange(self.n_agents)[None, :]
        params = self._agent_values(agents[0])
        params = [p[None, :] if isinstance(p, np.ndarray) else p for p in params]
        ref = (
            tt if reference is None else np.atleast_1d(np.asarray(reference, dtype=float))[:, None]
        )
        switches = self._switch_values(ref, agents, params, probe=reference is None)
        shape = (tt.shape[0], self.n_agents)
        values = []
        for key, exprs in keys:
            compiled = self._compile(key, exprs)
            out = np.empty((*shape, len(exprs)))
            for axis, func in enumerate(compiled.funcs):  # the assignment broadcasts
                out[..., axis] = _real(func(tt, agents + 1, self.n_agents, *params, *switches))
            values.append(out[0] if scalar else out)
        return values

    def evaluate(self, t: Any, reference: Any = None) -> FormationState:
        """m_x, m_v, m_v' at ``t``; see :class:`Formation`.

        Parameters
        ----------
        t : float or array_like
            Time (s) or times shaped (T,).
        reference : array_like, optional
            A time inside the smooth piece to evaluate, shaped like ``t``: switches take
            their sign there (right-continuous at ``t`` without it).
        """
        position, velocity, acceleration = self._evaluate(
            [
                ("position", self.position),
                ("velocity", self.velocity),
                ("acceleration", self.acceleration),
            ],
            t,
            reference,
        )
        return FormationState(position, velocity, acceleration)

    def position_rate(self, t: Any, reference: Any = None) -> np.ndarray:
        """Exact d/dt m_x at ``t`` (per piece).

        Parameters
        ----------
        t : float or array_like
            Time (s) or times shaped (T,).
        reference : array_like, optional
            A time inside the smooth piece to evaluate, shaped like ``t``: switches take
            their sign there (right-continuous at ``t`` without it).
        """
        return self._evaluate([("rate", self.position_rates)], t, reference)[0]

    def breakpoints(self, t0: float, t1: float) -> np.ndarray:
        """Zero crossings in (t0, t1) of every switch argument, for every agent.

        Found by scanning at :data:`BREAKPOINT_SCAN_STEP` and bisecting each sign change to
        machine precision (all brackets at once).

        Parameters
        ----------
        t0, t1 : float
            The open interval of time searched (s).
        """
        if not self.switches or t1 <= t0:
            return np.empty(0)
        key = ("bp", float(t0), float(t1))
        if key in self._cache:
            return self._cache[key]
        n_scan = max(int(np.ceil((t1 - t0) / BREAKPOINT_SCAN_STEP)), 16) + 1
        if n_scan > MAX_SCAN_TIMES or n_scan * self.n_agents * len(self.switches) > MAX_SCAN_VALUES:
            raise ScenarioError(
                "simulation.duration",
                f"a formation with switches (sign, abs, min, max, piecewise) is scanned for its "
                f"breakpoints every {BREAKPOINT_SCAN_STEP} s: {t1 - t0:g} s would take "
                f"{n_scan:.3g} scan times for {self.n_agents} agents, more than this machine "
                "should spend; shorten the run",
            )
        grid = np.linspace(t0, t1, n_scan)
        found: list[np.ndarray] = []
        funcs = self._switch_funcs()
        chunk = max(1, 2_000_000 // n_scan)
        for start in range(0, self.n_agents, chunk):
            agents = np.arange(start, min(start + chunk, self.n_agents))
            params = self._agent_values(agents)
            for k in range(len(funcs)):
                positive = self._switch_positive(
                    k,
                    grid[:, None],
                    agents[None, :],
                    [p[None, :] if isinstance(p, np.ndarray) else p for p in params],
                )
                flips = np.argwhere(positive[1:] != positive[:-1])
                if flips.size == 0:
                    continue
                lo = grid[flips[:, 0]]
                hi = grid[flips[:, 0] + 1]
                who = agents[flips[:, 1]]
                bparams = self._agent_values(who)
                p_lo = positive[flips[:, 0], flips[:, 1]]
                for _ in range(64):
                    mid = 0.5 * (lo + hi)
                    p_mid = self._switch_positive(k, mid, who, bparams)
                    same = p_mid == p_lo
                    lo = np.where(same, mid, lo)
                    hi = np.where(same, hi, mid)
                found.append(hi)
        if not found:
            result = np.empty(0)
        else:
            times = np.sort(np.concatenate(found))
            keep = np.concatenate([[True], np.diff(times) > 1e-12 * (1.0 + np.abs(times[1:]))])
            times = times[keep]
            result = times[(times > t0) & (times < t1)]
            if result.size > MAX_BREAKPOINTS:
                raise ScenarioError(
                    "formation",
                    f"switches {result.size} times on [{t0:g}, {t1:g}] s, more than "
                    f"{MAX_BREAKPOINTS} (every one is an integrator step); use fewer switches "
                    "or a shorter run",
                )
        self._cache[key] = result
        return result

    def _switch_positive(
        self, k: int, t: np.ndarray, agents: np.ndarray, params: list[Any]
    ) -> np.ndarray:
        """Whether switch k's argument is >= 0 (inner switches right-continuous)."""
        with np.errstate(all="ignore"):
            return self._switch_positive_quietly(k, t, agents, params)

    def _switch_positive_quietly(
        self, k: int, t: np.ndarray, agents: np.ndarray, params: list[Any]
    ) -> np.ndarray:
        funcs = self._switch_funcs()
        inner = []
        for j in range(k):
            g = np.asarray(funcs[j](t, agents + 1, self.n_agents, *params, *inner), dtype=float)
            inner.append(np.where(g >= 0, 1.0, -1.0))
        g = np.asarray(funcs[k](t, agents + 1, self.n_agents, *params, *inner), dtype=float)
        return np.broadcast_to(g >= 0, np.broadcast_shapes(np.shape(t), np.shape(agents)))

    def agent_dependent_symbols(self) -> set[sympy.Symbol]:
        """Symbols whose value differs between agents.

        These are i, the per-agent parameters, and the switches whose argument involves either.
        """
        dependent = {AGENT} | {
            self.symbols[n] for n, v in self.parameters.items() if isinstance(v, np.ndarray)
        }
        for s in self.switches:
            if s.argument.free_symbols & dependent:
                dependent.add(s.symbol)
        return dependent


def _real(values: Any) -> Any:
    """Real values as they are; a complex one (Python's (-1)**pi) is NaN unless it is real.

    The NaN is then reported by :func:`~shoal.formation.building.check_formation_values`, instead of numpy dropping
    the imaginary part with a warning.
    """
    if not np.iscomplexobj(values):
        return values
    values = np.asarray(values)
    real = np.abs(values.imag) <= 1e-12 * (1.0 + np.abs(values.real))
    return np.where(real, values.real, np.nan)
