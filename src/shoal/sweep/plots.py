"""A sweep's figures: each metric's distribution, and each metric against each varied key.

Drawn from the rows of runs.csv (no xarray), as PNGs with fixed margins.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from shoal.output.io import atomic_write
from shoal.output.plots import OKABE_ITO
from shoal.sweep.runner import FINISHED
from shoal.text import for_figure

#: Axis labels with units of the metric columns of runs.csv.
METRIC_LABELS = {
    "final_error": "final formation error E (m and m/s)",
    "settling_time_1pct": "settling time, E below 1 % of E(0) (s)",
    "settling_time_1e-3": "settling time, E below 0.1 % of E(0) (s)",
    "min_distance": "closest approach between vehicles (m)",
    "peak_control": "peak control |u| (m/s^2)",
    "control_energy": "control energy, integral of |u|^2 (m^2/s^3)",
    "saturation_time": "time at an actuator limit, worst vehicle (s)",
    "safety_violations": "output times closer than the safety distance, once clear",
    "safety_active_fraction": "share of vehicle samples the safety filter changed",
    "safety_infeasible_steps": "steps with an infeasible safety QP",
    "safety_uncovered_steps": "steps with a pair of two infeasible vehicles",
}


#: Most values of a list-valued key named under its axis (each label costs ~5 ms to draw).
MAX_TICK_LABELS = 12


def metric_label(metric: str) -> str:
    """A metric's axis label with its unit (the column name for one not listed).

    Parameters
    ----------
    metric : str
        A column of runs.csv.
    """
    return METRIC_LABELS.get(metric, for_figure(metric))


def sweep_figures(
    rows: list[dict], keys: list[str], metrics: Iterable[str], folder: str | Path
) -> list[Path]:
    """Each metric's distribution, and each metric against each varied key, as PNGs.

    Runs that did not finish ("diverged", "failed", "invalid") have no metrics and are
    left out (an "uncertified" run finished and is drawn); list-valued keys (a K1 pair) are shown by their index among the distinct
    values.

    Parameters
    ----------
    rows : list of dict
        One row per run (runs.csv as dicts).
    keys : list of str
        The varied dotted keys.
    metrics : iterable of str
        The metric columns to draw.
    folder : str or pathlib.Path
        Where the PNGs go.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    ok = [r for r in rows if r.get("status") in FINISHED]
    written: list[Path] = []
    for metric in metrics:
        values = np.array([float(r.get(metric, np.nan)) for r in ok], dtype=float)
        finite = np.isfinite(values)
        if not finite.any():
            continue
        fig, ax = _sweep_axes()
        ax.hist(
            values[finite], bins=min(40, max(5, int(np.sqrt(finite.sum())))), color=OKABE_ITO[0]
        )
        ax.set_xlabel(metric_label(metric))
        ax.set_ylabel("runs")
        ax.set_title(f"{metric}: {finite.sum()} of {len(rows)} runs finished")
        written.append(_save_png(fig, folder / f"hist-{metric}.png"))
        for key in keys:
            xs, ticks = _key_values([r.get(key) for r in ok])
            fig, ax = _sweep_axes(bottom=0.15 if ticks is None else 0.22)
            ax.plot(xs[finite], values[finite], "o", ms=3, alpha=0.6, color=OKABE_ITO[2])
            ax.set_xlabel(for_figure(key))
            ax.set_ylabel(metric_label(metric))
            ax.set_title(f"{metric} against {for_figure(key)}", fontsize=9)
            if ticks is not None:  # at most MAX_TICK_LABELS values named, evenly spread
                every = -(-len(ticks) // MAX_TICK_LABELS)
                shown = range(0, len(ticks), every)
                labels = [for_figure(ticks[k]) for k in shown]
                ax.set_xticks(list(shown), labels, rotation=20, fontsize=7)
                if every > 1:
                    ax.set_xlabel(
                        f"{for_figure(key)} (index of {len(ticks)} values; every {every}th named)"
                    )
            safe = key.replace(".", "_")
            written.append(_save_png(fig, folder / f"{metric}-vs-{safe}.png"))
    return written


def _sweep_axes(bottom: float = 0.15) -> tuple[Figure, Axes]:
    """One axes with fixed margins, for the sweep figures.

    A sweep draws a dozen of these, and fixed margins take half the time of a constrained
    layout; the labels here are short.
    """
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    fig.subplots_adjust(left=0.14, right=0.97, bottom=bottom, top=0.91)
    return fig, ax


def _key_values(values: list) -> tuple[np.ndarray, list[str] | None]:
    """Numbers as they are; anything else as the index among its distinct values."""
    if all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
        return np.asarray(values, dtype=float), None
    labels = sorted({repr(v) for v in values})
    index = {label: k for k, label in enumerate(labels)}
    return np.array([index[repr(v)] for v in values], dtype=float), labels


def _save_png(fig: Figure, target: Path) -> Path:
    path = atomic_write(target, lambda tmp: fig.savefig(tmp, format="png", dpi=120))
    plt.close(fig)
    return path
