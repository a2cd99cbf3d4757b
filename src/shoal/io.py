"""Result files: NetCDF-4, summary JSON, CSV and MATLAB exports, written atomically.

Every file is written to a temporary name in its folder and renamed into place, so an
interrupted run leaves no half-written file. An output folder that already has files is
refused unless ``force`` is given.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # xarray loads on first use (about 0.4 s with pandas)
    import xarray as xr

from shoal.errors import ScenarioError

FORMATS = ("netcdf", "csv", "mat")


def prepare_output_folder(folder: str | Path, force: bool, where: str = "-o") -> Path:
    """Create ``folder`` or accept it empty; refuse a non-empty one without ``force``."""
    path = Path(folder)
    if path.exists() and not path.is_dir():
        raise ScenarioError(where, f"{path} exists and is not a folder")
    if path.is_dir() and any(path.iterdir()) and not force:
        raise ScenarioError(where, f"{path} is not empty (use --force to overwrite)")
    path.mkdir(parents=True, exist_ok=True)
    return path


def atomic_write(target: str | Path, write: Callable[[Path], None]) -> Path:
    """Call ``write(tmp)`` on a temporary file beside ``target``, then rename it into place."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(
        prefix=f".{target.name}.", suffix=f".part{target.suffix}", dir=target.parent
    )
    os.close(fd)
    try:
        write(Path(tmp))
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_netcdf(ds: xr.Dataset, target: str | Path) -> Path:
    """Write ``ds`` as NetCDF-4 (h5netcdf engine), atomically."""
    return atomic_write(
        target, lambda tmp: ds.to_netcdf(tmp, engine="h5netcdf", invalid_netcdf=False)
    )


def read_result(path: str | Path) -> xr.Dataset:
    """Read a result file back, fully loaded (the file is closed on return)."""
    import xarray as xr

    path = Path(path)
    if not path.is_file():
        raise ScenarioError(str(path), "no such result file")
    try:
        with xr.open_dataset(path, engine="h5netcdf") as ds:
            return ds.load()
    except (OSError, ValueError) as exc:
        raise ScenarioError(str(path), f"not a readable NetCDF result ({exc})") from None


def write_json(data: Any, target: str | Path) -> Path:
    """Write JSON (NaN and infinities as null), atomically."""
    text = json.dumps(_clean(data), indent=2) + "\n"
    return atomic_write(target, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def write_csv(ds: xr.Dataset, target: str | Path) -> Path:
    """Tidy CSV: one row per (time, agent) with position, velocity, control and m per axis."""
    axes = [str(a) for a in ds["axis"].values]
    names = ["position", "velocity", "control", "formation_position", "formation_velocity"]
    t = ds["time"].values
    agents = ds["agent"].values
    columns = {"time": np.repeat(t, agents.size), "agent": np.tile(agents, t.size)}
    for name in names:
        values = ds[name].values
        for k, axis in enumerate(axes):
            columns[f"{name}_{axis}"] = values[:, :, k].ravel()
    columns["formation_error"] = np.repeat(ds["formation_error"].values, agents.size)
    header = ",".join(columns)
    table = np.column_stack([columns[c] for c in columns])

    def write(tmp: Path) -> None:
        np.savetxt(tmp, table, delimiter=",", header=header, comments="", fmt="%.17g")

    return atomic_write(target, write)


def write_mat(ds: xr.Dataset, target: str | Path) -> Path:
    """MATLAB .mat with one array per variable (time first) and the coordinates."""
    from scipy.io import savemat

    data = {name: ds[name].values for name in ds.data_vars}
    data.update({name: ds[name].values for name in ("time", "agent")})
    data["axis"] = np.array([str(a) for a in ds["axis"].values], dtype=object)
    data["K1"], data["K2"] = np.asarray(ds.attrs["K1"]), np.asarray(ds.attrs["K2"])
    return atomic_write(
        target, lambda tmp: savemat(tmp, data, do_compression=True, appendmat=False)
    )


def parse_formats(text: str, where: str = "--format") -> list[str]:
    """Split ``netcdf,csv,mat``; refuse unknown names."""
    formats = [f.strip().lower() for f in text.split(",") if f.strip()]
    for f in formats:
        if f not in FORMATS:
            raise ScenarioError(where, f"unknown format {f!r} (known: {', '.join(FORMATS)})")
    if not formats:
        raise ScenarioError(where, "no format given")
    return formats


def write_result_folder(
    ds: xr.Dataset, summary: dict[str, Any], folder: Path, formats: Iterable[str]
) -> list[Path]:
    """Write result.nc (always), summary.json, and result.csv / result.mat on request."""
    written = [write_netcdf(ds, folder / "result.nc"), write_json(summary, folder / "summary.json")]
    formats = set(formats)
    if "csv" in formats:
        written.append(write_csv(ds, folder / "result.csv"))
    if "mat" in formats:
        written.append(write_mat(ds, folder / "result.mat"))
    return written


def _clean(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    if isinstance(value, np.ndarray):
        return _clean(value.tolist())
    if isinstance(value, np.generic):
        return _clean(value.item())
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value
