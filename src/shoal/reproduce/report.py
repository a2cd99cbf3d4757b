"""REPORT.md of a reproduction: each claim of the paper beside the reproduced number.

Every reproduced number is computed from a design or a run of :mod:`shoal.reproduce.paper`; only
the paper's own quoted values (the claims being checked) are written in as text.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import xarray as xr

from shoal.certify.theory import center_modes, stability, theorem2_gain
from shoal.output.metrics import formation_verdict, shape_error, shape_fraction

if TYPE_CHECKING:
    from shoal.reproduce.reproduction import Reproduction


def _c(z: complex) -> str:
    return f"{z.real:.4g} {'+' if z.imag >= 0 else '-'} {abs(z.imag):.4g}j"


def _modes(k1: Any) -> str:
    m = center_modes(k1)
    if np.allclose(m.imag, 0):
        return ", ".join(f"{v.real:.4g}" for v in m)
    return _c(m[np.argmax(m.imag)]).replace(" + ", " ± ")


def _vec(v: Any, digits: int = 4) -> str:
    return "[" + ", ".join(f"{x:.{digits}f}" for x in np.asarray(v, float)) + "]"


def _after(ds: xr.Dataset, var: str, t0: float) -> np.ndarray:
    return ds[var].values[ds["time"].values >= t0]


def _center_period(ds: xr.Dataset, axis: int = 0) -> float:
    """Mean spacing of upward zero crossings of c(t) - mean, times 1 (s)."""
    t = ds["time"].values
    c = ds["center_position"].values[:, axis]
    c = c - c.mean()
    up = np.flatnonzero((c[:-1] < 0) & (c[1:] >= 0))
    if up.size < 2:
        return float("nan")
    times = t[up] - c[up] * (t[up + 1] - t[up]) / (c[up + 1] - c[up])
    return float(np.diff(times).mean())


def _center_drift(ds: xr.Dataset, t0: float) -> float:
    c = _after(ds, "center_position", t0)
    return float(np.abs(c - c[-1]).max())


def _measured_gap(ds: xr.Dataset) -> float:
    u = ds["left_eigenvector"].values
    meas = np.einsum("j,tjk->tk", u, ds["position"].values - ds["formation_position"].values)
    return float(np.nanmax(np.abs(meas - ds["center_position"].values)))


def _graph_section(s1: Reproduction, re2: float, lam: np.ndarray) -> list[str]:
    """The graph of Figure 5: its Laplacian eigenvalues, lambda_2 and u1~."""
    lines: list[str] = []
    add = lines.append
    add("## The graph (Figure 5)\n")
    add(f"Directed 5-cycle, 0/1 weights. Laplacian eigenvalues: {', '.join(_c(z) for z in lam)}.")
    add(
        f"Re(lambda_2) = {re2:.6f} (1 - cos 72° = {1 - np.cos(np.radians(72)):.6f}); u1~ = {_vec(s1.design.left_vector)}.\n"
    )
    return lines


def _simulation1_section(s1: Reproduction, p1: Reproduction) -> list[str]:
    """Simulation 1: the figure-eight with a stationary centre, corrected and as printed."""
    lines: list[str] = []
    add = lines.append
    add("## Simulation 1: figure-eight, stationary centre\n")
    add("| claim | paper | reproduced |")
    add("|---|---|---|")
    add(f"| centre modes of K1 = [-2, -1.2] | 0.58 ± 1.26j | {_modes(s1.design.K1)} |")
    add(f"| K2 by Theorem 2 | [0.3416, 0.7330] | {_vec(s1.design.K2)} |")
    add(
        f"| Theorem 1 (corrected formation) | achieved | feasible ({s1.design.feasibility.method}, residual {s1.design.feasibility.max_residual:.3g}), stable (max Re {s1.design.stability.max_real_part.max():.4f}) |"
    )
    add(
        f"| convergence | formation reached | E(60) = {s1.metrics['final_error']:.3g}; E < 1e-3 from t = {s1.metrics['settling_time_1e-3']} s |"
    )
    add(
        f"| stationary centre | yes | centre moves at most {_center_drift(s1.result, 20.0):.3g} m over [20, 60] s |"
    )
    add(f"| centre formula (Lemma 5) vs run | - | max gap {_measured_gap(s1.result):.3g} m |")
    pe = _after(p1.result, "formation_error", 10.0)
    add(
        f"| as printed (m_vX = ω r (sin φ - 1) g) | achieved | infeasible: neighbour residual {p1.design.feasibility.max_residual:.4g} on [45, 60] s; E(t) stays in [{pe.min():.3g}, {pe.max():.3g}] after t = 10 s |"
    )
    add("")
    add(
        "Corrections: m_vX must be the derivative of m_xX, -ω r sin(φ) g (the printed velocity is not);"
    )
    add(
        "the phase runs over i = 1..N (printed i = 2..N); the quoted modes 0.58 ± 1.26j do not belong to"
    )
    add(
        'K1 = [-2, -1.2], and only that K1 reproduces the stated K2; "0.4T radians" means 0.4π = 2π/5.\n'
    )
    return lines


def _simulation2_section(
    s1: Reproduction,
    s2: Reproduction,
    p2: Reproduction,
    printed_k1_sim2: np.ndarray,
    k2_sim2_thm2: np.ndarray,
) -> list[str]:
    """Simulation 2: the pentagon carried along a Lissajous figure-eight."""
    lines: list[str] = []
    add = lines.append
    add("## Simulation 2: pentagon carried along a Lissajous figure-eight\n")
    add("| claim | paper | reproduced |")
    add("|---|---|---|")
    add(
        f"| centre modes of the printed K1 = {_vec(printed_k1_sim2, 1)} | ±0.5j | {_modes(printed_k1_sim2)} (one unstable) |"
    )
    add(
        f"| centre modes of the corrected K1 = {_vec(s2.design.K1, 2)} | ±0.5j | {_modes(s2.design.K1)} |"
    )
    add(
        f"| K2 = [1.3416, 2.7330] | Theorem 2 | not the Theorem-2 gain for this K1 ({_vec(k2_sim2_thm2)}); Simulation 1's K2 + [1, 2] = {_vec(s1.design.K2 + np.array([1.0, 2.0]))}; passes Theorem 1 (max Re {s2.design.stability.max_real_part.max():.4f}) |"
    )
    add(f"| convergence | formation reached | E(60) = {s2.metrics['final_error']:.3g} |")
    add(
        f"| periodic centre | yes | period {_center_period(s2.result):.3f} s (2π/0.5 = {2 * np.pi / 0.5:.3f} s) |"
    )
    add(
        f"| as printed (K1 = [3, 1.2], m_vY = 2ωr cos(ωt)) | achieved | unstable: max Re {p2.design.stability.max_real_part.max():.4f} at lambda = {_c(p2.design.stability.eigenvalues[p2.design.stability.worst])}; run {'diverged: ' + p2.metrics['partial_reason'] if p2.metrics['partial'] else 'completed'} |"
    )
    add("")
    add(
        "Corrections: K1 = [-0.25, 0] gives the stated modes ±0.5j (the sign was lost in print). The printed"
    )
    add(
        "m_vY = 2ωr cos(ωt) mismatches m_xY' = 2ωr cos(2ωt), but by the same function for every agent: still"
    )
    add("feasible, only the centre moves; the corrected scenario uses cos(2ωt).\n")
    return lines


def _simulation3_section(
    s3: Reproduction, p3: Reproduction, printed_k1_sim3: np.ndarray, re2: float
) -> list[str]:
    """Simulation 3: the rotating pentagon with a periodic centre."""
    lines: list[str] = []
    add = lines.append
    add("## Simulation 3: rotating pentagon, periodic centre\n")
    add("| claim | paper | reproduced |")
    add("|---|---|---|")
    add(
        f"| centre modes of the printed K1 = [0.25, 0] | ±0.5j | {_modes(printed_k1_sim3)} (one unstable) |"
    )
    add(
        f"| centre modes of the corrected K1 = {_vec(s3.design.K1, 2)} | ±0.5j | {_modes(s3.design.K1)} |"
    )
    k2_thm2_s3 = theorem2_gain(s3.design.K1, re2).K2
    add(
        f"| K2 = [1.57, 4.32] | given | passes Theorem 1 (max Re {s3.design.stability.max_real_part.max():.4f}); the Theorem-2 gain would be {_vec(k2_thm2_s3)} |"
    )
    add(f"| convergence | formation reached | E(60) = {s3.metrics['final_error']:.3g} |")
    amp = float(np.abs(s3.result["center_position"].values).max())
    add(
        f'| "the centre varied randomly within 10 m" | random | deterministic: periodic, period {_center_period(s3.result):.3f} s, amplitude {amp:.3g} m set by the initial states |'
    )
    add(
        f"| as printed (m_xY = r cos(2ωt + ...)) | achieved | infeasible: residual {p3.design.feasibility.max_residual:.4g} on [45, 60] s, up to {p3.design.feasibility.peak_residual:.4g} over [0, 60] s; E(60) = {p3.metrics['final_error']:.3g} |"
    )
    add("")
    add(
        "Corrections: m_xY = r cos(φ_i) so that m_vY = -ωr sin(φ_i) is its derivative; K1 = [-0.25, 0]."
    )
    add(
        "Initial states of Simulations 2 and 3: the paper gives no seed; shoal fixes one draw (docs/theory.md §6).\n"
    )
    return lines


def _errata_section(s1: Reproduction, printed_k1_sim3: np.ndarray) -> list[str]:
    """The paper's other errata."""
    lines: list[str] = []
    add = lines.append
    st_printed_k1 = stability(printed_k1_sim3, [1.57, 4.32], s1.design.stability.eigenvalues)
    add("## Other errata\n")
    add(
        "- Theorem 1's stability condition is over lambda_2..lambda_N, not 1..N (lambda_1 = 0 gives A itself,"
    )
    add("  whose modes are the centre's and are allowed on the imaginary axis).")
    add('- Eq. 24 reads theta where theta~ is meant; the ARE of Theorem 2 lacks "= 0".')
    add(
        "- Eqs. 55-56 print the simulation model with (B2 K1 + B1 B2^T); it is x' = v, v' = u per axis."
    )
    add("- Lemma 5 prints c0 twice and (u1~^H (x) I2) where (u1~^H (x) B2) is meant.")
    add(
        '- Cross-references in the proofs of Theorems 1 and 2 point at the wrong equations; "G obtains a'
    )
    add('  spanning tree" is an assumption, not a conclusion.')
    add(
        f"- With the sign-lost K1 = [0.25, 0] of Simulation 3 the subsystems would be "
        f"{'stable' if st_printed_k1.stable else 'unstable'} (max Re {st_printed_k1.max_real_part.max():.4f}),"
        " but the centre itself diverges (mode +0.5).\n"
    )
    return lines


def _files_section(runs: dict[str, Reproduction]) -> list[str]:
    """The reproduction's files, one folder per scenario."""
    lines: list[str] = []
    add = lines.append
    add("## Files\n")
    for name in runs:
        r = runs[name]
        flag = " (partial)" if r.metrics["partial"] else ""
        add(
            f"- `{name}/`: result.nc{flag}, summary.json, figures/ (trajectories, velocities, snapshots, error, center)"
        )
    return lines


def paper_report(runs: dict[str, Reproduction]) -> str:
    """The report on the paper's three simulations, corrected and as printed (Markdown).

    Parameters
    ----------
    runs : dict
        The six packaged paper scenarios' reproductions, by name.
    """
    s1, s2, s3 = runs["paper-sim1"], runs["paper-sim2"], runs["paper-sim3"]
    p1, p2, p3 = (
        runs["paper-sim1-as-printed"],
        runs["paper-sim2-as-printed"],
        runs["paper-sim3-as-printed"],
    )
    lam = s1.design.eigenvalues
    re2 = s1.design.re_lambda2
    k2_sim2_thm2 = theorem2_gain(s2.design.K1, re2).K2
    printed_k1_sim3 = np.array([0.25, 0.0])
    printed_k1_sim2 = p2.design.K1
    lines: list[str] = []
    add = lines.append
    add("# Reproducing Shao, Wan, Xu (Appl. Sci. 2024, 14, 6377) with shoal\n")
    add(
        "Every reproduced number below comes from a design or a simulation run by `shoal reproduce paper`;"
    )
    add("the corrections are those of docs/theory.md (§6-7). Integrator: rk4, dt = 0.01 s, 60 s.\n")
    lines += _graph_section(s1, re2, lam)
    lines += _simulation1_section(s1, p1)
    lines += _simulation2_section(s1, s2, p2, printed_k1_sim2, k2_sim2_thm2)
    lines += _simulation3_section(s3, p3, printed_k1_sim3, re2)
    lines += _errata_section(s1, printed_k1_sim3)
    lines += _files_section(runs)
    return "\n".join(lines) + "\n"


def remus_report(remus: dict[tuple[str, str], Reproduction]) -> str:
    """The report on the corrected simulations flown by REMUS 100 vehicles (Markdown).

    Parameters
    ----------
    remus : dict
        The variants' reproductions, by (base scenario, variant suffix).
    """
    lines = [
        "",
        "## Beyond the paper: the corrected simulations flown by REMUS 100 vehicles\n",
        "Each vehicle is the 3-DOF model of docs/vehicles.md with the REMUS 100 coefficients (Prestero 2001),",
        "driven by the computed-torque inner loop (course heading). Full planar actuation (a sway force) is",
        "the paper's idealisation: a real REMUS 100 has none. Variants: nominal; a 0.3 m/s current towards",
        "45° with and without current feed-forward; actuator limits 40 N, 40 N, 10 N m (assumed).",
        "'vs ideal' is the largest distance from the double-integrator fleet; 'shape' the largest position",
        "error against the run's own centre over the last 20 s.\n",
        "| scenario | variant | capability | vs ideal (m) | shape, last 20 s (m) | saturated samples | energy (J) |",
        "|---|---|---|---|---|---|---|",
    ]
    for (base, suffix), r in remus.items():
        m = r.metrics
        cap = r.design.capability
        cap_text = (
            "-"
            if cap is None
            else (
                "ok" if cap.ok else "exceeds: " + ", ".join(d.name for d in cap.demands if not d.ok)
            )
        )
        t_end = float(r.result["time"].values[-1])
        partial = " (diverged)" if m["partial"] else ""
        lines.append(
            f"| {base} | {suffix}{partial} | {cap_text} | {m.get('ideal_position_error_max', float('nan')):.3g} | "
            f"{shape_error(r.result, t_end - 20.0):.3g} | {100 * m.get('saturation_fraction', 0.0):.0f}% | "
            f"{m.get('energy', float('nan')):.4g} |"
        )
    lines += [
        "",
        "Nominal and with feed-forward the inner loop linearises exactly: the AUV fleet is the ideal fleet to",
        "integrator accuracy. Without feed-forward the current is an unmodelled disturbance. With the assumed",
        "limits the sway and yaw channels saturate and the formation is not held.",
    ]
    return "\n".join(lines) + "\n"


def survey_report(survey: dict[str, Any]) -> str:
    """The section on the survey-remus100 mission (Markdown).

    Parameters
    ----------
    survey : dict
        The mission's reproductions, by variant suffix.
    """
    lines = [
        "",
        "## A real mission: five REMUS 100 torpedoes on a survey transect\n",
        "The packaged `survey-remus100`: five REMUS 100 torpedoes (propeller and rudder, no sway thruster;",
        "thrust 10.1 N, rudder 15 deg at 30 deg/s) run north at 1.5 m/s in a line abreast whose 15 m spacing",
        "breathes by 30 %, across a 0.2 m/s current towards the east, for 600 s. Each hull tracks the",
        "reference the outer loop drives (docs/vehicles.md). Flown as packaged (the current unknown to the",
        "trackers), with the current's feed-forward, and by fully actuated REMUS 100 hulls under the",
        "assumed limits 40 N, 40 N, 10 N m without feed-forward.",
        "'shape' is the largest distance from the fleet's own centre after the check's window start, over",
        "the formation's size; 'tracking' the largest distance of a hull from its reference.\n",
        "| variant | capability | shape / size | saturated samples | tracking, max / after 60 s (m) | held |",
        "|---|---|---|---|---|---|",
    ]
    for suffix, r in survey.items():
        cap = r.design.capability
        start = 0.0 if cap is None else cap.window_start
        verdict = formation_verdict(r.result, start)
        ds = r.result
        if "tracking_error" in ds:
            track = ds["tracking_error"].values
            late = ds["time"].values >= 60.0
            tracking = f"{track.max():.3g} / {track[late].max():.3g}"
        else:
            tracking = "-"
        cap_text = (
            "ok"
            if cap is not None and cap.ok
            else ("exceeds: " + ", ".join(d.name for d in cap.demands if not d.ok) if cap else "-")
        )
        lines.append(
            f"| {suffix} | {cap_text} | {shape_fraction(ds, start):.3g} | "
            f"{100 * r.metrics.get('saturation_fraction', 0.0):.1f}% | {tracking} | "
            f"{'yes' if verdict['held'] else 'no: ' + '; '.join(w.split(':')[0] for w in verdict['warnings'])} |"
        )
    lines += [
        "",
        "The torpedoes hold the formation with their limits on; without the current's feed-forward the",
        "hulls drift until the trackers' integral takes the current up, then track within centimetres.",
        "The fully actuated hulls, whose computed torque reads the cross current as sideslip, saturate.",
    ]
    return "\n".join(lines) + "\n"
