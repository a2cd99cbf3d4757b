"""A sweep's folder: finished chunks persisted as they complete, then runs.csv and sweep.json.

Layout of ``DIR``::

    sweep.json            the sweep, the shoal version, counts, state ("running", "complete")
    runs.csv              one row per run, in run order (written as the chunks arrive, into a
                          hidden .runs.csv.partial renamed when every chunk is done)
    chunks/chunk-000012.json   the rows of one finished chunk (atomic, written on arrival)
    runs/run-000042.nc    per-run results (--keep-results only)
    figures/*.png         metric distributions and metric against each varied key

A chunk file carries the sweep's fingerprint, so a re-run of the same command skips the
chunks already done and a different sweep never mixes its rows in.
"""

from __future__ import annotations

import csv
import fcntl
import io as _io
import json
import math
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from shoal.errors import ScenarioError
from shoal.output.io import atomic_write

#: What a sweep writes into its folder (and --restart removes); nothing else is touched.
OWNED = ("sweep.json", "runs.csv", "chunks", "runs", "figures")


#: Held (flock) by the sweep writing the folder; a second sweep into it is refused.
LOCK = ".shoal-sweep.lock"
#: runs.csv while it is being written (renamed to runs.csv when every row is in).
PARTIAL_CSV = ".runs.csv.partial"


@dataclass(frozen=True)
class SweepFolder:
    """The output folder of one sweep (identified by its fingerprint).

    ``lock`` is the open lock file: the folder belongs to this process's sweep until the
    process ends (or :meth:`release` is called).

    Attributes
    ----------
    path : pathlib.Path
        The folder.
    fingerprint : str
        The sweep's identity (its file, its base and its shoal version).
    lock : object
        The held folder lock, released when the sweep ends.
    """

    path: Path
    fingerprint: str
    lock: Any = field(default=None, repr=False, compare=False)

    def release(self) -> None:
        """Let another sweep have the folder."""
        if self.lock is not None:
            self.lock.close()

    @property
    def chunk_folder(self) -> Path:
        """Where finished chunks are persisted."""
        return self.path / "chunks"

    @property
    def results_folder(self) -> Path:
        """Where --keep-results writes per-run NetCDF files."""
        return self.path / "runs"

    def chunk_path(self, chunk: int) -> Path:
        """The file of chunk ``chunk``.

        Parameters
        ----------
        chunk : int
            The chunk's index.
        """
        return self.chunk_folder / f"chunk-{chunk:06d}.json"

    def finished(self, n_chunks: int) -> dict[int, list[dict[str, Any]]]:
        """Rows of the chunks already done by this sweep (other files are ignored).

        Parameters
        ----------
        n_chunks : int
            Chunks in the sweep.
        """
        done: dict[int, list[dict[str, Any]]] = {}
        if not self.chunk_folder.is_dir():
            return done
        for k in range(n_chunks):
            path = self.chunk_path(k)
            if not path.is_file():
                continue
            try:
                data = json.loads(path.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                continue  # unreadable: the chunk runs again
            if data.get("fingerprint") == self.fingerprint and data.get("chunk") == k:
                done[k] = data["rows"]
        return done

    def save_chunk(self, chunk: int, rows: list[dict[str, Any]]) -> None:
        """Persist one finished chunk atomically.

        Parameters
        ----------
        chunk : int
            The chunk's index.
        rows : list of dict
            Its rows.
        """
        text = json.dumps(
            {"fingerprint": self.fingerprint, "chunk": chunk, "rows": rows}, default=_plain
        )
        atomic_write(self.chunk_path(chunk), lambda tmp: tmp.write_text(text, encoding="utf-8"))

    def write_json(self, data: dict[str, Any]) -> None:
        """sweep.json, atomically.

        Parameters
        ----------
        data : dict
            The sweep's description and counts.
        """
        text = json.dumps({"fingerprint": self.fingerprint, **data}, indent=2, default=_plain)
        atomic_write(self.path / "sweep.json", lambda tmp: tmp.write_text(text + "\n"))

    def write_csv(self, rows: list[dict[str, Any]], columns: list[str]) -> Path:
        """runs.csv, atomically: one row per run, lists as JSON, NaN as empty.

        Parameters
        ----------
        rows : list of dict
            One per run.
        columns : list of str
            The columns, in order.
        """
        buffer = _io.StringIO()
        writer = csv.DictWriter(buffer, fieldnames=columns, extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: _cell(row.get(k)) for k in columns})
        text = buffer.getvalue()
        return atomic_write(
            self.path / "runs.csv", lambda tmp: tmp.write_text(text, encoding="utf-8")
        )


class RowStream:
    """runs.csv written as the chunks arrive, in run order, renamed into place at the end.

    Chunks finish out of order; each call of :meth:`add` writes every chunk from the next
    one due on that is done, so that the file only ever holds a prefix of the runs.

    Parameters
    ----------
    folder : SweepFolder
        The sweep's folder.
    columns : list of str
        The columns, in order.
    """

    def __init__(self, folder: SweepFolder, columns: list[str]) -> None:
        self.path = folder.path / PARTIAL_CSV
        self.target = folder.path / "runs.csv"
        self.columns = columns
        self.next_chunk = 0
        self.rows = 0
        self._file = open(self.path, "w", encoding="utf-8", newline="")  # noqa: SIM115
        self._writer = csv.DictWriter(self._file, fieldnames=columns, extrasaction="ignore")
        self._writer.writeheader()

    def add(self, done: dict[int, list[dict[str, Any]]], values: list[dict[str, Any]]) -> None:
        """Write every chunk from the next one due on that ``done`` holds.

        Parameters
        ----------
        done : dict
            Chunk number -> its rows.
        values : list of dict
            Each run's varied values (joined to its row).
        """
        written = self.next_chunk
        while self.next_chunk in done:
            for row in done[self.next_chunk]:
                full = {**values[row["run"]], **row}
                self._writer.writerow({k: _cell(full.get(k)) for k in self.columns})
                self.rows += 1
            self.next_chunk += 1
        if self.next_chunk > written or self.rows == 0:
            self._file.flush()  # what is in is readable as it stands

    def commit(self) -> Path:
        """Flush the file to disk and rename it to runs.csv (atomic)."""
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()
        os.replace(self.path, self.target)
        return self.target

    def discard(self) -> None:
        """Close and remove the partial file (an interrupted sweep)."""
        self._file.close()
        self.path.unlink(missing_ok=True)


def open_folder(path: str | Path, fingerprint: str, restart: bool, force: bool) -> SweepFolder:
    """Prepare ``path`` for the sweep: resume it, restart it, or refuse a foreign folder.

    A folder that holds this sweep is resumed (``restart`` discards its chunks first). A
    folder that holds another sweep, or anything else, is refused unless ``force``
    (which discards what a sweep would own and leaves other files alone).

    Parameters
    ----------
    path : str or pathlib.Path
        The output folder.
    fingerprint : str
        The sweep's identity.
    restart : bool
        Discard finished chunks of this sweep and start again.
    force : bool
        Replace a folder that belongs to another sweep.
    """
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise ScenarioError("-o", f"{folder} exists and is not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ScenarioError("-o", f"cannot create {folder}: {exc.strerror or exc}") from None
    lock = _lock(folder)
    try:
        return _open_locked(folder, fingerprint, restart, force, lock)
    except BaseException:
        lock.close()
        raise


def _lock(folder: Path) -> Any:
    """Take the folder's lock, or refuse: two sweeps never write one folder at once."""
    try:
        handle = open(folder / LOCK, "a+", encoding="utf-8")  # noqa: SIM115 - held open
    except OSError as exc:
        raise ScenarioError("-o", f"cannot write in {folder}: {exc.strerror or exc}") from None
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        handle.seek(0)
        holder = handle.read().strip() or "another process"
        handle.close()
        raise ScenarioError(
            "-o", f"{folder} is in use by another shoal sweep ({holder}); wait for it to end"
        ) from None
    handle.seek(0)
    handle.truncate()
    handle.write(f"pid {os.getpid()}\n")
    handle.flush()
    return handle


def _open_locked(
    folder: Path, fingerprint: str, restart: bool, force: bool, lock: Any
) -> SweepFolder:
    for name in OWNED:
        if (folder / name).is_symlink():
            raise ScenarioError(
                "-o", f"{folder / name} is a symbolic link: shoal does not write through one"
            )
    info = folder / "sweep.json"
    previous = None
    if info.is_file():
        try:
            previous = json.loads(info.read_text(encoding="utf-8")).get("fingerprint")
        except (OSError, ValueError):
            previous = "unreadable"
    if previous is not None and previous != fingerprint and not (force or restart):
        raise ScenarioError(
            "-o",
            f"{folder} holds a different sweep (its file, base scenario or shoal version "
            "changed); use --restart to discard it, or another folder",
        )
    if previous is None and any(p.name != LOCK for p in folder.iterdir()) and not force:
        raise ScenarioError("-o", f"{folder} is not empty (use --force to write into it)")
    (folder / PARTIAL_CSV).unlink(missing_ok=True)  # of a sweep killed while it wrote
    if restart or force or (previous is not None and previous != fingerprint):
        for name in OWNED:
            target = folder / name
            if target.is_dir():
                shutil.rmtree(target)
            elif target.exists():
                target.unlink()
    return SweepFolder(folder, fingerprint, lock)


def _cell(value: Any) -> Any:
    if value is None:
        return ""
    if isinstance(value, float) and math.isnan(value):
        return ""
    if isinstance(value, list | tuple | dict):
        return json.dumps(value)
    return value


def _plain(value: Any) -> Any:
    """JSON for numpy scalars."""
    if hasattr(value, "item"):
        return value.item()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")
