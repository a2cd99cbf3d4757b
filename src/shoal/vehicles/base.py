"""The vehicle extension point: a state layout and a derivative given the outer loop's command.

A model is a small class with three methods; the engine never changes for a new one.
States are tuples of arrays shaped (..., agent, ...); any leading batch axes pass through.
A model may also declare a compiled twin, :class:`FastPath`, which the engine's one compiled
RK4 loop (:mod:`shoal.sim.compiled_rk4`) is generated from.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

State = tuple[np.ndarray, ...]


@runtime_checkable
class VehicleModel(Protocol):
    """What the simulator needs of a vehicle model."""

    def initial_state(self, position: np.ndarray, velocity: np.ndarray) -> State:
        """The model's state from earth-frame position and velocity, each (..., agent, axis)."""
        ...

    def outer_state(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        """Earth-frame position and velocity (..., agent, axis): what the outer loop sees."""
        ...

    def derivative(self, t: float, state: State, command: np.ndarray) -> State:
        """d/dt of ``state`` when the outer loop commands acceleration ``command``."""
        ...


@dataclass(frozen=True, eq=False)
class FastPath:
    """A vehicle model's compiled twin: what the compiled RK4 loop is generated from.

    The loop holds each run's fleet state as one array (run, agent, ``width``) and calls, for
    every agent at every RK4 stage, ``view`` (what the outer loop sees: the formation errors)
    and, after the protocol, ``rates`` (the state's derivative). Both are numba functions
    compiled with ``inline="always"`` and write into the arrays they are given.

    Attributes
    ----------
    kind : str
        A short identifier, part of the generated loop's name (and of numba's cache file).
    width : int
        State floats per agent.
    view : numba function
        ``view(b, i, y, p, mx, mv, bm, ex, ev, aux)``: from agent i's stage state ``y[b, i]``
        and parameters ``p``, write ``ex[b, i] = position - mx[bm, i]`` and ``ev[b, i] =
        velocity - mv[bm, i]`` (earth frame), and anything ``rates`` reuses into
        ``aux[b, i]``.
    rates : numba function
        ``rates(b, i, y, u, p, f, aux, dy)``: write d/dt ``y[b, i]`` into ``dy[b, i]`` given
        the commanded acceleration ``u[b, i]`` and this stage's forcing ``f`` (F,).
    parameters : numpy.ndarray
        (1 or runs, P): one row shared by every run, or one per run.
    forcing : callable
        ``forcing(times)`` for stage times (K, 3): the external inputs at each, shaped
        (1 or runs, K, 3, F) (F may be 0).
    aux_width : int
        Floats of ``aux`` per agent.
    parallel_min_values : int
        Spread the agent loops over the cores from this many state floats per run (agents
        times ``width``); below it the threads cost more than they save.
    pack : callable
        State tuple (..., agent, *) -> one array (..., agent, width).
    unpack : callable
        One array (..., agent, width) -> the state tuple.
    """

    kind: str
    width: int
    view: Any
    rates: Any
    parameters: np.ndarray
    forcing: Callable[[np.ndarray], np.ndarray]
    aux_width: int
    parallel_min_values: int
    pack: Callable[[State], np.ndarray]
    unpack: Callable[[np.ndarray], State]


def no_forcing(times: np.ndarray) -> np.ndarray:
    """Forcing of a vehicle without external inputs: (1, K, 3, 0)."""
    return np.zeros((1, *times.shape, 0))


def pack_parts(state: State) -> np.ndarray:
    """The state tuple's parts side by side on the last axis (a copy)."""
    return np.concatenate([np.asarray(part, dtype=float) for part in state], axis=-1)


def unpack_parts(*widths: int) -> Callable[[np.ndarray], State]:
    """The inverse of :func:`pack_parts` for parts of these widths (contiguous copies)."""
    edges = np.cumsum((0, *widths))

    def unpack(packed: np.ndarray) -> State:
        return tuple(
            np.ascontiguousarray(packed[..., lo:hi]) for lo, hi in itertools.pairwise(edges)
        )

    return unpack
