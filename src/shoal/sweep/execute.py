"""Running a sweep on Dask: an embedded local cluster, or the user's scheduler.

Runs are grouped into chunks of consecutive runs (:mod:`shoal.sweep.chunks` sizes them),
one Dask task each, which :func:`shoal.sweep.runner.run_chunk` integrates in batches. Each finished chunk is saved as
it arrives, so an interrupted sweep resumes where it stopped, and a worker that dies only
costs its chunk's retry: Dask reschedules the task elsewhere, and since a chunk's rows are
saved once, by chunk number, ``runs.csv`` ends with exactly one row per run.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections.abc import Callable
from typing import Any

from shoal.errors import ScenarioError, ShoalError
from shoal.sweep.chunks import ChunkLayout, ChunkPlan, default_chunk_size
from shoal.sweep.report import (
    Outcome,
    columns_of,
    outcome_of,
    stored_layout,
    write_info,
)
from shoal.sweep.runner import METRICS, timed_chunk
from shoal.sweep.spec import Sweep
from shoal.sweep.store import RowStream, SweepFolder

#: A chunk whose task fails this many more times (a bug, or workers that keep dying) is
#: given up: its runs become "failed" rows and the sweep goes on.
TASK_RETRIES = 3


#: Seconds a scheduler has to connect and answer by default (a closed port fails sooner);
#: ``shoal sweep --connect-timeout`` sets it.
CONNECT_SECONDS = 20.0


def _connect(scheduler: str, seconds: float = CONNECT_SECONDS) -> Any:
    """A Client of ``scheduler`` that has answered, within ``seconds``, else ScenarioError.

    The Client's own timeout covers opening the connection, not a server that accepts it
    and never answers (any TCP listener): that hung for good. The attempt runs in a daemon
    thread, and past the deadline (1.25 ``seconds``, so that the Client's own error comes
    first when it has one) the sweep is refused naming the option.
    """
    from dask.distributed import Client

    box: dict[str, Any] = {}

    def attempt() -> None:
        try:
            client = Client(scheduler, timeout=f"{seconds:g}s")
            client.scheduler_info()
            box["client"] = client
        except Exception as exc:  # reported below, on the caller's thread
            box["error"] = exc

    thread = threading.Thread(target=attempt, name="shoal-connect", daemon=True)
    thread.start()
    deadline = 1.25 * seconds
    thread.join(deadline)
    if "client" in box:
        return box["client"]
    if thread.is_alive():
        raise ScenarioError(
            "--scheduler",
            f"no answer from {scheduler} within {deadline:g} s: is a Dask scheduler "
            "listening there? (--connect-timeout gives it longer)",
        )
    raise ScenarioError("--scheduler", f"cannot reach {scheduler}: {box.get('error')}")


def execute(
    sweep: Sweep,
    folder: SweepFolder,
    scheduler: str | None = None,
    workers: int | None = None,
    keep_results: bool = False,
    progress: Callable[[int, int], None] | None = None,
    then: Callable[[Outcome], None] | None = None,
    connect_seconds: float = CONNECT_SECONDS,
) -> Outcome:
    """Run every chunk not already saved in ``folder``, then return all rows.

    Parameters
    ----------
    sweep : Sweep
    folder : SweepFolder
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a running Dask scheduler; by default an embedded local
        cluster of ``workers`` processes (one per core), one thread each.
    workers : int, optional
    keep_results : bool
        Write each run's NetCDF result under ``folder/runs``.
    progress : callable(done, total), optional
        Called with the runs done so far.
    then : callable(Outcome), optional
        Called with the outcome once the last chunk is in, while the embedded cluster
        shuts down (about a second), so that writing runs.csv and the figures overlaps it.
        ``execute`` returns after both.
    connect_seconds : float
        Seconds ``scheduler`` has to answer.
    """
    start = time.perf_counter()
    n_runs = len(sweep.runs)
    cluster = client = closing = None
    try:
        cluster, client, threads = _start(scheduler, workers, connect_seconds)
        n_workers = len(client.scheduler_info()["workers"]) or (workers or 1)
        layout = stored_layout(folder) or _first_layout(sweep, workers or n_workers)
        firsts = len(layout.chunks(n_runs))
        if layout.size is None and len(folder.finished(firsts)) == firsts:
            # resumed with every first chunk done and none measured: the first size
            layout = ChunkLayout(layout.first_size, layout.first_count, layout.first_size)

        def stored(now: ChunkLayout, count: int) -> None:
            write_info(sweep, folder, now, count, "running", scheduler, n_workers)

        plan = ChunkPlan(layout, n_runs, workers or n_workers, sweep.run_bytes, stored)
        chunks = plan.chunks  # grows in place once the later chunks are sized
        done = folder.finished(len(chunks))
        stored(layout, len(chunks))
        stream = RowStream(folder, columns_of(sweep))
        stream.add(done, sweep.runs)
        keep = str(folder.results_folder) if keep_results else None
        if keep:
            folder.results_folder.mkdir(exist_ok=True)
        finished_runs = sum(len(chunks[k]) for k in done)
        if progress:
            progress(finished_runs, n_runs)

        def submit(k: int) -> Any:
            return client.submit(
                timed_chunk,
                sweep.base_data,
                [(r, sweep.runs[r]) for r in chunks[k]],
                keep,
                threads,
                key=f"shoal-sweep-{folder.fingerprint}-chunk-{k}",
                retries=TASK_RETRIES,
                pure=False,
            )

        def arrived(k: int, seconds: float | None) -> list[tuple[Any, int]]:
            stream.add(done, sweep.runs)
            return [(submit(j), j) for j in plan.grown(k, seconds)]

        pending = {submit(k): k for k in range(len(chunks)) if k not in done}
        try:
            computed = _collect(
                pending, chunks, folder, done, finished_runs, n_runs, progress, arrived
            )
        except BaseException:
            stream.discard()
            raise
        wall = time.perf_counter() - start
        outcome = outcome_of(
            sweep, [done[k] for k in range(len(chunks))], computed, wall, n_workers
        )
        outcome.stream = stream
        closing = threading.Thread(target=_close, args=(client, cluster), name="shoal-close")
        closing.start()
        if then is not None:
            then(outcome)
    finally:
        if closing is not None:
            closing.join()
        else:
            _close(client, cluster)
    return outcome


def _first_layout(sweep: Sweep, workers: int) -> ChunkLayout:
    """The sweep file's chunk size, or one default chunk per worker to be measured first."""
    n_runs = len(sweep.runs)
    if sweep.chunk_size:
        return ChunkLayout.uniform(sweep.chunk_size)
    first = default_chunk_size(n_runs, workers, sweep.run_bytes)
    if workers * first >= n_runs:  # the first chunks are every chunk: nothing to size
        return ChunkLayout.uniform(first)
    return ChunkLayout(first, workers, None)


def _start(
    scheduler: str | None, workers: int | None, connect_seconds: float = CONNECT_SECONDS
) -> tuple[Any, Any, int | None]:
    """(cluster or None, client, numba threads per task) for the user's scheduler or ours.

    Without a scheduler: an embedded local cluster of ``workers`` processes (one per core),
    one thread each. numba's threads (large fleets) share the cores the workers leave free;
    each task sets them itself (an environment variable set for the workers differs from
    what numba launched its pool with by the time a fresh machine compiles the kernels, and
    numba then refuses to compile at all).
    """
    from dask.distributed import Client, LocalCluster

    if scheduler is not None:
        return None, _connect(scheduler, connect_seconds), None
    n_workers = workers or os.cpu_count() or 1
    threads = max(1, (os.cpu_count() or 1) // n_workers)
    cluster = LocalCluster(
        n_workers=n_workers,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        silence_logs=logging.ERROR,
    )
    return cluster, Client(cluster), threads


def _collect(
    pending: dict[Any, int],
    chunks: list[list[int]],
    folder: SweepFolder,
    done: dict[int, list[dict[str, Any]]],
    finished_runs: int,
    n_runs: int,
    progress: Callable[[int, int], None] | None,
    arrived: Callable[[int, float | None], list[tuple[Any, int]]],
) -> int:
    """Save each chunk as it completes (a failed one is reported, not saved); the count.

    ``arrived`` is told of every chunk that finishes (with its task's seconds, None for
    one that failed) and returns the chunks it submits then (the sized rest, once).
    """
    from dask.distributed import as_completed

    computed = 0
    queue = as_completed(list(pending))
    for future in queue:
        k = pending[future]
        seconds = None
        try:
            rows, seconds = future.result()
            folder.save_chunk(k, rows)
        except ShoalError:
            raise
        except Exception as exc:  # the task's own failure after its retries
            # reported in this run's rows, never saved: running the command again
            # retries the chunk
            reason = f"chunk failed on the cluster: {type(exc).__name__}: {exc}"
            rows = [_failed(r, reason) for r in chunks[k]]
        done[k] = rows
        computed += 1
        finished_runs += len(rows)
        for added, j in arrived(k, seconds):
            pending[added] = j
            queue.add(added)
        if progress:
            progress(finished_runs, n_runs)
    return computed


def _close(client: Any, cluster: Any) -> None:
    """Disconnect from the scheduler, and stop the embedded cluster if there is one."""
    if client is not None:
        client.close()
    if cluster is not None:
        cluster.close()


def _failed(run_id: int, reason: str) -> dict[str, Any]:
    row: dict[str, Any] = {"run": run_id, "status": "failed", "failure": reason}
    row.update({"conditions_met": None, "k21": float("nan"), "k22": float("nan")})
    row.update({name: float("nan") for name in METRICS})
    return row
