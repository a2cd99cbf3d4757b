"""``shoal animate``: a GIF or MP4 of a saved result."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from shoal.cli.common import _EPILOG_ANIMATE, Quiet, _fail, _out, _stage, app
from shoal.errors import (
    ScenarioError,
    ShoalError,
)
from shoal.text import for_terminal


@app.command("animate", epilog=_EPILOG_ANIMATE)
def animate_command(
    result: Annotated[Path, typer.Argument(help="A result.nc written by shoal simulate.")],
    output: Annotated[
        Path, typer.Option("-o", "--output", metavar="FILE", help="The GIF to write.")
    ],
    force: Annotated[
        bool, typer.Option("--force", help="Overwrite an existing file.", metavar="")
    ] = False,
    frames: Annotated[
        int, typer.Option("--frames", min=2, max=2000, help="Frames in the GIF.")
    ] = 120,
    fps: Annotated[int, typer.Option("--fps", min=1, max=60, help="Frames per second.")] = 15,
    size: Annotated[
        str, typer.Option("--size", metavar="WxH", help="Frame size in pixels, such as 800x720.")
    ] = "800x720",
    quiet: Quiet = False,
) -> None:
    """An animated GIF (or MP4 where ffmpeg is) of the fleet with trails and the polygon."""
    from shoal.output import animation, io

    try:
        if output.suffix.lower() not in (".gif", ".mp4"):
            raise ScenarioError("-o", f"expected a .gif or .mp4 file name, got {output.name!r}")
        pixels = _frame_size(size)
        io.check_new_file(output, force, "-o")
        ds = io.read_result(result)
        with _stage(f"drawing {frames} frames", quiet):
            animation.animate(ds, output, frames=frames, fps=fps, size=pixels)
    except ShoalError as exc:
        raise _fail(exc) from None
    _out.print(f"wrote {for_terminal(output)}", highlight=False)


def _frame_size(text: str) -> tuple[int, int]:
    """``--size WxH`` as pixels: each side 100 to 4000."""
    parts = text.lower().split("x")
    if len(parts) != 2 or not all(p.strip().isdigit() for p in parts):
        raise ScenarioError(
            "--size", f"expected WIDTHxHEIGHT in pixels, such as 800x720, got {text!r}"
        )
    width, height = (int(p) for p in parts)
    if not (100 <= width <= 4000 and 100 <= height <= 4000):
        raise ScenarioError("--size", f"each side from 100 to 4000 pixels, got {text!r}")
    return width, height
