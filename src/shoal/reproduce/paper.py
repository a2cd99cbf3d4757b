"""Reproduce the paper: the corrected and as-printed Simulations 1-3 and a report.

``reproduce_paper(folder)`` designs and simulates the six packaged paper scenarios, draws
their figures, and writes ``REPORT.md``: each claim of the paper beside the reproduced
number, each correction with its reason (docs/theory.md §6-7), and the failure evidence of the
as-printed variants. Every reproduced number is computed here from a design or a run;
only the paper's own quoted values (the claims being checked) are written in as text.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import xarray as xr

from shoal.certify.gain_search import GainSearch, search_scenario_gains
from shoal.mission.design import design
from shoal.mission.simulation import simulate
from shoal.output.figure_files import save_figures
from shoal.output.io import atomic_write, write_netcdf
from shoal.output.metrics import summary
from shoal.output.result_files import write_json
from shoal.reproduce.report import paper_report, remus_report, survey_report
from shoal.reproduce.reproduction import Reproduction
from shoal.reproduce.sea import sea_report, sea_variants
from shoal.scenario.load import build_scenario, load_scenario, packaged_text, read_toml
from shoal.sweep.spec import apply_values

PAPER_SCENARIOS = (
    "paper-sim1",
    "paper-sim2",
    "paper-sim3",
    "paper-sim1-as-printed",
    "paper-sim2-as-printed",
    "paper-sim3-as-printed",
)


def run_paper_scenario(name: str, folder: Path) -> Reproduction:
    """Design, simulate (rk4) and draw one scenario into ``folder/name``.

    Parameters
    ----------
    name : str
        A packaged scenario, such as ``paper-sim1``.
    folder : pathlib.Path
        The reproduction's folder.
    """
    scenario = load_scenario(name)
    cert = design(scenario)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ds = simulate(scenario, certificate=cert)
    out = folder / name
    write_netcdf(ds, out / "result.nc")
    metrics = summary(ds)
    write_json({"design": cert.to_dict(), "metrics": metrics}, out / "summary.json")
    save_figures(ds, out / "figures")
    return Reproduction(name, cert, ds, metrics, [str(w.message) for w in caught])


#: The REMUS 100 variants of the corrected simulations: name suffix and the values set on
#: the base scenario (dotted keys, applied as a sweep applies its values).
_REMUS: dict[str, Any] = {"vehicle.model": "auv3dof", "vehicle.parameters": "remus100"}
_CURRENT: dict[str, Any] = {"environment.current": {"speed": 0.3, "direction": 45.0}}
REMUS_VARIANTS: tuple[tuple[str, dict[str, Any]], ...] = (
    ("nominal", _REMUS),
    ("current-ff", {**_REMUS, **_CURRENT, "environment.current_feedforward": True}),
    ("current", {**_REMUS, **_CURRENT}),
    ("limits", {**_REMUS, "vehicle.limits": {"surge": 40.0, "sway": 40.0, "yaw": 10.0}}),
    ("torpedo", {"vehicle.model": "torpedo", "vehicle.parameters": "remus100"}),
)
#: The real mission flown beside the paper: torpedoes as packaged, and the same formation
#: flown by fully actuated REMUS 100 hulls under the assumed limits (which do not know the
#: current: the capability check refuses them).
SURVEY = "survey-remus100"
SURVEY_VARIANTS: tuple[tuple[str, dict[str, Any]], ...] = (
    ("torpedo", {}),
    ("torpedo-feedforward", {"environment.current_feedforward": True}),
    (
        "full-actuation-limits",
        {
            "vehicle": {
                "model": "auv3dof",
                "parameters": "remus100",
                "limits": {"surge": 40.0, "sway": 40.0, "yaw": 10.0},
            },
        },
    ),
)


def run_remus_variant(
    base: str, suffix: str, values: dict[str, Any], folder: Path, ideal: xr.Dataset | None = None
) -> Reproduction:
    """A corrected paper scenario flown by REMUS 100 vehicles (one variant), into ``folder``.

    Parameters
    ----------
    base : str
        The packaged scenario flown.
    suffix : str
        Appended to its name for the variant's folder.
    values : dict
        Dotted keys set on the base (as a sweep sets them).
    folder : pathlib.Path
        The reproduction's folder.
    ideal : xarray.Dataset, optional
        The ideal fleet's result, for the error against it.
    """
    family = "mission" if base == SURVEY else "remus100"
    return run_variant(base, family, suffix, values, folder, ideal)


def run_variant(
    base: str,
    family: str,
    suffix: str,
    values: dict[str, Any],
    folder: Path,
    ideal: xr.Dataset | None = None,
) -> Reproduction:
    """A packaged scenario with some values set, designed and simulated into ``folder/family``.

    ``values`` are set on the base scenario with the sweep's
    :func:`~shoal.sweep.spec.apply_values`; the Dataset's ``scenario`` attribute is the
    base's text with those values listed above it. ``ideal`` is the double-integrator run
    of ``base`` when already made (it is reused by vehicle variants).

    Parameters
    ----------
    base : str
        The packaged scenario flown.
    family : str
        The subfolder and the name's middle part (``remus100``, ``at-sea``).
    suffix : str
        Appended to the name for the variant's folder.
    values : dict
        Dotted keys set on the base (as a sweep sets them).
    folder : pathlib.Path
        The reproduction's folder.
    ideal : xarray.Dataset, optional
        The ideal fleet's result, for the error against it.
    """
    name = f"{base}-{family}-{suffix}"
    text = packaged_text(base)
    data = apply_values(read_toml(text, base), {**values, "name": name})
    applied = "".join(f"# {key} = {value!r}\n" for key, value in values.items())
    source = f"# {name}: the packaged {base} with these values set\n{applied}\n{text}"
    scenario = build_scenario(data, source=source)
    cert = design(scenario)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ds = simulate(
            scenario,
            certificate=cert,
            ideal_position=None if ideal is None else ideal["position"].values,
        )
    out = folder / family / name
    write_netcdf(ds, out / "result.nc")
    metrics = summary(ds)
    write_json({"design": cert.to_dict(), "metrics": metrics}, out / "summary.json")
    save_figures(ds, out / "figures")
    return Reproduction(name, cert, ds, metrics, [str(w.message) for w in caught])


def run_sea_variant(
    base: str, suffix: str, values: dict[str, Any], folder: Path
) -> tuple[Reproduction, GainSearch | None, Reproduction | None]:
    """A corrected simulation over a modem; over the slow one also the gains found for it.

    Parameters
    ----------
    base : str
        The corrected paper scenario.
    suffix : str
        ``MODEM-INFORMATION`` (:data:`shoal.reproduce.sea.MODEMS`).
    values : dict
        The channel table, as dotted keys.
    folder : pathlib.Path
        The reproduction's folder.

    Returns
    -------
    tuple
        The run, the gain search (None for the fast modem) and the run with its gains
        (None when none was found).
    """
    run = run_variant(base, "at-sea", suffix, values, folder)
    if not suffix.startswith("slow"):
        return run, None, None
    scenario = build_scenario(
        apply_values(read_toml(packaged_text(base), base), values), source=packaged_text(base)
    )
    search = search_scenario_gains(scenario, run.design)
    flown = None
    if search is not None and search.K2 is not None:
        gains = {**values, "gains.K2": [float(k) for k in search.K2]}
        flown = run_variant(base, "at-sea", f"{suffix}-found-gains", gains, folder)
    return run, search, flown


@contextmanager
def _single_threaded_blas() -> Iterator[None]:
    """Give spawned workers (which inherit the environment) one BLAS thread each.

    Two workers on two cores otherwise oversubscribe them with BLAS threads on tiny
    matrix products (measured: 68.9 s -> 45.9 s for the whole report).
    """
    names = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
    saved = {name: os.environ.get(name) for name in names}
    os.environ.update({name: "1" for name in names})
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def _ideal(runs: dict[str, Reproduction], base: str) -> xr.Dataset | None:
    """The ideal fleet's run of ``base`` when the paper runs made it."""
    return runs[base].result if base in runs else None


def reproduce_paper(
    folder: str | Path,
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Path:
    """Run the six paper scenarios into ``folder`` and write ``folder/REPORT.md``.

    The six paper runs, the twelve REMUS 100 variants (which reuse the paper runs' ideal
    fleets) and the twelve runs at sea (:mod:`shoal.reproduce.sea`, with a gain search over
    the slow modem) are independent jobs: they run in ``workers`` processes (one per core by
    default).

    Parameters
    ----------
    folder : path
        Output folder (created; the caller checks it may be written).
    workers : int, optional
        Worker processes (1 runs every job here, in order).
    progress : callable(done, total), optional
        Called as runs finish.

    Returns
    -------
    Path
        The report.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    jobs = [(b, s, a) for b in PAPER_SCENARIOS[:3] for s, a in REMUS_VARIANTS]
    jobs += [(SURVEY, s, a) for s, a in SURVEY_VARIANTS]
    sea = sea_variants()
    workers = workers or min(len(jobs), os.cpu_count() or 1)
    total = len(PAPER_SCENARIOS) + len(jobs) + len(sea)
    count = iter(range(1, total + 1))

    def tick(value: Any) -> Any:
        if progress is not None:
            progress(next(count), total)
        return value

    if workers <= 1:
        runs = {name: tick(run_paper_scenario(name, folder)) for name in PAPER_SCENARIOS}
        done = [tick(run_remus_variant(b, s, a, folder, _ideal(runs, b))) for b, s, a in jobs]
        at_sea = [tick(run_sea_variant(b, s, a, folder)) for b, s, a in sea]
    else:
        context = multiprocessing.get_context("spawn")
        # workers stopped by terminate() leave their queue semaphores registered: the
        # resource tracker (started with this interpreter's -W options) would print a
        # "leaked semaphore" warning after an interrupted run
        quiet = "ignore::UserWarning:multiprocessing.resource_tracker"
        if quiet not in sys.warnoptions:
            sys.warnoptions.append(quiet)
        with _single_threaded_blas():
            pool = context.Pool(processes=workers)
            try:
                # the slow modem's runs carry a gain search: start them first
                sea_jobs = sorted(sea, key=lambda job: not job[1].startswith("slow"))
                sea_results = [
                    pool.apply_async(run_sea_variant, (b, s, a, folder)) for b, s, a in sea_jobs
                ]
                paper = [
                    pool.apply_async(run_paper_scenario, (name, folder)) for name in PAPER_SCENARIOS
                ]
                runs = {name: tick(r.get()) for name, r in zip(PAPER_SCENARIOS, paper, strict=True)}
                variants = [
                    pool.apply_async(run_remus_variant, (b, s, a, folder, _ideal(runs, b)))
                    for b, s, a in jobs
                ]
                done = [tick(r.get()) for r in variants]
                by_job = {
                    (b, s): tick(r.get())
                    for (b, s, _), r in zip(sea_jobs, sea_results, strict=True)
                }
            except BaseException:
                # Ctrl-C or SIGTERM (or a failed job): stop the workers now; waiting for
                # the running jobs, as the executor's shutdown did, took 18-31 s
                pool.terminate()
                pool.join()
                raise
            pool.close()
            pool.join()
            at_sea = [by_job[(b, s)] for b, s, _ in sea]
    remus = {(b, s): r for (b, s, _), r in zip(jobs, done, strict=True) if b != SURVEY}
    survey = {s: r for (b, s, _), r in zip(jobs, done, strict=True) if b == SURVEY}
    sea_runs = {(b, s): r[0] for (b, s, _), r in zip(sea, at_sea, strict=True)}
    found = {
        (b, s): (r[1], r[2])
        for (b, s, _), r in zip(sea, at_sea, strict=True)
        if s.startswith("slow")
    }
    text = (
        paper_report(runs)
        + remus_report(remus)
        + survey_report(survey)
        + sea_report(sea_runs, runs, found)
    )
    target = folder / "REPORT.md"
    atomic_write(target, lambda tmp: tmp.write_text(text, encoding="utf-8"))
    return target
