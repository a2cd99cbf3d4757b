"""A sampled-data controller: the command computed every ``period`` seconds and held.

The integrator lands on every tick k P (the engine adds them to the step grid); the first
stage of a step that starts on a tick computes the command (the protocol, then the safety
filter when there is one) from the state there, and every stage until the next tick uses
it, as an autopilot holding its command between ticks does (docs/runtime.md). Each tick's
commands are kept, so that the output times read the command in force then.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

#: Two times closer than this (s) are one tick (as the step grid merges knots).
TICK_TOLERANCE = 1e-9


@dataclass(eq=False)
class CommandHold:
    """The held command of a run, and the record of every tick.

    Parameters
    ----------
    period : float
        P (s), > 0.
    """

    period: float
    #: The commands in force (nominal, filtered, status), None before the first tick.
    held: tuple[np.ndarray, np.ndarray, np.ndarray | None] | None = field(default=None, init=False)
    #: When the next tick falls (s).
    next_tick: float = field(default=0.0, init=False)
    #: Whether the next call is a step's first stage.
    step_start: bool = field(default=True, init=False)
    #: Every tick so far (s), and what was computed there.
    ticks: list[float] = field(default_factory=list, init=False)
    records: list[tuple[np.ndarray, np.ndarray, np.ndarray | None]] = field(
        default_factory=list, init=False
    )

    def tick_times(self, duration: float) -> np.ndarray:
        """The ticks inside (0, duration): knots of the step grid.

        Parameters
        ----------
        duration : float
        """
        count = math.floor(duration / self.period - TICK_TOLERANCE)
        times = self.period * np.arange(1, count + 1)
        return times[times < duration - TICK_TOLERANCE]

    def due(self, t: float) -> bool:
        """Whether this stage computes the command: the first stage of a step on a tick.

        Parameters
        ----------
        t : float
            The stage's time (s).
        """
        first, self.step_start = self.step_start, False
        return self.held is None or (first and t >= self.next_tick - TICK_TOLERANCE)

    def take(
        self, t: float, nominal: np.ndarray, command: np.ndarray, status: np.ndarray | None
    ) -> None:
        """Hold the commands computed at tick ``t`` until the next.

        Parameters
        ----------
        t : float
            The tick (s).
        nominal, command : numpy.ndarray
            The protocol's u and the command after the safety filter.
        status : numpy.ndarray or None
            The filter's status bits (None without one).
        """
        kept = (np.array(nominal), np.array(command), None if status is None else np.array(status))
        self.held = kept
        self.ticks.append(float(t))
        self.records.append(kept)
        self.next_tick = (math.floor(t / self.period + TICK_TOLERANCE) + 1) * self.period

    def end_step(self) -> None:
        """A step ended: the next call is the first stage of the next step."""
        self.step_start = True

    def at_outputs(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """The commands in force at ``times``: those of the last tick at or before each.

        Parameters
        ----------
        times : numpy.ndarray
            Output times (s), from the run's start.
        """
        ticks = np.asarray(self.ticks)
        index = np.searchsorted(ticks, np.asarray(times) + TICK_TOLERANCE, side="right") - 1
        index = np.maximum(index, 0)
        nominal = np.stack([self.records[k][0] for k in index])
        command = np.stack([self.records[k][1] for k in index])
        has_status = self.records[0][2] is not None
        status = np.stack([self.records[k][2] for k in index]) if has_status else None
        return nominal, command, status
