"""What every fleet of hulls shares: per-run packed parameters, currents and headings.

A hull kind (:class:`~shoal.vehicles.auv3dof.AUV3DOF`, :class:`~shoal.vehicles.torpedo.
Torpedo`) keeps one packed parameter row and one current per run: a single row shared by
every run of a batch, or one per run after :meth:`HullFleet.stack`. This mixin holds that
bookkeeping; the kinds hold their arithmetic.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from shoal import roles
from shoal.errors import ScenarioError, ShoalError
from shoal.vehicles.base import Vehicle
from shoal.vehicles.frames import current_values
from shoal.vehicles.hulls import Hull


class HullFleet(Vehicle):
    """Per-run parameter rows and currents of a fleet of hulls (a base for frozen dataclasses).

    The class sets ``_parameters`` (runs, P) and ``_currents`` (one Current or None per run)
    in its ``__post_init__``; its ``controller`` is the nominal hull.
    """

    _parameters: np.ndarray
    _currents: tuple[Any, ...]
    controller: Hull
    checks_capability = True

    @property
    def hull(self) -> Hull:
        """The nominal hull the controller is built on (:attr:`Vehicle.hull`)."""
        return self.controller

    @property
    def runs(self) -> int:
        """How many runs the parameters describe (1: one vehicle shared by every run)."""
        return int(self._parameters.shape[0])

    @property
    def parameters(self) -> np.ndarray:
        """(runs, P): each run's packed plant, controller and settings."""
        return self._parameters

    def _stacked(self, members: tuple[Any, ...]) -> Any:
        """A copy of ``self`` whose rows and currents are those of ``members``, in order."""
        stacked = replace(self)  # type: ignore[type-var]
        object.__setattr__(stacked, "_parameters", np.concatenate([m.parameters for m in members]))
        object.__setattr__(stacked, "_currents", tuple(c for m in members for c in m._currents))
        return stacked

    def forcing(self, times: np.ndarray) -> np.ndarray:
        """Each run's current velocity and rate at ``times``: (runs, *times.shape, 4).

        Parameters
        ----------
        times : numpy.ndarray
            Stage times (s), (K, 3).
        """
        parts = []
        for current in self._currents:
            vc, ac = current_values(current, times, times.shape)
            parts.append(np.concatenate([vc, ac], axis=-1))
        return np.stack(parts)

    def _current_output(self, times: np.ndarray, ndim: int) -> dict[str, tuple]:
        """The current as a dataset variable (time, axis) of a single run in a current."""
        if self.runs != 1 or self._currents[0] is None or ndim != 3:
            return {}
        velocity, _ = current_values(self._currents[0], times, times.shape)
        return {
            "current_velocity": (
                ("time", "axis"),
                velocity,
                {"units": "m s-1", "long_name": "sea current over ground", "role": roles.CURRENT},
            )
        }

    def current_at(
        self, t: float | np.ndarray, shape: tuple[int, ...]
    ) -> tuple[np.ndarray, np.ndarray]:
        """Earth-frame current velocity and rate at ``t`` for every vehicle, each shape + (2,).

        With one parameter row per run, ``shape`` is (..., runs, agent) and times shaped
        against it may have a run axis (length 1 or runs) before the agent axis.

        Parameters
        ----------
        t : float or numpy.ndarray
            Time (s), or times.
        shape : tuple of int
            The shape the current is broadcast to (..., agent).
        """
        if self.runs == 1:
            return current_values(self._currents[0], t, shape)
        self._check_runs(shape)
        tt = np.asarray(t, dtype=float)
        parts = []
        for b, current in enumerate(self._currents):
            tb = tt[..., b if tt.shape[-2] > 1 else 0, :] if tt.ndim >= 2 else tt
            parts.append(current_values(current, tb, (*shape[:-2], shape[-1])))
        return (
            np.stack([p[0] for p in parts], axis=-3),
            np.stack([p[1] for p in parts], axis=-3),
        )

    def _rows(self, shape: tuple[int, ...]) -> np.ndarray:
        """The parameter row of each vehicle of an array shaped ``shape`` (..., agent)."""
        if self.runs == 1:
            return np.zeros(shape, dtype=np.int64)
        self._check_runs(shape)
        return np.ascontiguousarray(
            np.broadcast_to(np.arange(self.runs)[:, None], shape), dtype=np.int64
        )

    def _check_runs(self, shape: tuple[int, ...]) -> None:
        if len(shape) < 2 or shape[-2] != self.runs:
            raise ShoalError(
                f"a {self.kind} model of {self.runs} runs got vehicles "
                f"shaped {shape}; expected (..., runs, agent)"
            )


def initial_headings(values: list[float] | None, n_agents: int) -> np.ndarray | None:
    """``vehicle.initial_heading`` checked: one finite angle (rad) per agent, or None.

    Parameters
    ----------
    values : list of float or None
        The table's value.
    n_agents : int
        The fleet's size.
    """
    if values is None:
        return None
    if len(values) != n_agents:
        raise ScenarioError(
            "vehicle.initial_heading",
            f"expected {n_agents} headings (one per agent), got {len(values)}",
        )
    headings = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(headings)):
        raise ScenarioError("vehicle.initial_heading", "expected finite numbers (radians)")
    return headings


def require_plane(dimension: int, what: str) -> None:
    """Refuse a scenario that is not planar for a hull that moves in the horizontal plane.

    Parameters
    ----------
    dimension : int
        The scenario's axes.
    what : str
        The vehicle named in the error ("the 3-DOF AUV").
    """
    if dimension != 2:
        raise ScenarioError(
            "dimension", f"{what} moves in the horizontal plane: needs 2, got {dimension}"
        )


def checked_plant(nominal: Any, uncertainty: Any) -> Any:
    """The plant of a nominal hull scaled by ``vehicle.uncertainty``, both checked.

    Parameters
    ----------
    nominal : Hull
        The inner loop's model (``vehicle.parameters``).
    uncertainty : UncertaintySpec
        Scale factors of mass, added mass and damping, applied to the plant only.
    """
    from shoal.vehicles.hulls import check_hull

    check_hull(nominal, "vehicle.parameters")
    plant = nominal.scaled(uncertainty.mass, uncertainty.added_mass, uncertainty.damping)
    check_hull(plant, "vehicle.uncertainty")
    return plant


def hull_outputs(heading: np.ndarray, body_velocity: np.ndarray) -> dict[str, tuple]:
    """The dataset variables every hull has: its heading and body velocity over ground.

    Parameters
    ----------
    heading : numpy.ndarray
        psi (rad), (time, agent).
    body_velocity : numpy.ndarray
        [u, v, r] over ground, (time, agent, 3).
    """
    return {
        "heading": (
            ("time", "agent"),
            heading,
            {"units": "rad", "long_name": "heading psi", "role": roles.HEADING},
        ),
        "body_velocity": (
            ("time", "agent", "dof"),
            body_velocity,
            {
                "units": "m s-1 (u, v); rad s-1 (r)",
                "long_name": "body velocity [u, v, r] over ground",
                "role": roles.ACTUATOR_VELOCITY,
            },
        ),
    }
