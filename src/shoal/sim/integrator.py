"""The integrator contract: what the engine and ``design`` ask of every integrator kind.

A kind is a frozen dataclass deriving from :class:`Integrator`, with a ``name`` (its
registry name, :mod:`shoal.sim.integrators`) and :meth:`~Integrator.integrate`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING, ClassVar

from shoal.sim.trajectory import LoopFunction, StepGrid, Trajectory
from shoal.vehicles.base import State

if TYPE_CHECKING:
    from shoal.formation.base import Formation
    from shoal.sim.closed_loop import ClosedLoop


class Integrator(ABC):
    """What the engine integrates with (the parameters are documented here once)."""

    #: The registry name.
    name: ClassVar[str]

    @abstractmethod
    def integrate(
        self,
        closed_loop: LoopFunction | ClosedLoop,
        formation: Formation,
        initial: State,
        grid: StepGrid,
    ) -> Trajectory:
        """Integrate the closed loop over ``grid`` from ``initial``.

        Parameters
        ----------
        closed_loop : LoopFunction or ClosedLoop
            The fleet, its protocol and its channel (or a plain closed-loop function).
        formation : Formation
            The formation (or a batch, one per run).
        initial : State
            The vehicles' state at t = 0.
        grid : StepGrid
            The step boundaries and the output times.
        """

    @property
    def fixed_step(self) -> float | None:
        """The integrator's own step (s), which must be the run's ``dt``; None: it adapts."""
        return None

    def stability_warning(self, fastest_rate: float) -> str | None:
        """A warning when the closed loop's fastest mode is too fast for the integrator.

        Parameters
        ----------
        fastest_rate : float
            The largest |lambda| of the closed loop's modes (1/s).
        """
        return None
