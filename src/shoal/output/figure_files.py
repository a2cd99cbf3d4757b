"""Every figure of a result, drawn into a folder: the figures a run has, each written atomically.

A figure that fails is one :class:`~shoal.output.figure_sampling.FigureWarning`, never a lost
result; a full disk stops the rest (the folder could not take them either).
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from shoal import roles
from shoal.errors import DiskFullError
from shoal.output.figure_sampling import (
    FigureWarning,
)
from shoal.output.io import atomic_write

if TYPE_CHECKING:  # figures of a Dataset take one; sweep figures need no xarray
    import xarray as xr
from shoal.output.force_plots import forces
from shoal.output.plots import (
    center_check,
    drawable,
    error,
    graph,
    snapshots,
    trajectories,
    velocities,
)

FIGURES = {
    "trajectories": trajectories,
    "velocities": velocities,
    "snapshots": snapshots,
    "error": error,
    "center": center_check,
}


def save_figures(
    ds: xr.Dataset,
    folder: str | Path,
    formats: Iterable[str] = ("png",),
    snapshot_times: Iterable[float] | None = None,
) -> list[Path]:
    """Draw every figure into ``folder`` as ``NAME.png`` (and ``.pdf``), atomically.

    A diverged run's NaN and astronomically large values are left out of the figures.

    Parameters
    ----------
    ds : xarray.Dataset
        A result of :func:`shoal.simulate` (or read back from result.nc).
    folder : str or pathlib.Path
        Where the figures go (created if missing).
    formats : iterable of str
        ``png`` and/or ``pdf``.
    snapshot_times : iterable of float, optional
        The times of the snapshots figure (s); four over the last quarter by default.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    ds = drawable(ds)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN slices of a diverged run
        return _save_figures(ds, folder, formats, snapshot_times)


def _save_figures(
    ds: xr.Dataset, folder: Path, formats: Iterable[str], snapshot_times: Any = None
) -> list[Path]:
    written = []
    drawers = dict(FIGURES)
    if snapshot_times is not None:
        times = list(snapshot_times)
        drawers["snapshots"] = lambda d: snapshots(d, times)
    if roles.in_dataset(ds, roles.ACTUATOR) is not None:
        drawers["forces"] = forces
    if "information_age" in ds:  # a packet channel
        from shoal.output.link_plots import links

        drawers["links"] = links
    if "edge_receiver" in ds.coords:  # who hears whom
        drawers["graph"] = graph
    for name, draw in drawers.items():
        fig = None
        try:
            fig = draw(ds)
            for fmt in formats:
                written.append(
                    atomic_write(
                        folder / f"{name}.{fmt}",
                        lambda tmp, f=fig, fmt=fmt: f.savefig(tmp, format=fmt, dpi=150),
                    )
                )
        except DiskFullError:
            raise  # the folder cannot take the rest either
        except Exception as exc:  # a figure never loses the result
            warnings.warn(
                FigureWarning(f"figure {name} not drawn ({type(exc).__name__}: {exc})"),
                stacklevel=2,
            )
        finally:
            if fig is not None:
                plt.close(fig)
    return written
