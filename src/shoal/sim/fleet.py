"""The fleet a run integrates: who hears whom, the gains, where it starts, which vehicles.

A :class:`Fleet` is the engine's first value (:func:`shoal.sim.engine.run`), in the style of
diffrax's ``diffeqsolve``: the values go in, the step settings and the channel follow as
keywords. ``Fleet.checked`` applies the rules a scenario file's values obey (shapes, finite
numbers, magnitudes) and names the field it refuses; a scenario gives its fleet with
:meth:`shoal.scenario.load.Scenario.fleet`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from shoal.errors import ScenarioError
from shoal.graph.topology import Topology
from shoal.limits import MAX_GAIN, MAX_STATE
from shoal.vehicles import IDEAL_VEHICLE, Vehicle
from shoal.vehicles.base import stack_runs


@dataclass(frozen=True, eq=False)
class Fleet:
    """The vehicles of a run (or a batch of runs) and what the protocol needs of them.

    Attributes
    ----------
    topology : Topology
        Receiver-row convention: W[i, j] > 0 means agent i hears agent j.
    K1, K2 : arrays (2,) or (batch, 2)
        Shared gains, or each run's.
    initial_position, initial_velocity : arrays (..., agent, axis)
        theta(0); a leading batch axis is a batch of runs.
    vehicle : Vehicle or sequence of Vehicle, optional
        The double integrator by default; one model shared by every run, or one model of one
        kind per run of a batch (an AUV each with its own hull, loop, limits and current).
    weights : array (batch, edge), optional
        Each run's w_ij, in the order of ``topology.edges``; the topology's own by default.
    """

    topology: Topology
    K1: np.ndarray
    K2: np.ndarray
    initial_position: np.ndarray
    initial_velocity: np.ndarray
    vehicle: Vehicle | Sequence[Vehicle] | None = None
    weights: np.ndarray | None = None

    def checked(self, n_agents: int, dimension: int) -> CheckedFleet:
        """The fleet with every value checked against a formation's agents and axes.

        Parameters
        ----------
        n_agents, dimension : int
            The formation's agents and axes, which the states must match.

        Raises
        ------
        ScenarioError
            Naming the field (``topology``, ``initial_position``, ``K1``, ``vehicle``, ...).
        """
        if not isinstance(self.topology, Topology):
            raise ScenarioError(
                "topology", f"expected a shoal Topology, got {type(self.topology).__name__}"
            )
        vehicle = IDEAL_VEHICLE if self.vehicle is None else stack_runs(self.vehicle)
        if not isinstance(vehicle, Vehicle):
            raise ScenarioError(
                "vehicle",
                "expected a shoal Vehicle (a subclass of shoal.vehicles.base.Vehicle), "
                f"got {type(vehicle).__name__}",
            )
        agents = self.topology.n_agents
        position = checked_states("initial_position", self.initial_position, agents)
        velocity = checked_states("initial_velocity", self.initial_velocity, agents)
        try:
            shape = np.broadcast_shapes(position.shape, velocity.shape)
        except ValueError:
            raise ScenarioError(
                "initial_velocity",
                f"shape {velocity.shape} does not match initial_position's {position.shape}",
            ) from None
        if n_agents != agents or dimension != shape[-1]:
            raise ScenarioError(
                "formation",
                f"is for {n_agents} agents and {dimension} axes; the states "
                f"have {agents} agents and {shape[-1]} axes",
            )
        runs = int(np.prod(shape[:-2], dtype=np.int64))
        if vehicle.runs not in (1, runs):
            raise ScenarioError(
                "vehicle", f"{vehicle.runs} vehicle models for a batch of {runs} runs"
            )
        weights = self.weights
        if weights is not None:
            # the loops index weights by (run, edge): a shared (edges,) row is (1, edges)
            edges = self.topology.edges[0].size
            weights = np.atleast_2d(_per_run_rows("weights", weights, edges, runs, low=0.0))
        return CheckedFleet(
            self.topology,
            _per_run_rows("K1", self.K1, 2, runs),
            _per_run_rows("K2", self.K2, 2, runs),
            position,
            velocity,
            vehicle,
            weights,
        )


@dataclass(frozen=True, eq=False)
class CheckedFleet:
    """A :class:`Fleet` whose values passed :meth:`Fleet.checked`: arrays, one vehicle model.

    Attributes
    ----------
    topology : Topology
        The communication graph.
    K1, K2 : numpy.ndarray
        (2,) or (runs, 2).
    initial_position, initial_velocity : numpy.ndarray
        (..., agent, axis).
    vehicle : Vehicle
        One model (stacked per run where the runs differ).
    weights : numpy.ndarray or None
        (1 or runs, edge).
    """

    topology: Topology
    K1: np.ndarray
    K2: np.ndarray
    initial_position: np.ndarray
    initial_velocity: np.ndarray
    vehicle: Vehicle
    weights: np.ndarray | None


def _per_run_rows(
    name: str, value: np.ndarray, width: int, runs: int, low: float | None = None
) -> np.ndarray:
    """A shared (width,) value, or (runs, width) rows, finite and at most MAX_GAIN."""
    arr = _numbers(name, value)
    if arr.shape not in ((width,), (runs, width), (1, width)):
        raise ScenarioError(
            name, f"has shape {arr.shape}; expected ({width},) or ({runs}, {width})"
        )
    if not np.all(np.isfinite(arr)) or (arr.size and np.abs(arr).max() > MAX_GAIN):
        raise ScenarioError(name, f"expected finite values of magnitude at most {MAX_GAIN:g}")
    if low is not None and arr.size and arr.min() < low:
        raise ScenarioError(name, f"expected values >= {low:g}, got {arr.min():g}")
    return arr if arr.ndim == 1 else np.ascontiguousarray(arr)


def _numbers(name: str, value: object) -> np.ndarray:
    """``value`` as a float array; None, strings and ragged lists are a ScenarioError."""
    if value is None or isinstance(value, str | bytes):
        raise ScenarioError(name, f"expected an array of numbers, got {value!r}")
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ScenarioError(name, f"expected an array of numbers ({exc})") from None


def checked_states(name: str, value: object, n_agents: int) -> np.ndarray:
    """Initial positions or velocities (..., agent, axis): finite, at most MAX_STATE.

    Parameters
    ----------
    name : str
        The argument's name, for errors.
    value : array_like
        The states.
    n_agents : int
        Agents of the topology.

    Raises
    ------
    ScenarioError
        Naming ``name``.
    """
    arr = _numbers(name, value)
    if arr.ndim < 2 or arr.shape[-2] != n_agents or not 1 <= arr.shape[-1] <= 3:
        raise ScenarioError(
            name, f"has shape {arr.shape}; expected (..., {n_agents} agents, 1 to 3 axes)"
        )
    if arr.size == 0:
        raise ScenarioError(name, f"has shape {arr.shape}: an empty batch of runs")
    if not np.all(np.isfinite(arr)):
        raise ScenarioError(name, "expected finite numbers (NaN or infinity found)")
    if np.abs(arr).max() > MAX_STATE:
        raise ScenarioError(name, f"|value| must be at most {MAX_STATE:g}")
    return arr
