"""How a sweep's runs are cut into chunks (one Dask task each), and how big they are.

A chunk is a batch the engine integrates together, so its size is bounded by the memory a
batch may take per worker (:data:`CHUNK_BYTES`, from the runs' output and channel memory).
Without a ``chunk_size`` in the sweep file the first chunks, one per worker, take the
default size (at most 256 runs, at least four chunks per worker); the first of them to
finish says what a run costs here, and the rest are sized to take about
:data:`CHUNK_SECONDS` each, never more than :data:`MAX_TASKS` tasks in all, and still at
least four per worker. The layout is stored in ``sweep.json`` as soon as it is decided, so
that a resumed sweep cuts its runs the same way.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

#: The seconds of work a sized chunk aims at (a few, so that the scheduler's ~1 ms a task
#: and each chunk's saving are noise, and a lost worker costs little).
CHUNK_SECONDS = 2.0
#: Most tasks a sweep submits (Dask's scheduler slows past ~10^5; its users report 10^4-10^5).
MAX_TASKS = 10_000
#: Most bytes one chunk's batch may hold on a worker (outputs, channel memory and the
#: metrics' temporaries: :data:`BATCH_COPIES` times the runs' own).
CHUNK_BYTES = 1 << 30
#: The batch's memory over the runs' output and channel memory (the composed basis or the
#: engine's states, the formation and centre at the outputs, the metrics' pass).
BATCH_COPIES = 3
#: Most runs of a default (first) chunk.
DEFAULT_MAX = 256


def memory_cap(run_bytes: int) -> int:
    """Most runs one chunk may batch within :data:`CHUNK_BYTES` (at least one).

    Parameters
    ----------
    run_bytes : int
        One run's output and channel memory (bytes).
    """
    return max(1, CHUNK_BYTES // max(1, BATCH_COPIES * run_bytes))


def default_chunk_size(n_runs: int, workers: int, run_bytes: int = 0) -> int:
    """Four chunks per worker at least, at most 256 runs per chunk, within the memory cap.

    Parameters
    ----------
    n_runs : int
        Runs in the sweep.
    workers : int
        Worker processes.
    run_bytes : int
        One run's memory (bytes; 0: not counted).
    """
    size = min(DEFAULT_MAX, math.ceil(n_runs / (4 * max(1, workers))))
    return max(1, min(size, memory_cap(run_bytes)))


def sized_chunk(
    seconds_per_run: float, remaining: int, workers: int, first: int, run_bytes: int
) -> int:
    """The size of the chunks after the first ones, from what a run was measured to cost.

    About :data:`CHUNK_SECONDS` of work, at least four chunks per worker of what remains
    and never fewer runs than the first chunks; at least enough for :data:`MAX_TASKS`
    tasks; within the memory cap, which wins over the task count.

    Parameters
    ----------
    seconds_per_run : float
        The measured cost of one run on a worker (s).
    remaining : int
        Runs not in the first chunks.
    workers : int
        Worker processes.
    first : int
        The first chunks' size.
    run_bytes : int
        One run's memory (bytes).
    """
    aimed = CHUNK_SECONDS / seconds_per_run if seconds_per_run > 0 else float(remaining)
    size = min(int(aimed), math.ceil(remaining / (4 * max(1, workers))))
    size = max(size, first, math.ceil(remaining / MAX_TASKS))
    return max(1, min(size, memory_cap(run_bytes)))


@dataclass(frozen=True)
class ChunkLayout:
    """``first_count`` chunks of ``first_size`` runs, then chunks of ``size`` runs.

    Attributes
    ----------
    first_size : int
        The first chunks' runs.
    first_count : int
        How many chunks take the first size (0: every chunk takes ``size``).
    size : int or None
        The later chunks' runs (None: not decided yet, until a first chunk is measured).
    """

    first_size: int
    first_count: int
    size: int | None

    @classmethod
    def uniform(cls, size: int) -> ChunkLayout:
        """Every chunk of ``size`` runs.

        Parameters
        ----------
        size : int
            Runs per chunk.
        """
        return cls(size, 0, size)

    def chunks(self, n_runs: int) -> list[list[int]]:
        """The chunks' runs, in order (only the first ones while the size is undecided).

        Parameters
        ----------
        n_runs : int
            Runs in the sweep.
        """
        out = []
        lo = 0
        for _ in range(self.first_count):
            if lo >= n_runs:
                break
            out.append(list(range(lo, min(lo + self.first_size, n_runs))))
            lo += self.first_size
        if self.size is None:
            return out
        out += [list(range(a, min(a + self.size, n_runs))) for a in range(lo, n_runs, self.size)]
        return out

    def as_json(self) -> dict[str, Any]:
        """The layout's fields of ``sweep.json``."""
        return {
            "chunk_size": self.size,
            "first_chunks": self.first_count,
            "first_chunk_size": self.first_size,
        }

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> ChunkLayout | None:
        """The layout stored in ``sweep.json`` (None: none, or not one shoal wrote).

        Parameters
        ----------
        data : dict
            The parsed sweep.json.
        """
        size, count, first = (
            data.get("chunk_size"),
            data.get("first_chunks", 0),
            data.get("first_chunk_size"),
        )
        if size is not None and (not isinstance(size, int) or size < 1):
            return None
        if not isinstance(count, int) or count < 0:
            return None
        if first is None:
            first = size
        if not isinstance(first, int) or first < 1:
            return None
        return cls(first, count, size)


class ChunkPlan:
    """A sweep's chunks as they are decided: the layout, its chunks, and their sizing.

    Parameters
    ----------
    layout : ChunkLayout
        The layout so far.
    n_runs, workers, run_bytes : int
        The sweep's runs, its workers and one run's memory (bytes).
    stored : callable(ChunkLayout, int)
        Called with the layout and its chunk count once the later chunks are sized (to
        store them before they are submitted).
    """

    def __init__(
        self,
        layout: ChunkLayout,
        n_runs: int,
        workers: int,
        run_bytes: int,
        stored: Callable[[ChunkLayout, int], None],
    ) -> None:
        self.layout = layout
        self.n_runs = n_runs
        self.workers = workers
        self.run_bytes = run_bytes
        self.stored = stored
        self.chunks = layout.chunks(n_runs)

    def grown(self, k: int, seconds: float | None) -> list[int]:
        """Chunk k finished in ``seconds`` (None: it failed): the chunks decided now.

        The first call while the size is undecided sizes the rest from k's cost per run
        (the first size when k failed) and returns their numbers; later calls none.

        Parameters
        ----------
        k : int
            The chunk that finished.
        seconds : float or None
            Its task's time (s).
        """
        layout = self.layout
        if layout.size is not None:
            return []
        known = len(self.chunks)
        rest = self.n_runs - sum(len(c) for c in self.chunks)
        size = layout.first_size
        if seconds is not None:
            per_run = seconds / max(1, len(self.chunks[k]))
            size = sized_chunk(per_run, rest, self.workers, size, self.run_bytes)
        self.layout = ChunkLayout(layout.first_size, layout.first_count, size)
        self.chunks[:] = self.layout.chunks(self.n_runs)
        self.stored(self.layout, len(self.chunks))
        return list(range(known, len(self.chunks)))


__all__ = [
    "BATCH_COPIES",
    "CHUNK_BYTES",
    "CHUNK_SECONDS",
    "MAX_TASKS",
    "ChunkLayout",
    "ChunkPlan",
    "default_chunk_size",
    "memory_cap",
    "sized_chunk",
]
