"""``shoal init``: a commented scenario to start from."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from shoal.cli.common import _EPILOG_INIT, _check_new_file, _fail, _out, app
from shoal.errors import (
    ScenarioError,
    ShoalError,
)
from shoal.text import for_terminal


@app.command("init", epilog=_EPILOG_INIT)
def init_command(
    target: Annotated[Path, typer.Argument(help="The scenario file to write (.toml).")],
    force: Annotated[bool, typer.Option("--force", help="Overwrite it.", metavar="")] = False,
) -> None:
    """Write a commented scenario to start from: four vehicles, a rotating square, a ring."""
    from importlib import resources

    from shoal.output.io import atomic_write

    try:
        if target.suffix.lower() != ".toml":
            raise ScenarioError("target", f"expected a .toml file name, got {target.name!r}")
        _check_new_file(target, force, "target")
        text = (resources.files("shoal") / "templates" / "scenario.toml").read_text("utf-8")
        atomic_write(target, lambda tmp: tmp.write_text(text, encoding="utf-8"))
    except ShoalError as exc:
        raise _fail(exc) from None
    _out.print(
        f"wrote {for_terminal(target)}; next: shoal design {for_terminal(target)}", highlight=False
    )
