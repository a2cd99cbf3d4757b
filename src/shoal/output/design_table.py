"""``shoal design`` on a terminal: the certificate as a table (rich), scenario text escaped."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from shoal.certify.channel import ChannelCertificate
from shoal.certify.theory import StabilityReport
from shoal.mission.design_result import Design
from shoal.text import for_terminal
from shoal.vehicles.capability import Capability


def print_design(cert: Design, console: Console, errors: Console | None = None) -> None:
    """Print a certificate as a table and its verdict; its warnings and failures to ``errors``.

    Warnings and failures are printed unwrapped (a terminal folds them; a pipe or a log
    gets one line each).

    Parameters
    ----------
    cert : Design
        The certificate of :func:`shoal.design`.
    console : rich.console.Console
        Where to print (the CLI's standard output).
    errors : rich.console.Console, optional
        Where the warnings and failures go (the CLI's standard error); ``console`` if None.
    """
    d = cert.to_dict()
    table = Table(
        title=f"shoal design: {for_terminal(cert.name)}", show_header=False, title_justify="left"
    )
    table.add_column("item", style="bold")
    table.add_column("value")
    topo = d["topology"]
    table.add_row("agents / axes", f"{cert.n_agents} / {cert.dimension}")
    table.add_row("spanning tree", for_terminal(cert.tree.describe()))
    if topo["re_lambda2"] is not None:
        bound = topo["re_lambda2_is_lower_bound"]
        table.add_row(
            "Re(lambda_2)",
            (">= " if bound else "")
            + f"{topo['re_lambda2']:.6f}"
            + (" (certified bound)" if bound else ""),
        )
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
        _stability_rows(table, cert.stability)
    if cert.channel is not None:
        _channel_row(table, cert.channel)
    if cert.capability is not None:
        _capability_row(table, cert.capability)
    if "safety" in d:
        _safety_row(table, d["safety"])
    if "resilience" in d:
        _resilience_rows(table, d["resilience"])
    if "switching" in d:
        _switching_row(table, d["switching"])
    console.print(table)
    errors = errors or console
    for w in cert.warnings:
        errors.print(f"[yellow]warning:[/] {for_terminal(w)}", highlight=False, soft_wrap=True)
    for line in cert.failures:
        errors.print(f"[red]fails:[/] {for_terminal(line)}", highlight=False, soft_wrap=True)
    console.print(
        "[bold green]formation achievable[/]"
        if cert.ok
        else "[bold red]formation NOT achievable[/]"
    )


def _stability_rows(table: Table, st: StabilityReport) -> None:
    """Theorem 1's verdict, and the first eight eigenvalues' c1, c2 and max Re."""
    worst = float(st.max_real_part.max()) if st.max_real_part.size else float("nan")
    table.add_row(
        "stability",
        ("[green]stable[/]" if st.stable else "[red]UNSTABLE[/]") + f"  max Re {worst:.4g}",
    )
    for lam, c1, c2, mr in list(zip(st.eigenvalues, st.c1, st.c2, st.max_real_part, strict=True))[
        :8
    ]:
        table.add_row(
            "",
            f"lambda {lam.real:.4f}{lam.imag:+.4f}j: c1 {c1:.4g}, c2 {c2:.4g}, max Re {mr:.4g}",
        )


def _channel_row(table: Table, ch: ChannelCertificate) -> None:
    """The channel's verdict, with its delay margin or its spectral radius per round."""
    verdict = {True: "[green]stable[/]", False: "[red]UNSTABLE[/]", None: "not certified"}
    margin = (
        "stable for every delay"
        if ch.delay_independent
        else ("" if ch.delay_margin is None else f"delay margin {ch.delay_margin:.4g} s")
    )
    table.add_row(
        "channel",
        f"{for_terminal(ch.description)}: {verdict[ch.stable]}"
        + (f", {margin}" if margin else "")
        + (f" ({ch.information})" if ch.kind == "ideal" and margin else "")
        + (
            f", rho {ch.extra['spectral_radius']:.4g} per round"
            if "spectral_radius" in ch.extra
            else ""
        ),
    )


def _capability_row(table: Table, c: Capability) -> None:
    """The capability verdict and every finite demand against its limit."""
    table.add_row(
        "capability",
        ("[green]ok[/]" if c.ok else "[red]EXCEEDS THE VEHICLE[/]")
        + "  "
        + ", ".join(
            f"{d.name} {(d.peak.min() if d.floor else d.peak.max()):.3g}"
            f"{'>=' if d.floor else '/'}{d.limit:.3g} {d.unit}"
            for d in c.demands
            if np.isfinite(d.limit)
        ),
    )


def _safety_row(table: Table, s: dict[str, Any]) -> None:
    """The safety filter's distance, the formation's clearance and slack, the verdict."""
    i, j = s["formation_clearance_pair"]
    slack = s["formation_barrier_slack"]
    table.add_row(
        "safety",
        ("[green]guaranteed[/]" if s["guaranteed"] else "[red]NOT GUARANTEED[/]")
        + f"  distance {s['distance']:g} m (kept {s['filter_distance']:.4g} m), range "
        f"{s['sensing_range']:.4g} m; formation clearance {s['formation_clearance']:.4g} m "
        f"(vehicles {i} and {j}, t = {s['formation_clearance_time']:.4g} s), barrier slack "
        + ("-" if slack is None else f"{slack:.3g} m/s^2")
        + {True: ", idle at the formation", False: ", may act at the formation", None: ""}[
            s["idle_at_formation"]
        ]
        + _packets(s),
    )


def _packets(s: dict[str, Any]) -> str:
    """What a filter that knows the others from packets counts on (empty by range)."""
    if s.get("sensing") != "messages":
        return ""
    if s["information_age"] is None:
        return "; from packets of no bounded age"
    return (
        f"; from packets at most {s['information_age']:.3g} s old (within "
        f"{s['position_uncertainty']:.3g} m, {s['velocity_uncertainty']:.3g} m/s)"
    )


def _resilience_rows(table: Table, r: dict[str, Any]) -> None:
    """The critical vehicles and links, the loss tolerance, and each event's verdict."""
    vehicles, links = r["critical_vehicles"], r["critical_links"]
    tolerance = r["loss_tolerance"]
    if vehicles is None:
        single = "single losses not judged (too large)"
    else:
        shown = [f"{s}->{t}" for s, t in links[:12]] + (["..."] if len(links) > 12 else [])
        single = f"critical vehicles {_ids(vehicles)}; critical links " + (
            ", ".join(shown) if links else "none"
        )
    if not r["loss_tolerance_computed"]:
        count = "not computed (too large)"
    elif tolerance is None:
        count = "no set of losses breaks the spanning tree"
    else:
        count = (
            f"{tolerance} vehicles lost break the spanning tree"
            if tolerance != 1
            else "1 vehicle lost breaks the spanning tree"
        )
    table.add_row("resilience", f"{single}; {count}")
    for e in r["events"]:
        verdict = (
            "[red]no spanning tree[/]"
            if not e["spanning_tree"]
            else {True: "[green]stable[/]", False: "[red]UNSTABLE[/]", None: "not checked"}[
                e["stable"]
            ]
        )
        roots = f", rooted at {_ids(e['roots'])}" if e["roots"] else ""
        table.add_row("event", f"{for_terminal(e['event'])}: {verdict}{roots}")


def _switching_row(table: Table, s: dict[str, Any]) -> None:
    """The switching certificate: the dwell proven against the scenario's, the worst found."""
    proven = s["proven_dwell_time"]
    if s["common_lyapunov"]:
        how = "any switching is stable (a common Lyapunov function)"
    elif proven is None:
        how = "no dwell time proven"
    else:
        how = f"dwell >= {proven:.4g} s proven ({s['method']})"
    first = s["first_diverging_dwell"]
    found = "" if first is None else f"; the search diverges at {first['dwell']:.4g} s"
    table.add_row(
        "switching",
        ("[green]certified[/]" if s["certified"] else "[red]NOT CERTIFIED[/]")
        + f"  {s['graphs']} graphs every {s['dwell_time']:g} s: {how}{found}",
    )


def _ids(values: list[int]) -> str:
    if not values:
        return "none"
    return ", ".join(str(v) for v in values[:12]) + (", ..." if len(values) > 12 else "")


def _vec(v: object) -> str:
    return for_terminal("[" + ", ".join(f"{x:.4f}" for x in v) + "]")  # type: ignore[attr-defined]


def print_gain_search(found: Any, console: Console) -> None:
    """The result of ``shoal design --search-gains``, in two lines.

    Parameters
    ----------
    found : GainSearch
        The search's result (:mod:`shoal.certify.gain_search`).
    console : rich.console.Console
        Where to print.
    """
    start = f"the scenario's K2 {_vec(found.start_K2)}: {found.start_rate:.4g} 1/s"
    if found.K2 is None:
        longest, what = found.longest_stable_round, "round"
        if found.longest_stable_delay is not None:
            longest, what = found.longest_stable_delay, "delay"
        console.print(
            "[red]no K2 converges over this channel[/] ("
            + start
            + ")"
            + (
                f"; the longest {what} some K2 tolerates is {longest:.4g} s"
                if longest is not None
                else ""
            ),
            highlight=False,
        )
        return
    centre = (
        ""
        if found.K1 is None
        else f"K1 = {_vec(found.K1)} (centre decay {found.center_decay:.4g} 1/s), "
    )
    console.print(
        f"gains for the channel: {centre}K2 = {_vec(found.K2)}, certified rate {found.rate:.4g} 1/s "
        f"(divides the error by 100 in {math.log(100.0) / found.rate:.4g} s); {start}",
        highlight=False,
    )
