"""Output folders and files, written atomically; the NetCDF result, written and read back.

Every file is written to a temporary name in its folder and renamed into place, so an
interrupted run leaves no half-written file. A command's whole output folder is built the
same way (:func:`staged_folder`): beside the target under a hidden name, then renamed into
place, so that an interrupted command leaves either no folder or the previous complete
one, and ``--force`` replaces the previous folder whole (no stale file of an earlier run
stays beside the new ones). An output folder that already has files is refused unless
``force`` is given, and even then only when shoal wrote it.
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import sys
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # xarray loads on first use (about 0.4 s with pandas)
    import xarray as xr

from shoal.errors import DiskFullError, ScenarioError, raise_if_terminated

#: The file that marks a folder as a shoal output (so --force may replace it).
MARKER = ".shoal-output"


def check_output_folder(folder: str | Path, force: bool, where: str = "-o") -> Path:
    """Check, before any work, that ``folder`` may be (re)placed by a command's output.

    A missing or empty folder is fine; a non-empty one needs ``force`` and must have been
    written by shoal (its marker file, or an earlier version's ``summary.json``,
    ``REPORT.md`` or figures only). Nothing is created here.

    Parameters
    ----------
    folder : path
        The output folder the user named.
    force : bool
        Whether the user allowed replacing an existing output.
    where : str
        The option's name, for errors.

    Returns
    -------
    Path
        The folder, absolute.
    """
    path = Path(folder).absolute()
    if path.is_symlink():
        raise ScenarioError(where, f"{path} is a symbolic link: name the folder itself")
    if path.exists() and not path.is_dir():
        raise ScenarioError(where, f"{path} exists and is not a folder")
    check_writable(path, where)
    if path.is_dir():
        try:
            entries = list(path.iterdir())
        except OSError as exc:
            raise ScenarioError(where, f"cannot read {path}: {exc.strerror}") from None
        if entries and not force:
            raise ScenarioError(where, f"{path} is not empty (use --force to replace it)")
        if entries and not _written_by_shoal(path, entries):
            raise ScenarioError(
                where,
                f"{path} holds files shoal did not write: --force replaces only a shoal "
                "output; choose another folder",
            )
    return path


def check_writable(path: str | Path, where: str = "-o") -> None:
    """Refuse a path whose nearest existing folder cannot be written (or is a file).

    Parameters
    ----------
    path : path
        A file or folder to be created.
    where : str
        The option's name, for errors.
    """
    parent = Path(path).absolute().parent
    while not parent.exists() and not parent.is_symlink():
        parent = parent.parent
    if not parent.is_dir():
        raise ScenarioError(where, f"cannot create {path}: {parent} is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ScenarioError(where, f"cannot write in {parent}: permission denied")


def check_new_file(path: str | Path, force: bool, where: str) -> None:
    """Check, before any work, that a file may be written at ``path``.

    A missing path needs a writable folder; an existing one needs ``force`` and must be a
    regular file: ``--force`` never replaces a folder, a device such as ``/dev/full``, a
    pipe or a symbolic link (the rename would put a file where they were).

    Parameters
    ----------
    path : path
        The file the user named.
    force : bool
        Whether the user allowed replacing it.
    where : str
        The option's name, for errors.
    """
    path = Path(path)
    if path.is_symlink() or (path.exists() and not path.is_file()):
        kind = (
            "a symbolic link"
            if path.is_symlink()
            else ("a folder" if path.is_dir() else "not a regular file")
        )
        raise ScenarioError(where, f"{path} is {kind}: name a file to write")
    if path.exists() and not force:
        raise ScenarioError(where, f"{path} exists (use --force to overwrite it)")
    check_writable(path, where)  # a parent that is a file: "... is not a folder"
    if not path.absolute().parent.is_dir():
        raise ScenarioError(where, f"no such folder: {path.absolute().parent}")
    if path.exists() and not os.access(path, os.W_OK):
        raise ScenarioError(where, f"cannot overwrite {path}: permission denied")


def _written_by_shoal(path: Path, entries: list[Path]) -> bool:
    if (path / MARKER).is_file() or (path / "summary.json").is_file():
        return True
    if (path / "REPORT.md").is_file():
        return True
    return all(e.is_file() and e.suffix in (".png", ".pdf") for e in entries)


@contextlib.contextmanager
def staged_folder(folder: str | Path, force: bool, where: str = "-o") -> Iterator[Path]:
    """Build a command's output folder beside ``folder``, then swap it into place.

    Yields a fresh hidden folder (``.NAME.incomplete-XXXX`` beside the target) to write
    into. When the block ends normally the previous folder, if any, is replaced whole; when
    it raises (an error, Ctrl-C, SIGTERM turned into an exception, a full disk) the staged
    folder is removed and the previous one is left as it was.

    Parameters
    ----------
    folder : path
        The target folder.
    force : bool
        Replace an existing (shoal) output folder.
    where : str
        The option's name, for errors.

    Yields
    ------
    Path
        The staged folder.
    """
    target = check_output_folder(folder, force, where)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        stage = Path(tempfile.mkdtemp(prefix=f".{target.name}.incomplete-", dir=target.parent))
        os.chmod(stage, 0o777 & ~_umask())  # mkdtemp's 0700 would survive the rename
    except OSError as exc:
        raise _os_error(exc, where, target.parent) from None
    try:
        (stage / MARKER).write_text("written by shoal; --force may replace this folder\n")
        yield stage
        raise_if_terminated()  # a SIGTERM whose exception was swallowed commits nothing
        if target.is_dir() and any(target.iterdir()):
            old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old-", dir=target.parent))
            os.replace(target, old / "previous")
            os.replace(stage, target)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(stage, target)
    except DiskFullError:
        raise
    except OSError as exc:
        raise _os_error(exc, where, target) from None
    finally:
        if stage.exists():
            shutil.rmtree(stage, ignore_errors=True)


def _os_error(exc: OSError, where: str, path: Path) -> Exception:
    """A ScenarioError for a path the user gave, or a DiskFullError for a full disk."""
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        return DiskFullError(f"{path}: disk full ({exc.strerror})")
    return ScenarioError(where, f"cannot write {path}: {exc.strerror or exc}")


def check_free_space(folder: Path, needed: int) -> None:
    """Refuse, before the work, output that cannot fit in the free space of ``folder``.

    Parameters
    ----------
    folder : pathlib.Path
        Where the output goes (its file system is measured).
    needed : int
        Bytes the output needs.
    """
    free = shutil.disk_usage(folder).free
    if needed > free:
        raise DiskFullError(
            f"{folder}: the output needs about {needed / 1e6:.1f} MB and the disk has "
            f"{free / 1e6:.1f} MB free"
        )


def atomic_write(target: str | Path, write: Callable[[Path], None]) -> Path:
    """Call ``write(tmp)`` on a temporary file beside ``target``, then rename it into place.

    Parameters
    ----------
    target : str or pathlib.Path
        The file to create or replace.
    write : callable
        ``write(path)`` writes the whole content to ``path``.
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(
        prefix=f".{target.name}.", suffix=f".part{target.suffix}", dir=target.parent
    )
    os.close(fd)
    try:
        write(Path(tmp))
        os.chmod(tmp, 0o666 & ~_umask())
        raise_if_terminated()
        os.replace(tmp, target)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        if exc.errno in (errno.ENOSPC, errno.EDQUOT):
            raise DiskFullError(f"{target}: disk full ({exc.strerror})") from None
        raise
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_netcdf(ds: xr.Dataset, target: str | Path) -> Path:
    """Write ``ds`` as NetCDF-4 (h5netcdf engine), atomically.

    The file is built in memory and written with one Python write: HDF5 writing straight
    into a file on a full disk crashes the process (a segmentation fault), where Python's
    write raises an OSError that becomes a :class:`~shoal.errors.DiskFullError`.

    Parameters
    ----------
    ds : xarray.Dataset
        The result.
    target : str or pathlib.Path
        The .nc file to write.
    """
    with _local_write_lock():
        data = ds.to_netcdf(engine="h5netcdf", invalid_netcdf=False)
    return atomic_write(target, lambda tmp: tmp.write_bytes(data))


def _local_write_lock() -> contextlib.AbstractContextManager[Any]:
    """Make xarray take a local lock for the in-memory write, even inside a Dask worker.

    There xarray would ask the cluster for a lock named after the target, which an
    in-memory buffer does not have a name for.
    """
    if "dask" not in sys.modules:
        return contextlib.nullcontext()
    import dask

    return dask.config.set(scheduler="synchronous")


def read_result(path: str | Path) -> xr.Dataset:
    """Read a result file back, fully loaded (the file is closed on return).

    Parameters
    ----------
    path : str or pathlib.Path
        A result.nc written by shoal.
    """
    import xarray as xr

    path = Path(path)
    if not path.is_file():
        raise ScenarioError(str(path), "no such result file")
    try:
        with xr.open_dataset(path, engine="h5netcdf") as ds:
            ds = ds.load()
    except (OSError, ValueError, TypeError, KeyError) as exc:
        raise ScenarioError(str(path), f"not a readable NetCDF result ({exc})") from None
    for name, dims in RESULT_VARIABLES.items():
        if name not in ds.variables:
            raise ScenarioError(str(path), f"not a shoal result: no variable {name!r}")
        if tuple(ds[name].dims) != dims:
            raise ScenarioError(
                str(path), f"not a shoal result: {name!r} has dimensions {ds[name].dims}"
            )
    if ds.sizes["time"] == 0 or ds.sizes["agent"] == 0:
        raise ScenarioError(str(path), "the result has no times or no agents")
    _check_edges(ds, str(path))
    return ds


def _check_edges(ds: xr.Dataset, where: str) -> None:
    """Refuse edge coordinates that name no agent (a negative index would wrap silently)."""
    agents = ds.sizes["agent"]
    for name in ("edge_receiver", "edge_sender"):
        if name not in ds.coords:
            continue
        values = np.asarray(ds[name].values)
        if values.ndim != 1 or not np.issubdtype(values.dtype, np.number):
            raise ScenarioError(where, f"not a shoal result: {name!r} is not a list of agents")
        bad = ~np.isfinite(values) | (values != np.round(values)) | (values < 1) | (values > agents)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise ScenarioError(
                where,
                f"not a shoal result: {name}[{k}] = {values[k]:g} names no agent "
                f"(agents are 1 to {agents})",
            )


#: What a result file must hold to be plotted or animated (name: dimensions).
RESULT_VARIABLES = {
    "position": ("time", "agent", "axis"),
    "velocity": ("time", "agent", "axis"),
    "control": ("time", "agent", "axis"),
    "formation_position": ("time", "agent", "axis"),
    "center_position": ("time", "axis"),
    "formation_error": ("time",),
}
