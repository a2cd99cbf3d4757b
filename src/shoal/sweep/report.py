"""What a sweep did, and the files it leaves: runs.csv, sweep.json, the chunk layout.

:func:`shoal.sweep.execute.execute` collects the rows into an :class:`Outcome`;
:func:`finish` commits runs.csv (written as the chunks came) and the final sweep.json.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

from shoal._version import __version__
from shoal.sweep.chunks import ChunkLayout
from shoal.sweep.runner import METRICS, SAFETY_METRICS
from shoal.sweep.spec import Sweep
from shoal.sweep.store import RowStream, SweepFolder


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
    stream : RowStream or None
        runs.csv as written so far, committed by :func:`finish`.
    """

    rows: list[dict[str, Any]]
    columns: list[str]
    skipped_chunks: int
    computed_chunks: int
    wall_seconds: float
    workers: int
    counts: dict[str, int] = field(default_factory=dict)
    routes: dict[str, int] = field(default_factory=dict)
    stream: RowStream | None = None


def outcome_of(
    sweep: Sweep, chunk_rows: list[list[dict[str, Any]]], computed: int, wall: float, workers: int
) -> Outcome:
    """The sweep's rows in run order, each with its varied values, and the status counts.

    Parameters
    ----------
    sweep : Sweep
        The sweep.
    chunk_rows : list of list of dict
        Every chunk's rows, in chunk order.
    computed : int
        The chunks computed by this run (the others were saved by an earlier one).
    wall : float
        The sweep's wall time (s).
    workers : int
        The workers it ran on.
    """
    rows = [row for chunk in chunk_rows for row in chunk]
    counts: dict[str, int] = {}
    routes: dict[str, int] = {}
    for row in rows:
        counts[row["status"]] = counts.get(row["status"], 0) + 1
        if "route" in row:  # the runs integrated (the invalid are not)
            routes[row["route"]] = routes.get(row["route"], 0) + 1
    return Outcome(
        rows=[{**sweep.runs[row["run"]], **row} for row in rows],
        columns=columns_of(sweep),
        skipped_chunks=len(chunk_rows) - computed,
        computed_chunks=computed,
        wall_seconds=wall,
        workers=workers,
        counts=counts,
        routes=routes,
    )


def columns_of(sweep: Sweep) -> list[str]:
    """The columns of runs.csv: the run, its values, status, design and metrics (and safety).

    Parameters
    ----------
    sweep : Sweep
        The sweep (the safety columns come with a base or a key that has ``[safety]``).
    """
    columns = ["run", *sweep.keys, "status", "failure", "conditions_met", "k21", "k22", *METRICS]
    safety = "safety" in sweep.base_data or any(k.startswith("safety.") for k in sweep.keys)
    return columns + (list(SAFETY_METRICS) if safety else [])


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
    stream = outcome.stream
    if stream is not None and stream.rows == len(outcome.rows) == len(sweep.runs):
        stream.commit()  # written as the chunks came: only the rename is left
    else:
        if stream is not None:
            stream.discard()
        folder.write_csv(outcome.rows, outcome.columns)
    layout = stored_layout(folder) or ChunkLayout.uniform(1)
    write_info(
        sweep,
        folder,
        layout,
        len(layout.chunks(len(sweep.runs))),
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


def write_info(
    sweep: Sweep,
    folder: SweepFolder,
    layout: ChunkLayout,
    n_chunks: int,
    state: str,
    scheduler: str | None,
    workers: int,
    extra: dict[str, Any] | None = None,
) -> None:
    """sweep.json: the sweep, its layout, its state and (at the end) what it did.

    Parameters
    ----------
    sweep : Sweep
        The sweep.
    folder : SweepFolder
        Its folder.
    layout : ChunkLayout
        How its runs are cut.
    n_chunks : int
        Its chunks (known so far).
    state : str
        ``running`` or ``complete``.
    scheduler : str or None
        The Dask scheduler's address, if one was used.
    workers : int
        Worker processes.
    extra : dict, optional
        More fields (counts, routes, wall time).
    """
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
            **layout.as_json(),
            "chunks": n_chunks,
            "scheduler": scheduler or "embedded local cluster",
            "workers": workers,
            "sweep": sweep.source,
            **(extra or {}),
        }
    )


def stored_layout(folder: SweepFolder) -> ChunkLayout | None:
    """The chunks an earlier (interrupted) run of this sweep used, so that they line up.

    Parameters
    ----------
    folder : SweepFolder
        The sweep's folder (its sweep.json, if it is this sweep's).
    """
    info = folder.path / "sweep.json"
    if not info.is_file():
        return None
    try:
        data = json.loads(info.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if data.get("fingerprint") != folder.fingerprint:
        return None
    return ChunkLayout.from_json(data)


__all__ = ["Outcome", "columns_of", "finish", "outcome_of", "stored_layout", "write_info"]
