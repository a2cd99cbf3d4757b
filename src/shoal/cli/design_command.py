"""``shoal design``: the certificate, the gain search, the fit and the graph figure."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from shoal.cli.common import _EPILOG_DESIGN, Quiet, _check_new_file, _err, _fail, _out, _stage, app
from shoal.errors import (
    ScenarioError,
    ShoalError,
)
from shoal.json_text import json_text
from shoal.mission.design import design
from shoal.output.design_table import print_design, print_gain_search
from shoal.scenario.load import load_scenario
from shoal.text import for_terminal


@app.command("design", epilog=_EPILOG_DESIGN)
def design_command(
    scenario: Annotated[str, typer.Argument(help="Scenario file or packaged scenario name.")],
    as_json: Annotated[
        bool, typer.Option("--json", help="Print the certificate as JSON.", metavar="")
    ] = False,
    search_gains: Annotated[
        bool,
        typer.Option(
            "--search-gains",
            help="Also search the K2 that converges fastest over the scenario's channel "
            "(TDMA slots or one constant delay).",
        ),
    ] = False,
    center_decay: Annotated[
        tuple[float, float] | None,
        typer.Option(
            "--center-decay",
            metavar="SLOWEST FASTEST",
            help="With --search-gains, search K1 too: the centre's modes keep their "
            "frequencies and decay at a rate between SLOWEST and FASTEST (1/s).",
        ),
    ] = None,
    fit: Annotated[
        Path | None,
        typer.Option(
            "--fit",
            metavar="FILE",
            help="When the hulls cannot fly the formation, write the scenario slowed down "
            "(or else rescaled) until they can to FILE.",
        ),
    ] = None,
    force: Annotated[
        bool, typer.Option("--force", help="Overwrite the --fit or --plot file.", metavar="")
    ] = False,
    plot: Annotated[
        Path | None,
        typer.Option(
            "--plot",
            metavar="FILE",
            help="Draw the communication graph (who hears whom, roots marked) to FILE (.png, .pdf).",
        ),
    ] = None,
    quiet: Quiet = False,
) -> None:
    """Certify a scenario: spanning tree, Theorem 1 (feasibility, stability), Theorem 2 gains.

    A fleet of hulls also gets the capability check; when a demand exceeds a hull, the
    slow-down and the size scale at which every demand fits are searched and reported.
    Exit 0 when every condition holds, 1 when one fails (or --fit finds nothing that
    fits), 2 for bad input.
    """
    envelope = None
    try:
        if center_decay is not None and not search_gains:
            raise ScenarioError("--center-decay", "searches K1 with --search-gains only")
        sc = load_scenario(scenario)
        if fit is not None:
            _check_new_file(fit, force, "--fit")
        if plot is not None:
            if plot.suffix.lower() not in (".png", ".pdf"):
                raise ScenarioError("--plot", f"expected a .png or .pdf file, got {plot.name!r}")
            _check_new_file(plot, force, "--plot")
            _draw_graph(sc, plot)
        with _stage(f"designing {sc.name}", quiet):
            cert = design(sc)
        with _stage("searching the gains", quiet):
            found = _search_gains(sc, cert, center_decay) if search_gains else None
        with _stage("searching the slow-down and the size the hulls can fly", quiet):
            envelope = _envelope(sc, cert, fit)
    except ShoalError as exc:
        raise _fail(exc) from None
    if as_json:
        data = cert.to_dict()
        if found is not None:
            data["gain_search"] = found.to_dict()
        if envelope is not None and data.get("capability") is not None:
            data["capability"]["fit"] = envelope.as_json()
        sys.stdout.write(json_text(data) + "\n")
    else:
        print_design(cert, _out, _err)
        if found is not None:
            print_gain_search(found, _out)
        if envelope is not None:
            _err.print(
                f"[yellow]envelope:[/] {for_terminal(envelope.describe())}",
                highlight=False,
                soft_wrap=True,
            )
    if fit is not None and envelope is not None:
        if envelope.time_factor is None and envelope.size_factor is None:
            _err.print("no slow-down or size scale fits: nothing written", highlight=False)
            raise typer.Exit(1)
        _out.print(f"wrote {for_terminal(fit)}", highlight=False) if not as_json else None
    raise typer.Exit(0 if cert.ok else 1)


def _draw_graph(sc: Any, target: Path) -> None:
    """The communication graph of ``sc`` into ``target``, atomically."""
    import matplotlib.pyplot as plt

    from shoal.output.graph_plot import graph_figure
    from shoal.output.io import atomic_write

    fig = graph_figure(sc.topology, f"{sc.name}: communication graph")
    fmt = target.suffix.lower().lstrip(".")
    atomic_write(target, lambda tmp: fig.savefig(tmp, format=fmt, dpi=150))
    plt.close(fig)


def _envelope(sc: Any, cert: Any, target: Path | None) -> Any:
    """The fit of ``design`` when the capability check fails; writes ``target`` if given."""
    from shoal.mission import fit as envelope
    from shoal.output.io import atomic_write
    from shoal.scenario.load import read_toml
    from shoal.toml_text import dumps

    if cert.capability is None or cert.capability.ok:
        if target is not None:
            raise ScenarioError("--fit", "the hulls already fly this formation: nothing to fit")
        return None
    data = read_toml(sc.source, sc.name)
    try:
        found = envelope.fit_envelope(data, sc, cert)
    except ScenarioError:
        if target is not None:
            raise
        return None
    if target is not None and (found.time_factor or found.size_factor):
        if found.time_factor is not None:
            values = envelope.time_scaled(data, sc, cert, found.time_factor)
            how = f"slowed down {found.time_factor:.4g} times"
        else:
            values = envelope.size_scaled(data, sc, found.size_factor)
            how = f"scaled {found.size_factor:.4g} times in size"
        values["name"] = f"{sc.name}-fitted"
        text = dumps(values, header=f"{sc.name}, {how} by shoal design --fit: every demand fits")
        atomic_write(target, lambda tmp: tmp.write_text(text, encoding="utf-8"))
    return found


def _search_gains(sc: Any, cert: Any, center_decay: tuple[float, float] | None) -> Any:
    """The gain search of ``design --search-gains`` (:mod:`shoal.certify.gain_search`)."""
    from shoal.certify.gain_search import search_scenario_gains

    return search_scenario_gains(sc, cert, center_decay)
