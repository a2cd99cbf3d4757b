"""The paper at sea: the corrected simulations over a realistic acoustic modem.

Each corrected simulation is flown over TDMA slots under both information models, with a
fast modem (2 s slots, a 10 s round, 1 % of the packets lost) and a slow one (32-byte
packets at 80 bit/s plus a 0.3 s guard: 3.5 s slots, a 17.5 s round, 20 % lost), both with
a 1500 m range, for 180 s (ten rounds of the slow modem). For each: what ``shoal design`` certifies, what the fleet does, and, over
the slow modem, the gains that ``shoal design --search-gains`` finds (flown too).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from shoal.certify.gain_search import GainSearch
from shoal.output.metrics import shape_fraction
from shoal.vehicles.capability import HOLDS_FRACTION

if TYPE_CHECKING:
    import xarray as xr

    from shoal.reproduce.reproduction import Reproduction

#: The two modems: name -> the channel table (without the information model).
MODEMS: dict[str, dict[str, Any]] = {
    "fast": {
        "kind": "tdma",
        "slot": 2.0,
        "loss": "independent",
        "loss_probability": 0.01,
        "max_range": 1500.0,
    },
    "slow": {
        "kind": "tdma",
        "packet_bytes": 32,
        "bit_rate": 80.0,
        "guard": 0.3,
        "loss": "independent",
        "loss_probability": 0.2,
        "max_range": 1500.0,
    },
}
#: Seconds flown at sea: ten rounds of the slow modem (the paper's runs last 60 s).
DURATION = 180.0


def sea_variants() -> list[tuple[str, str, dict[str, Any]]]:
    """(base scenario, variant suffix, values) of every run of the section."""
    out = []
    for base in ("paper-sim1", "paper-sim2", "paper-sim3"):
        for modem, table in MODEMS.items():
            for information in ("messages", "relative"):
                values = {
                    "channel": {**table, "information": information},
                    "simulation.duration": DURATION,
                }
                out.append((base, f"{modem}-{information}", values))
    return out


def center_shift(ds: xr.Dataset, ideal: xr.Dataset) -> float:
    """Largest distance between the fleet's mean position and the ideal run's (m).

    Over the last 20 s that both ran (the paper's runs last 60 s).

    Parameters
    ----------
    ds, ideal : xarray.Dataset
        The run over the channel and the corrected simulation over ideal links.
    """
    n = min(ds.sizes["time"], ideal.sizes["time"])
    t = ds["time"].values[:n]
    late = t >= t[-1] - 20.0
    a = ds["position"].values[:n].mean(axis=1)
    b = ideal["position"].values[:n].mean(axis=1)
    if not late.any():
        return math.inf
    return float(np.linalg.norm(a - b, axis=-1)[late].max())


def sea_report(
    runs: dict[tuple[str, str], Reproduction],
    ideal: dict[str, Reproduction],
    found: dict[tuple[str, str], tuple[GainSearch | None, Reproduction | None]],
) -> str:
    """The section of REPORT.md (Markdown).

    Parameters
    ----------
    runs : dict
        The variants' reproductions, by (base, suffix).
    ideal : dict
        The corrected simulations over ideal links, by name.
    found : dict
        By (base, suffix) of the slow modem: the gain search and the run with its gains.
    """
    lines = [
        "",
        "## The paper at sea: the corrected simulations over an acoustic modem\n",
        "Each corrected simulation flown over TDMA slots (one packet per vehicle per round), with a fast",
        "modem (2 s slots: a 10 s round, 1 % of the packets lost) and a slow one (32-byte packets at",
        "80 bit/s plus a 0.3 s guard: 3.5 s slots, a 17.5 s round, 20 % lost), both with a 1500 m range,",
        "under both information models ('messages': the packet carries the sender's state, the",
        "receiver's own is current; 'relative': the relative state is sensed in the sender's slot and",
        "held). 'certified' is `shoal design` over the lossless round (exact monodromy); 'estimate'",
        "the Monte Carlo convergence rate over the losses (95 % interval; with a moving centre it is",
        "the centre's decay); 'centre' what the slots do to the centre's motion; 'shape' the",
        "largest shape error over the last 20 s against the run's own centre, as a fraction of the",
        f"formation's size (the formation holds below {HOLDS_FRACTION:g}); 'centre shift' the",
        "largest distance between the fleet's mean position and the ideal fleet's over 40-60 s",
        "(the ideal runs last 60 s; those at sea 180 s, ten rounds of the slow modem).\n",
        "| scenario | modem | information | certified | rate (1/s) | estimate (1/s) | centre | shape | centre shift (m) | holds | lost / sent |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for (base, suffix), r in runs.items():
        lines.append(_row(base, suffix, r, ideal[base].result))
    lines += [
        "",
        "Gains that `shoal design --search-gains` finds over the slow modem (the shape's certified",
        "convergence rate, K2 within 10^-2 to 10 times the design's), flown over the same lossy channel:\n",
        "| scenario | information | design K2 | its rate (1/s) | found K2 | its rate (1/s) | shape with the found K2 | holds |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for (base, suffix), (search, flown) in found.items():
        information = suffix.split("-", 1)[1]
        if search is None:
            continue
        start = f"[{search.start_K2[0]:.4g}, {search.start_K2[1]:.4g}]"
        if search.K2 is None:
            longest = search.longest_stable_round
            text = "none converges" + (
                f"; the longest round some K2 tolerates: {longest:.3g} s" if longest else ""
            )
            lines.append(
                f"| {base} | {information} | {start} | {search.start_rate:.3g} | {text} | - | - | - |"
            )
            continue
        shape = math.inf if flown is None else shape_fraction(flown.result, _end(flown) - 20.0)
        lines.append(
            f"| {base} | {information} | {start} | {search.start_rate:.3g} | "
            f"[{search.K2[0]:.4g}, {search.K2[1]:.4g}] | {search.rate:.3g} | {_fraction(shape)} | "
            f"{'yes' if shape < HOLDS_FRACTION else 'no'} |"
        )
    lines += [
        "",
        "Over message links the formation holds on both modems: each vehicle's own state is current,",
        "so long rounds slow the coupling without destabilising it; the moving centres of Simulations",
        "2 and 3 are damped by the slots (the fleet drifts from the planned centre) and the formation",
        "keeps a steady distortion while the centre moves. Relative links hold the receiver's own part",
        "too: rounds of 10 s and more are past their first unstable round, and the certificate says so",
        "before the run diverges.",
    ]
    return "\n".join(lines) + "\n"


def _end(r: Reproduction) -> float:
    return float(r.result["time"].values[-1])


def _fraction(value: float) -> str:
    return "diverged" if not math.isfinite(value) else f"{value:.3g}"


def _row(base: str, suffix: str, r: Reproduction, ideal: xr.Dataset) -> str:
    """One line of the variants' table."""
    modem, information = suffix.split("-", 1)
    ch = r.design.channel
    certified = {True: "stable", False: "UNSTABLE", None: "not certified"}[
        None if ch is None else ch.extra.get("stable_lossless", ch.stable)
    ]
    rate = "-" if ch is None else f"{ch.extra.get('convergence_rate', float('nan')):.3g}"
    estimate = "-"
    if ch is not None and ch.extra.get("loss_estimate"):
        low, high = ch.extra["loss_estimate"]["convergence_rate_95"]
        estimate = f"{low:.3g} to {high:.3g}"
    centre = "-"
    if ch is not None and "centre_rate" in ch.extra:
        if ch.extra["ideal_centre_rate"] < 0:
            centre = "stationary (stable modes)"
        elif abs(ch.extra["centre_rate"]) < 1e-9:
            centre = "moves as planned"
        elif ch.extra["centre_rate"] < 0:
            centre = f"damped at {-ch.extra['centre_rate']:.3g} 1/s"
        else:
            centre = f"grows at {ch.extra['centre_rate']:.3g} 1/s"
    shape = shape_fraction(r.result, _end(r) - 20.0)
    channel = r.metrics.get("channel", {})
    sent = channel.get("packets_received", 0) + channel.get("packets_lost", 0)
    return (
        f"| {base} | {modem} | {information} | {certified} | {rate} | {estimate} | {centre} | "
        f"{_fraction(shape)} | {center_shift(r.result, ideal):.3g} | "
        f"{'yes' if shape < HOLDS_FRACTION else 'no'} | {channel.get('packets_lost', 0)} / {sent} |"
    )
