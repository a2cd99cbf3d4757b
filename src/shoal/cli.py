"""The ``shoal`` command line: a thin shell over the public functions.

Exit codes: 0 when every condition holds, 1 when a condition fails (reported with its
evidence), 2 for bad input (one line naming the key, no traceback).
"""

from __future__ import annotations

import json
import sys
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from shoal.design import Design, design
from shoal.errors import ShoalError
from shoal.scenario import load_scenario

app = typer.Typer(
    add_completion=False, no_args_is_help=True, help="Design, certify and simulate AUV formations."
)
_out = Console()
_err = Console(stderr=True)


@app.callback()
def _root() -> None:
    """shoal: design, certify and simulate time-varying formation control for AUV fleets."""


def _fail(exc: ShoalError) -> typer.Exit:
    _err.print(
        f"[bold red]error:[/] {escape(str(exc))}", markup=True, highlight=False, soft_wrap=True
    )
    return typer.Exit(2)


@app.command("design")
def design_command(
    scenario: Annotated[str, typer.Argument(help="Scenario file or packaged scenario name.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print the certificate as JSON.")] = False,
) -> None:
    """Certify a scenario: spanning tree, Theorem 1 (feasibility, stability), Theorem 2 gains."""
    try:
        cert = design(load_scenario(scenario))
    except ShoalError as exc:
        raise _fail(exc) from None
    if as_json:
        sys.stdout.write(json.dumps(cert.to_dict(), indent=2) + "\n")
    else:
        _print_design(cert)
    raise typer.Exit(0 if cert.ok else 1)


def _print_design(cert: Design) -> None:
    d = cert.to_dict()
    table = Table(title=f"shoal design: {cert.name}", show_header=False, title_justify="left")
    table.add_column("item", style="bold")
    table.add_column("value")
    topo = d["topology"]
    table.add_row("agents / axes", f"{cert.n_agents} / {cert.dimension}")
    table.add_row("spanning tree", escape(cert.tree.describe()))
    if topo["re_lambda2"] is not None:
        table.add_row("Re(lambda_2)", f"{topo['re_lambda2']:.6f}")
    if cert.left_vector is not None and cert.n_agents <= 12:
        table.add_row("u1~", _vec(cert.left_vector))
    table.add_row("K1", _vec(cert.K1))
    table.add_row("centre modes", ", ".join(f"{z.real:.4f}{z.imag:+.4f}j" for z in cert.modes))
    table.add_row("K2", ("-" if cert.K2 is None else _vec(cert.K2)) + f"  ({cert.K2_source})")
    f = cert.feasibility
    table.add_row(
        "feasibility",
        ("[green]feasible[/]" if f.feasible else "[red]INFEASIBLE[/]")
        + f"  max residual {f.max_residual:.3g} ({f.method})",
    )
    if cert.stability is not None:
        st = cert.stability
        worst = float(st.max_real_part.max()) if st.max_real_part.size else float("nan")
        table.add_row(
            "stability",
            ("[green]stable[/]" if st.stable else "[red]UNSTABLE[/]") + f"  max Re {worst:.4g}",
        )
        for lam, c1, c2, mr in list(
            zip(st.eigenvalues, st.c1, st.c2, st.max_real_part, strict=True)
        )[:8]:
            table.add_row(
                "",
                f"lambda {lam.real:.4f}{lam.imag:+.4f}j: c1 {c1:.4g}, c2 {c2:.4g}, max Re {mr:.4g}",
            )
    _out.print(table)
    for w in cert.warnings:
        _out.print(f"[yellow]warning:[/] {escape(w)}", highlight=False)
    for line in cert.failures:
        _out.print(f"[red]fails:[/] {escape(line)}", highlight=False)
    _out.print(
        "[bold green]formation achievable[/]"
        if cert.ok
        else "[bold red]formation NOT achievable[/]"
    )


def _vec(v: object) -> str:
    return escape("[" + ", ".join(f"{x:.4f}" for x in v) + "]")  # type: ignore[attr-defined]


def main() -> None:
    """Entry point of the ``shoal`` console script."""
    app()


if __name__ == "__main__":  # pragma: no cover
    main()
