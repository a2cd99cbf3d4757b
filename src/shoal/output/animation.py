"""An animated GIF of a result: the fleet with trails, the formation polygon and the centre.

Agents keep the colours and markers of :mod:`shoal.output.plots`; a fleet with headings (3-DOF
AUVs) is drawn as hull outlines.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib.pyplot as plt
import numpy as np

from shoal import roles
from shoal.errors import ScenarioError
from shoal.output.event_marks import measured_centre
from shoal.output.io import atomic_write
from shoal.output.plots import (
    CENTER_MARKER,
    _finite_span,
    _glyph_length,
    _label,
    agent_style,
    drawable,
    hull_outline,
)

if TYPE_CHECKING:
    import xarray as xr


#: Dots per inch of the frames: a size in pixels is figsize times this.
FRAME_DPI = 80


def animate(
    ds: xr.Dataset,
    target: str | Path,
    frames: int = 120,
    fps: int = 15,
    trail: float = 10.0,
    size: tuple[int, int] = (800, 720),
) -> Path:
    """An animated GIF (or MP4, where ffmpeg is) of the fleet with trails and the polygon.

    East across, north up; the star is the fleet's measured centre.

    Parameters
    ----------
    ds : xarray.Dataset
        A result of :func:`shoal.simulate` (or read back from result.nc).
    target : path
        The ``.gif`` or ``.mp4`` to write (atomically).
    frames : int
        Frames drawn, evenly spaced over the run.
    fps : int
        Frames per second.
    trail : float
        Length of each agent's trail, seconds.
    size : tuple of two ints
        Width and height of a frame in pixels.
    """
    from matplotlib.animation import FFMpegWriter, FuncAnimation, PillowWriter

    writer = PillowWriter
    if Path(target).suffix.lower() == ".mp4":
        if not FFMpegWriter.isAvailable():
            raise ScenarioError("-o", "an MP4 needs ffmpeg, which is not installed: write a .gif")
        writer = FFMpegWriter
    ds = drawable(ds)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN slices of a diverged run
        return _animate(ds, Path(target), frames, fps, trail, size, FuncAnimation, writer)


def _animate(
    ds: xr.Dataset,
    target: Path,
    frames: int,
    fps: int,
    trail: float,
    size: tuple[int, int],
    animation: Any,
    writer: Any,
) -> Path:
    t = ds["time"].values
    pos = ds["position"].values
    if pos.shape[-1] < 2:
        pos = np.concatenate([pos, np.zeros_like(pos)], axis=-1)
    # the fleet's measured centre, and the north-east frame: east across, north up
    center = measured_centre(ds, pos)  # weighted by the graph in force (fleet events)
    pos = pos[..., [1, 0]]
    center = center[..., [1, 0]]
    index = np.unique(np.linspace(0, t.size - 1, max(2, frames)).astype(int))
    fig, ax = plt.subplots(figsize=(size[0] / FRAME_DPI, size[1] / FRAME_DPI), layout="constrained")
    lo, hi = _finite_span(pos[..., :2])
    pad = 0.08 * float(np.max(hi - lo) + 1e-9)
    ax.set(
        xlim=(lo[0] - pad, hi[0] + pad),
        ylim=(lo[1] - pad, hi[1] + pad),
        xlabel="east (m)",
        ylabel="north (m)",
    )
    ax.set_aspect("equal", adjustable="box")
    n = pos.shape[1]
    trails = [ax.plot([], [], "-", color=agent_style(k)["color"], lw=1.0)[0] for k in range(n)]
    heads = [ax.plot([], [], linestyle="none", ms=7, **agent_style(k))[0] for k in range(n)]
    from matplotlib.patches import Polygon

    hulls = None
    if roles.in_dataset(ds, roles.HEADING) is not None:
        length = _glyph_length(pos)
        heading = ds[roles.in_dataset(ds, roles.HEADING)].values
        hulls = [
            ax.add_patch(
                Polygon(
                    hull_outline(0, 0, 0, length),
                    closed=True,
                    fc=agent_style(k)["color"],
                    ec="k",
                    lw=0.5,
                )
            )
            for k in range(n)
        ]
        for head in heads:
            head.set_visible(False)
    ring = ax.plot([], [], "-", color="0.5", lw=0.8)[0]
    hub = ax.plot([], [], CENTER_MARKER, mfc="none", color="k", ms=11)[0]
    title = ax.set_title("")
    steps_back = max(1, round(trail / max(float(t[1] - t[0]) if t.size > 1 else 1.0, 1e-9)))

    def draw(frame: int) -> list:
        k_t = index[frame]
        start = max(0, k_t - steps_back)
        for k in range(n):
            trails[k].set_data(pos[start : k_t + 1, k, 0], pos[start : k_t + 1, k, 1])
            heads[k].set_data([pos[k_t, k, 0]], [pos[k_t, k, 1]])
            if hulls is not None:
                hulls[k].set_xy(
                    hull_outline(
                        pos[k_t, k, 0], pos[k_t, k, 1], np.pi / 2 - heading[k_t, k], length
                    )
                )
        loop = np.vstack([pos[k_t, :, :2], pos[k_t, :1, :2]])
        ring.set_data(loop[:, 0], loop[:, 1])
        hub.set_data([center[k_t, 0]], [center[k_t, 1]])
        title.set_text(f"{_label(ds)}   t = {t[k_t]:.1f} s")
        return [*trails, *heads, *(hulls or []), ring, hub, title]

    movie = animation(fig, draw, frames=index.size, blit=False)
    path = atomic_write(target, lambda tmp: movie.save(tmp, writer=writer(fps=fps), dpi=FRAME_DPI))
    plt.close(fig)
    return path
