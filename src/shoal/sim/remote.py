"""A fleet whose commands come from outside the engine: its controllers run elsewhere.

The engine integrates the hulls; at each tick of a sampled-data controller it asks the
remote fleet for every vehicle's command instead of evaluating the protocol itself, and
it tells the fleet the state at every step end, when a channel's packets go out
(:mod:`shoal.runtime.sea`: one process per vehicle, over UDP). The channel's history still
decides which packets arrive; the remote fleet carries them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np


@dataclass(frozen=True)
class FleetCommands:
    """What a remote fleet's vehicles computed at a tick.

    Attributes
    ----------
    nominal : numpy.ndarray
        Each vehicle's protocol command (agent, axis).
    command : numpy.ndarray
        What each vehicle commands, after its own safety filter (agent, axis).
    status : numpy.ndarray or None
        Each filter's status bits (agent,) (:mod:`shoal.sim.safety_agent`), None without
        a filter.
    """

    nominal: np.ndarray
    command: np.ndarray
    status: np.ndarray | None = None


class RemoteFleet(Protocol):
    """The controllers of a fleet, run elsewhere (module docstring)."""

    def start(self, position: np.ndarray, velocity: np.ndarray, history: Any) -> None:
        """The run starts: every vehicle's state at t = 0, (agent, axis) each.

        Parameters
        ----------
        position, velocity : numpy.ndarray
            The outer-loop state.
        history : object
            The channel's history of the run (None for a memoryless channel).
        """
        ...

    def record(self, t: float, position: np.ndarray, velocity: np.ndarray, history: Any) -> None:
        """A step ended at ``t`` (s), after the channel's history took the state there.

        Parameters
        ----------
        t : float
        position, velocity : numpy.ndarray
            The outer-loop state, (agent, axis) each.
        history : object
            The channel's history, packets of ``t`` included.
        """
        ...

    def commands(self, t: float, position: np.ndarray, velocity: np.ndarray) -> FleetCommands:
        """Every vehicle's commands at tick ``t`` (s).

        Parameters
        ----------
        t : float
        position, velocity : numpy.ndarray
            The outer-loop state, (agent, axis) each.
        """
        ...
