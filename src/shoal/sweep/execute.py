"""Running a sweep on Dask: an embedded local cluster, or the user's scheduler.

Runs are grouped into chunks (``chunk_size`` consecutive runs), one Dask task each, which
:func:`shoal.sweep.runner.run_chunk` integrates in batches. Each finished chunk is saved as
it arrives, so an interrupted sweep resumes where it stopped, and a worker that dies only
costs its chunk's retry: Dask reschedules the task elsewhere, and since a chunk's rows are
saved once, by chunk number, ``runs.csv`` ends with exactly one row per run.
"""

from __future__ import annotations

import logging
import math
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from shoal._version import __version__
from shoal.errors import ScenarioError, ShoalError
from shoal.sweep.runner import METRICS, SAFETY_METRICS, run_chunk
from shoal.sweep.spec import Sweep
from shoal.sweep.store import SweepFolder

#: A chunk whose task fails this many more times (a bug, or workers that keep dying) is
#: given up: its runs become "failed" rows and the sweep goes on.
TASK_RETRIES = 3


@dataclass
class Outcome:
    """What a sweep did: counts, wall time and the rows, in run order.

    Attributes
    ----------
    rows : list of dict
        One per run, in run order.
    columns : list of str
        The columns of runs.csv.
    skipped_chunks : int
        Chunks found done and not run again.
    computed_chunks : int
        Chunks run now.
    wall_seconds : float
        Wall time of the sweep (s).
    workers : int
        Worker processes used.
    counts : dict
        Runs per status (ok, diverged, failed, ...).
    routes : dict
        Runs integrated per route: ``engine``, or ``superposition`` (the linear fleet's
        runs from its basis, :mod:`shoal.sweep.superpose`).
    """

    rows: list[dict[str, Any]]
    columns: list[str]
    skipped_chunks: int
    computed_chunks: int
    wall_seconds: float
    workers: int
    counts: dict[str, int] = field(default_factory=dict)
    routes: dict[str, int] = field(default_factory=dict)


def default_chunk_size(n_runs: int, workers: int) -> int:
    """Four chunks per worker at least, at most 256 runs per chunk (batched together).

    Parameters
    ----------
    n_runs : int
        Runs in the sweep.
    workers : int
        Worker processes.
    """
    return max(1, min(256, math.ceil(n_runs / (4 * max(1, workers)))))


#: Seconds a scheduler has to connect and answer (a closed port fails sooner).
CONNECT_SECONDS = 20.0


def _connect(scheduler: str) -> Any:
    """A Client of ``scheduler`` that has answered, within CONNECT_SECONDS, else ScenarioError.

    The Client's own timeout covers opening the connection, not a server that accepts it
    and never answers (any TCP listener): that hung for good. The attempt runs in a daemon
    thread, and past the deadline the sweep is refused naming the option.
    """
    from dask.distributed import Client

    box: dict[str, Any] = {}

    def attempt() -> None:
        try:
            client = Client(scheduler, timeout=f"{CONNECT_SECONDS:g}s")
            client.scheduler_info()
            box["client"] = client
        except Exception as exc:  # reported below, on the caller's thread
            box["error"] = exc

    thread = threading.Thread(target=attempt, name="shoal-connect", daemon=True)
    thread.start()
    thread.join(CONNECT_SECONDS + 5.0)
    if "client" in box:
        return box["client"]
    if thread.is_alive():
        raise ScenarioError(
            "--scheduler",
            f"no answer from {scheduler} within {CONNECT_SECONDS + 5.0:g} s: is a Dask "
            "scheduler listening there?",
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
    """
    start = time.perf_counter()
    n_runs = len(sweep.runs)
    cluster = client = closing = None
    try:
        cluster, client, threads = _start(scheduler, workers)
        n_workers = len(client.scheduler_info()["workers"]) or (workers or 1)
        chunk_size = sweep.chunk_size or default_chunk_size(n_runs, workers or n_workers)
        chunk_size = _stored_chunk_size(folder) or chunk_size
        chunks = [
            list(range(lo, min(lo + chunk_size, n_runs))) for lo in range(0, n_runs, chunk_size)
        ]
        done = folder.finished(len(chunks))
        _write_info(sweep, folder, chunk_size, len(chunks), "running", scheduler, n_workers)
        keep = str(folder.results_folder) if keep_results else None
        if keep:
            folder.results_folder.mkdir(exist_ok=True)
        finished_runs = sum(len(chunks[k]) for k in done)
        if progress:
            progress(finished_runs, n_runs)
        pending = {
            client.submit(
                run_chunk,
                sweep.base_data,
                [(r, sweep.runs[r]) for r in members],
                keep,
                threads,
                key=f"shoal-sweep-{folder.fingerprint}-chunk-{k}",
                retries=TASK_RETRIES,
                pure=False,
            ): k
            for k, members in enumerate(chunks)
            if k not in done
        }
        computed = _collect(pending, chunks, folder, done, finished_runs, n_runs, progress)
        wall = time.perf_counter() - start
        outcome = _outcome(sweep, [done[k] for k in range(len(chunks))], computed, wall, n_workers)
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


def _start(scheduler: str | None, workers: int | None) -> tuple[Any, Any, int | None]:
    """(cluster or None, client, numba threads per task) for the user's scheduler or ours.

    Without a scheduler: an embedded local cluster of ``workers`` processes (one per core),
    one thread each. numba's threads (large fleets) share the cores the workers leave free;
    each task sets them itself (an environment variable set for the workers differs from
    what numba launched its pool with by the time a fresh machine compiles the kernels, and
    numba then refuses to compile at all).
    """
    from dask.distributed import Client, LocalCluster

    if scheduler is not None:
        return None, _connect(scheduler), None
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
) -> int:
    """Save each chunk as it completes (a failed one is reported, not saved); the count."""
    from dask.distributed import as_completed

    computed = 0
    for future in as_completed(list(pending)):
        k = pending[future]
        try:
            rows = future.result()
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
        if progress:
            progress(finished_runs, n_runs)
    return computed


def _outcome(
    sweep: Sweep, chunk_rows: list[list[dict[str, Any]]], computed: int, wall: float, workers: int
) -> Outcome:
    """The sweep's rows in run order, each with its varied values, and the status counts."""
    rows = [row for chunk in chunk_rows for row in chunk]
    counts: dict[str, int] = {}
    routes: dict[str, int] = {}
    for row in rows:
        counts[row["status"]] = counts.get(row["status"], 0) + 1
        if "route" in row:  # the runs integrated (the invalid are not)
            routes[row["route"]] = routes.get(row["route"], 0) + 1
    columns = ["run", *sweep.keys, "status", "failure", "conditions_met", "k21", "k22", *METRICS]
    columns += [c for c in SAFETY_METRICS if any(c in row for row in rows)]
    return Outcome(
        rows=[{**sweep.runs[row["run"]], **row} for row in rows],
        columns=columns,
        skipped_chunks=len(chunk_rows) - computed,
        computed_chunks=computed,
        wall_seconds=wall,
        workers=workers,
        counts=counts,
        routes=routes,
    )


def _close(client: Any, cluster: Any) -> None:
    """Disconnect from the scheduler, and stop the embedded cluster if there is one."""
    if client is not None:
        client.close()
    if cluster is not None:
        cluster.close()


def finish(sweep: Sweep, folder: SweepFolder, outcome: Outcome, scheduler: str | None) -> None:
    """Write runs.csv and the final sweep.json.

    Parameters
    ----------
    sweep : Sweep
        The sweep.
    folder : SweepFolder
        Its output folder.
    outcome : Outcome
        What the run did.
    scheduler : str or None
        The Dask scheduler's address, if one was used.
    """
    folder.write_csv(outcome.rows, outcome.columns)
    chunk_size = _stored_chunk_size(folder) or 1
    _write_info(
        sweep,
        folder,
        chunk_size,
        math.ceil(len(sweep.runs) / chunk_size),
        "complete",
        scheduler,
        outcome.workers,
        extra={
            "counts": outcome.counts,
            "routes": outcome.routes,
            "chunks_computed": outcome.computed_chunks,
            "chunks_skipped": outcome.skipped_chunks,
            "wall_seconds": round(outcome.wall_seconds, 3),
        },
    )


def _write_info(
    sweep: Sweep,
    folder: SweepFolder,
    chunk_size: int,
    n_chunks: int,
    state: str,
    scheduler: str | None,
    workers: int,
    extra: dict[str, Any] | None = None,
) -> None:
    folder.write_json(
        {
            "shoal_version": __version__,
            "state": state,
            "base": sweep.base,
            "mode": sweep.mode,
            "samples": sweep.samples,
            "seed": sweep.seed,
            "keys": sweep.keys,
            "runs": len(sweep.runs),
            "chunk_size": chunk_size,
            "chunks": n_chunks,
            "scheduler": scheduler or "embedded local cluster",
            "workers": workers,
            "sweep": sweep.source,
            **(extra or {}),
        }
    )


def _stored_chunk_size(folder: SweepFolder) -> int | None:
    """The chunk size an earlier (interrupted) run of this sweep used, so chunks line up."""
    import json

    info = folder.path / "sweep.json"
    if not info.is_file():
        return None
    try:
        data = json.loads(info.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if data.get("fingerprint") != folder.fingerprint:
        return None
    size = data.get("chunk_size")
    return size if isinstance(size, int) and size > 0 else None


def _failed(run_id: int, reason: str) -> dict[str, Any]:
    row: dict[str, Any] = {"run": run_id, "status": "failed", "failure": reason}
    row.update({"conditions_met": None, "k21": float("nan"), "k22": float("nan")})
    row.update({name: float("nan") for name in METRICS})
    return row
