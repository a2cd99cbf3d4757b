"""The exports of a result: summary JSON, CSV and MATLAB files, and the whole result folder.

NetCDF (:func:`shoal.output.io.write_netcdf`) is always written; the others on request
(``--format``). Every file goes through :func:`shoal.output.io.atomic_write`: a temporary name in
its folder, then a rename into place.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # xarray loads on first use (about 0.4 s with pandas)
    import xarray as xr

from shoal.errors import ScenarioError
from shoal.json_text import json_text
from shoal.output.io import atomic_write, write_netcdf

FORMATS = ("netcdf", "csv", "mat")


def write_json(data: Any, target: str | Path) -> Path:
    """Write JSON (NaN and infinities as null), atomically.

    Parameters
    ----------
    data : object
        JSON-ready data (dicts, lists, numbers, strings).
    target : str or pathlib.Path
        The .json file to write.
    """
    text = json_text(data) + "\n"
    return atomic_write(target, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def write_csv(ds: xr.Dataset, target: str | Path) -> Path:
    """Tidy CSV: one row per (time, agent) with position, velocity, control and m per axis.

    Parameters
    ----------
    ds : xarray.Dataset
        The result.
    target : str or pathlib.Path
        The .csv file to write.
    """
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
    """MATLAB .mat with one array per variable (time first), the coordinates and what they are.

    Beside the arrays: ``units``, ``long_names`` and ``dims`` (structs with a field per
    variable), ``frame``, and ``scenario`` (the TOML text the run came from).

    Parameters
    ----------
    ds : xarray.Dataset
        The result.
    target : str or pathlib.Path
        The .mat file to write.
    """
    from scipy.io import savemat

    data = {name: ds[name].values for name in ds.data_vars}
    data.update({name: ds[name].values for name in ("time", "agent")})
    data["axis"] = np.array([str(a) for a in ds["axis"].values], dtype=object)
    data["K1"], data["K2"] = np.asarray(ds.attrs["K1"]), np.asarray(ds.attrs["K2"])
    # what each array is: units and long names (a struct: units.position = 'm', ...), the
    # dimensions, the frame, and the scenario it came from
    data["units"] = {n: str(ds[n].attrs.get("units", "")) for n in ds.data_vars}
    data["units"]["time"] = "s"
    data["long_names"] = {n: str(ds[n].attrs.get("long_name", n)) for n in ds.data_vars}
    data["dims"] = {n: " x ".join(ds[n].dims) for n in ds.data_vars}
    data["frame"] = "x north, y east (m); headings from north towards east (rad)"
    data["scenario"] = str(ds.attrs.get("scenario", ""))
    data["scenario_name"] = str(ds.attrs.get("scenario_name", ""))
    return atomic_write(
        target, lambda tmp: savemat(tmp, data, do_compression=True, appendmat=False)
    )


def parse_formats(text: str, where: str = "--format") -> list[str]:
    """Split ``netcdf,csv,mat``; refuse unknown names.

    Parameters
    ----------
    text : str
        Comma-separated format names.
    where : str
        The option named in an error.
    """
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
    """Write result.nc (always), summary.json, and result.csv / result.mat on request.

    Parameters
    ----------
    ds : xarray.Dataset
        The result.
    summary : dict
        The run's summary (written as summary.json).
    folder : pathlib.Path
        The output folder (created if missing).
    formats : iterable of str
        Extra formats: ``csv``, ``mat``.
    """
    written = [write_netcdf(ds, folder / "result.nc"), write_json(summary, folder / "summary.json")]
    formats = set(formats)
    if "csv" in formats:
        written.append(write_csv(ds, folder / "result.csv"))
    if "mat" in formats:
        written.append(write_mat(ds, folder / "result.mat"))
    return written
