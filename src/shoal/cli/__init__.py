"""The ``shoal`` command line: a thin shell over the public functions, one module per command.

It owns the commands and their output on the terminal, and may import every layer below
(scenario, design, engine, output); nothing in shoal imports it. :mod:`shoal.cli.common`
holds the typer app and what the commands share; each command module registers itself on
the app when imported; :func:`main` is the console script.

Exit codes: 0 when every condition holds, 1 when a condition fails (reported with its
evidence), 2 for bad input (one line naming the key, no traceback).
"""

from shoal.cli import (  # noqa: F401  (each registers its command on the app)
    agent_command,
    animate_command,
    design_command,
    init_file,
    listing,
    plot_command,
    reproduce_command,
    simulate_command,
    sitl_command,
    sweep_command,
)
from shoal.cli.common import app
from shoal.cli.entry import main

__all__ = ["app", "main"]
