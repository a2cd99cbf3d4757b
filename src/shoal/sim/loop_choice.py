"""Serial or parallel compiled blocks, chosen by the cores free and by measured time.

The parallel loop runs each RK4 stage over the fleet on numba's threads, with a barrier
per stage: when one of its threads is descheduled (a busy machine) every stage waits for
it. Measured as shipped before this choice: a 20,000-agent cycle beside two busy processes
took 16.9 s against 2.2 s on one thread (7.6x). So before each block:

- the threads running elsewhere are read (:func:`busy_elsewhere`, an instantaneous count):
  with fewer than two cores free no parallel block runs, not even a probe (8 parallel
  steps took 0.4-1.2 s beside two busy loops);
- otherwise both loops are timed on short probe blocks (after one untimed block of each,
  which loads or compiles it), and the parallel one runs when it is faster by
  :data:`PARALLEL_MARGIN`; every full block updates its loop's figure (a loop that turns
  slow hands over at the next block) and every :data:`REPROBE_BLOCKS` blocks the other is
  probed again.

Both loops compute each agent alike, so the result is the same to the bit whichever runs
(tested). Measured (``benchmarks/bench_load.py``, a 10^4-agent ring for 10 s beside two busy
Python loops, medians of 3): 1.58 s against 1.54 s on one thread (1.03x; the parallel loop
forced: 1.89 s, up to 10.7 s in earlier runs); alone 0.91 s against 1.12 s on one thread.
"""

from __future__ import annotations

import os
from collections import deque
from collections.abc import Callable

#: Fewest steps of a probe block.
PROBE_STEPS = 8
#: A probe lasts at least this long once a figure is known (a scheduler's time slice is
#: a few milliseconds: shorter probes measure the slice, not the loop).
PROBE_SECONDS = 0.02
#: A full block lasts about this long by the figure of its loop, so that a loop that
#: turns slow (a neighbour starts) costs at most about one such block.
BLOCK_SECONDS = 0.1
#: The parallel loop runs only when its figure beats the serial one's by this factor
#: (the serial loop does not fall apart when the machine gets busy; the parallel does).
PARALLEL_MARGIN = 1.25
#: Full blocks between two probes of the loop not in use.
REPROBE_BLOCKS = 4


def busy_elsewhere() -> int:
    """Threads running now on the machine besides this process's (``/proc``'s counts).

    ``/proc/loadavg`` counts the threads running now (the load averages lag by a minute):
    two busy neighbours on two cores read 3 with the reader. This process's own running
    threads (the reader, and numba's workers while they spin after a parallel block) are
    taken off, from their states under ``/proc/self/task``. 0 where ``/proc`` is not there.
    """
    try:
        with open("/proc/loadavg", encoding="ascii") as f:
            running = int(f.read().split()[3].split("/")[0])
        own = 0
        for task in os.scandir("/proc/self/task"):
            try:
                with open(f"{task.path}/stat", encoding="ascii", errors="replace") as f:
                    state = f.read().rsplit(")", 1)[1].split()[0]
            except (OSError, IndexError):
                continue
            own += state == "R"
    except (OSError, ValueError, IndexError):
        return 0
    return max(0, running - max(own, 1))


def usable_cores() -> int:
    """The cores this process may run on (its affinity mask, else the machine's)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


class LoopChoice:
    """Which compiled loop runs the next block, from the times of the last probes.

    Parameters
    ----------
    parallel_allowed : bool
        Whether the fleet is large enough for the parallel loop and numba has threads.
    busy : callable, optional
        Threads running elsewhere now (:func:`busy_elsewhere`); a block whose read leaves
        fewer than two cores free runs serially, whatever the figures say.
    cores : int, optional
        The cores usable (:func:`usable_cores`).
    """

    def __init__(
        self,
        parallel_allowed: bool,
        busy: Callable[[], int] = busy_elsewhere,
        cores: int | None = None,
    ) -> None:
        self.parallel_allowed = parallel_allowed
        self._busy = busy
        self._cores = usable_cores() if cores is None else cores
        self.current = parallel_allowed
        self._plan: deque[bool] = deque([True, False, True, False] if parallel_allowed else [])
        self._warm: set[bool] = set()
        self._seconds_per_step: dict[bool, float] = {}
        self._blocks = 0

    def next_block(self) -> tuple[bool, int | None, bool]:
        """(parallel?, the block's most steps, probe?); None steps: the caller's full block.

        A probe runs for PROBE_SECONDS by its loop's last figure (PROBE_STEPS at first), a
        full block for BLOCK_SECONDS once the loop in use has a figure.
        """
        if not self.parallel_allowed:
            return False, None, False
        # /proc is read only when a parallel block (or probe) could come next
        could = self._plan[0] if self._plan else self.current or True not in self._seconds_per_step
        taken = could and self._cores - self._busy() < 2
        # the other cores are taken now: a parallel block (even a probe: 8 steps took
        # 0.4-1.2 s beside two busy loops) would wait at every stage's barrier
        while taken and self._plan and self._plan[0]:
            self._plan.popleft()
        if not taken and not self._plan and True not in self._seconds_per_step:
            # cores free again and no figure of the parallel loop yet: probe it first
            self._plan.extend([True] if True in self._warm else [True, True])
        if self._plan:
            return self._plan[0], self._steps_for(self._plan[0], PROBE_SECONDS), True
        parallel = self.current and not taken
        if parallel not in self._seconds_per_step:
            return parallel, None, False
        return parallel, self._steps_for(parallel, BLOCK_SECONDS), False

    def _steps_for(self, parallel: bool, seconds: float) -> int:
        figure = self._seconds_per_step.get(parallel)
        if figure is None or figure <= 0:
            return PROBE_STEPS
        return max(PROBE_STEPS, int(seconds / figure))

    def finished(self, parallel: bool, seconds: float, steps: int, probe: bool) -> None:
        """Record a block's wall time.

        Parameters
        ----------
        parallel : bool
            Which loop ran it.
        seconds : float
            Its wall time (s).
        steps : int
            Its steps.
        probe : bool
            Whether it was a probe (as ``next_block`` said).
        """
        if probe:
            self._plan.popleft()
            if parallel not in self._warm:
                self._warm.add(parallel)  # its first block loads or compiles it: not timed
                return
        else:
            self._blocks += 1
            if not self.parallel_allowed:
                return
            if self._blocks % REPROBE_BLOCKS == 0:
                self._plan.append(not self.current)  # keep the other loop's figure fresh
        # the freshest figure of the loop that ran; with both known, the faster runs next
        self._seconds_per_step[parallel] = seconds / max(steps, 1)
        if len(self._seconds_per_step) == 2 and not (probe and self._plan):
            parallel_time, serial_time = self._seconds_per_step[True], self._seconds_per_step[False]
            self.current = parallel_time * PARALLEL_MARGIN < serial_time

    @property
    def seconds_per_step(self) -> dict[str, float]:
        """The last probes' seconds per step of each loop ("parallel", "serial")."""
        names = {True: "parallel", False: "serial"}
        return {names[k]: v for k, v in self._seconds_per_step.items()}


__all__ = [
    "BLOCK_SECONDS",
    "PARALLEL_MARGIN",
    "PROBE_SECONDS",
    "PROBE_STEPS",
    "REPROBE_BLOCKS",
    "LoopChoice",
    "busy_elsewhere",
    "usable_cores",
]
