"""The vehicle contract: a state layout and a derivative given the outer loop's command.

A kind derives from :class:`Vehicle` and gives three methods; the engine never changes for
a new one.
States are tuples of arrays shaped (..., agent, ...); any leading batch axes pass through.
A model may also declare a compiled twin, :class:`FastPath`, which the engine's one compiled
RK4 loop (:mod:`shoal.sim.compiled_rk4`) is generated from.
"""

from __future__ import annotations

import itertools
from abc import ABC, abstractmethod
from collections.abc import Callable, Hashable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from shoal.errors import ScenarioError

if TYPE_CHECKING:
    from shoal.vehicles.capability import Capability, IdealPath
    from shoal.vehicles.hulls import Hull

State = tuple[np.ndarray, ...]


class Vehicle(ABC):
    """What the engine, ``design``, the capability check, the CLI and the sweep need of a vehicle.

    A kind derives from this (a frozen dataclass, usually) and gives the three abstract
    methods; the defaults below are a vehicle's without a compiled twin, per-run
    parameters, a hull or dataset variables of its own. The parameters are documented here
    once; implementations refer here.
    """

    #: The registry name (the scenario file's ``[vehicle] model``).
    kind: ClassVar[str] = "custom"
    #: Whether this is the outer loop's own model (the fleet is then the ideal fleet).
    ideal: ClassVar[bool] = False
    #: Whether :meth:`capability` checks anything (``design`` then flies the ideal fleet).
    checks_capability: ClassVar[bool] = False

    @abstractmethod
    def initial_state(self, position: np.ndarray, velocity: np.ndarray) -> State:
        """The model's state from earth-frame position and velocity, each (..., agent, axis).

        Parameters
        ----------
        position, velocity : numpy.ndarray
            theta(0), each shaped (..., agent, axis).
        """

    @abstractmethod
    def outer_state(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        """Earth-frame position and velocity (..., agent, axis): what the outer loop sees.

        Parameters
        ----------
        state : State
            The vehicle's state tuple.
        """

    @abstractmethod
    def derivative(self, t: float, state: State, command: np.ndarray) -> State:
        """d/dt of ``state`` when the outer loop commands acceleration ``command``.

        Parameters
        ----------
        t : float
            Time (s).
        state : State
            The vehicle's state tuple.
        command : numpy.ndarray
            The commanded acceleration u, shaped (..., agent, axis).
        """

    @property
    def runs(self) -> int:
        """How many runs the parameters describe (1: shared by any number of runs)."""
        return 1

    @property
    def limits(self) -> tuple[float, ...] | None:
        """The actuators' limits (force, force, moment; or as the kind says); None: none."""
        return None

    @property
    def hull(self) -> Hull | None:
        """The nominal hull the controller is built on (None for a vehicle without one)."""
        return None

    def describe(self) -> str:
        """One line for summaries (the class name by default)."""
        return type(self).__name__

    def fast_path(self, n_axes: int) -> FastPath | None:
        """The compiled twin for ``n_axes`` axes, or None: the numpy path runs (the default).

        Parameters
        ----------
        n_axes : int
            The formation's axes.
        """
        return None

    def recorded_state(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        """The earth position and velocity the dataset records (what the outer loop sees).

        A torpedo's outer loop sees the reference it tracks; its dataset records the hull.

        Parameters
        ----------
        state : State
            The saved states, each part with a leading time axis.
        """
        return self.outer_state(state)

    def extra_outputs(
        self, times: np.ndarray, states: State, command: np.ndarray
    ) -> dict[str, tuple]:
        """Dataset variables of the kind's own: name -> (dims, values, attributes); none here.

        Parameters
        ----------
        times : numpy.ndarray
            Output times (s), shaped (T,).
        states : State
            The saved states, each part with a leading time axis.
        command : numpy.ndarray
            The commanded acceleration at those times, (T, ..., agent, axis).
        """
        return {}

    def batch_key(self) -> Hashable:
        """What runs must share to be integrated in one batch (this model, by default)."""
        return id(self)

    @classmethod
    def stack(cls, members: tuple[Vehicle, ...]) -> Vehicle:
        """One model whose parameters have a row per run; refused by default.

        Parameters
        ----------
        members : tuple of Vehicle
            One model per run, all of this kind.
        """
        raise ScenarioError("vehicle", f"{cls.__name__} models cannot differ between runs")

    def capability(self, path: IdealPath) -> Capability | None:
        """Whether the hulls can fly what the ideal fleet's path demands; None: no check.

        Parameters
        ----------
        path : IdealPath
            The ideal fleet's path, with the disturbance gains of the shape and the centre.
        """
        return None

    def current_at(
        self, t: float | np.ndarray, shape: tuple[int, ...]
    ) -> tuple[np.ndarray, np.ndarray]:
        """The sea current's velocity and acceleration in the plane, ``shape + (2,)`` each; none here.

        Parameters
        ----------
        t : float or numpy.ndarray
            Time (s), or times.
        shape : tuple of int
            The leading shape of the values.
        """
        return np.zeros((*shape, 2)), np.zeros((*shape, 2))


@dataclass(frozen=True, eq=False)
class FastPath:
    """A vehicle model's compiled twin: what the compiled RK4 loop is generated from.

    The loop holds each run's fleet state as one array (run, agent, ``width``) and calls, at
    every RK4 stage, ``view`` (what the outer loop sees: the formation errors) and, after
    the protocol, ``rates`` (the state's derivative), each once over every run and agent
    (a call per agent would cost a reference-count update per array argument: measured 3.8x
    slower). Both are numba functions compiled with ``inline="always"``, loop over agents
    with ``prange`` (spread over the cores in the parallel loop) and write into the arrays
    they are given.

    Attributes
    ----------
    kind : str
        A short identifier, part of the generated loop's name (and of numba's cache file).
    width : int
        State floats per agent.
    view : numba function
        ``view(y, p, mx, mv, ex, ev, aux)``: from the stage state ``y`` (run, agent, width)
        and parameters ``p`` (1 or runs, P), write ``ex = position - mx`` and ``ev =
        velocity - mv`` (earth frame; mx, mv have 1 or runs rows), and anything ``rates``
        reuses into ``aux``.
    rates : numba function
        ``rates(y, u, p, f, k, s, aux, dy)``: write d/dt ``y`` into ``dy`` given the
        commanded acceleration ``u`` and the forcing ``f[run, k, s]`` (1 or runs rows) of
        stage time s of step k.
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
    """Forcing of a vehicle without external inputs: (1, K, 3, 0).

    Parameters
    ----------
    times : numpy.ndarray
        Stage times (s), (K, 3).
    """
    return np.zeros((1, *times.shape, 0))


def pack_parts(state: State) -> np.ndarray:
    """The state tuple's parts side by side on the last axis (a copy).

    Parameters
    ----------
    state : State
        A state tuple whose parts are (..., agent, *).
    """
    return np.concatenate([np.asarray(part, dtype=float) for part in state], axis=-1)


def unpack_parts(*widths: int) -> Callable[[np.ndarray], State]:
    """The inverse of :func:`pack_parts` for parts of these widths (contiguous copies)."""
    edges = np.cumsum((0, *widths))

    def unpack(packed: np.ndarray) -> State:
        return tuple(
            np.ascontiguousarray(packed[..., lo:hi]) for lo, hi in itertools.pairwise(edges)
        )

    return unpack


@dataclass(frozen=True)
class BuildContext:
    """What a vehicle kind's scenario builder may need besides its own ``[vehicle]`` table.

    Attributes
    ----------
    n_agents, dimension : int
        The fleet's size and number of axes.
    duration : float
        Seconds simulated (random processes are realised over it).
    environment : EnvironmentSpec
        The validated ``[environment]`` section.
    """

    n_agents: int
    dimension: int
    duration: float
    environment: Any


def refuse_current(context: BuildContext, kind: str) -> None:
    """A kind without a hull: a current in the environment is an error.

    Parameters
    ----------
    context : BuildContext
        The scenario's context (its environment is checked).
    kind : str
        The vehicle kind named in the error.
    """
    if context.environment.current is not None:
        raise ScenarioError(
            "environment.current", f"acts on the hull: a {kind} has none (use model = 'auv3dof')"
        )
    if context.environment.current_feedforward:
        raise ScenarioError("environment.current_feedforward", "needs environment.current")


def stack_runs(models: Any) -> Any:
    """One vehicle model for a batch: a model shared by every run, or one model per run.

    A sequence whose members are one object is that object. Otherwise the members must be
    of one kind that can stack (a classmethod ``stack(members)`` giving one model whose
    parameters have a row per run).

    Parameters
    ----------
    models : sequence
        One vehicle model per run, all of one kind.

    Raises
    ------
    ScenarioError
        Mixed kinds, or a kind that cannot differ between runs.
    """
    if not isinstance(models, list | tuple):
        return models
    members = tuple(models)
    if not members:
        raise ScenarioError("vehicle", "an empty sequence of vehicle models")
    if all(m is members[0] for m in members):
        return members[0]
    kinds = {type(m) for m in members}
    if len(kinds) > 1:
        names = ", ".join(sorted(k.__name__ for k in kinds))
        raise ScenarioError("vehicle", f"the runs of one batch mix vehicle kinds ({names})")
    return type(members[0]).stack(members)
