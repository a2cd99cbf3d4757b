"""One chunk of a sweep: build each run's scenario, simulate them in batches, one row each.

:func:`run_chunk` is what a Dask task runs, and it is a plain function of plain values (the
base scenario's TOML data and the runs' values), so a chunk gives the same rows in any
process. Runs that share the topology's edges, the vehicle model (AUVs: whether they have
actuator limits), the simulation settings and the formation's switching times are
integrated together along the engine's batch axis, each with its own gains, edge weights,
formation, initial state and, for AUVs, hull, heading loop, limits and current. A run that
cannot be built, designed or integrated because of its own values becomes a row with its
status and failure, never an exception; a failure of the process itself is an exception, so
that the chunk is retried rather than recorded.
"""

from __future__ import annotations

import time
import warnings
from collections import defaultdict
from collections.abc import Hashable
from typing import Any

import numba
import numpy as np

from shoal import roles
from shoal.blas import one_blas_thread
from shoal.channels.base import Channel
from shoal.errors import ScenarioError
from shoal.formation.batch import as_formation
from shoal.limits import divergence_reason
from shoal.mission.design import design
from shoal.mission.design_result import Design
from shoal.output.batch_metrics import batch_metrics
from shoal.output.metrics import run_metrics, saturation_time
from shoal.output.safety_summary import violations_after_clear
from shoal.scenario.load import Scenario
from shoal.sim import SimulationResult, run
from shoal.sim.fleet import Fleet
from shoal.sim.result import formation_error
from shoal.sweep.kept_runs import batch_centre, keep_run, member
from shoal.sweep.run_scenarios import RunScenarios
from shoal.sweep.superpose import superposed, why_not_superposed
from shoal.vehicles.base import Vehicle

#: The metric columns of runs.csv, in order (see :func:`shoal.output.metrics.run_metrics`).
METRICS = (
    "final_error",
    "settling_time_1pct",
    "settling_time_1e-3",
    "min_distance",
    "peak_control",
    "control_energy",
    "saturation_time",
)

#: The safety columns of runs.csv, for sweeps whose base scenario has ``[safety]``.
SAFETY_METRICS = (
    "safety_violations",
    "safety_active_fraction",
    "safety_infeasible_steps",
    "safety_uncovered_steps",
)

#: What a run's own values can make fail (its row says so, the chunk goes on). Anything
#: else (the process ran out of memory, numba could not start, a bug) fails the chunk's
#: task, which Dask retries and the sweep never records as finished.
RUN_FAILURES = (ValueError, ArithmeticError)

#: Built scenario sections, kept per process across chunks (bounded).
_SECTIONS: dict[Any, Any] = {}
_SECTION_LIMIT = 512
#: Designs kept per process across chunks, with the objects their keys name by identity.
_DESIGNS: dict[Any, tuple[tuple[Any, ...], Design]] = {}
_DESIGN_LIMIT = 4096


#: Statuses of runs that reached their end (their metrics are numbers).
FINISHED = ("ok", "uncertified")


def run_chunk(
    base: dict[str, Any],
    runs: list[tuple[int, dict[str, Any]]],
    keep: str | None = None,
    threads: int | None = None,
) -> list[dict[str, Any]]:
    """Simulate the runs of one chunk and return one row per run, in run order.

    Parameters
    ----------
    base : dict
        The base scenario's parsed TOML.
    runs : list of (run id, values)
        Each run's dotted-key values.
    keep : str, optional
        A folder to write each run's NetCDF result into (``run-000042.nc``).
    threads : int, optional
        Threads the compiled loops may use here (at most numba's pool); all by default.

    Returns
    -------
    list of dict
        ``run``, ``status`` ("ok", "uncertified", "diverged", "invalid", "failed"),
        ``failure``,
        ``conditions_met`` (Theorems 1-2 hold), ``k21``, ``k22`` and the metrics.
    """
    with one_blas_thread():
        if threads is not None:
            numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
        if len(_SECTIONS) > _SECTION_LIMIT:
            _SECTIONS.clear()
        if len(_DESIGNS) > _DESIGN_LIMIT:
            _DESIGNS.clear()
        rows: dict[int, dict[str, Any]] = {}
        ready: list[tuple[int, Scenario, Design]] = []
        scenarios = RunScenarios(base, _SECTIONS)
        for run_id, values in runs:
            try:
                sc = scenarios.build(values)
                cert = _design(sc, _DESIGNS)
            except ScenarioError as exc:
                rows[run_id] = _row(run_id, "invalid", str(exc))
                continue
            except RUN_FAILURES as exc:  # one run's failure is its own row, never its chunk's
                rows[run_id] = _row(run_id, "failed", f"{type(exc).__name__}: {exc}")
                continue
            if cert.K2 is None:
                rows[run_id] = _row(run_id, "failed", "; ".join(cert.failures) or "no K2")
                continue
            ready.append((run_id, sc, cert))
        for group in _batches(ready):
            for run_id, row in _simulate_group(group, keep):
                rows[run_id] = row
        return [rows[run_id] for run_id, _ in runs]


def timed_chunk(
    base: dict[str, Any],
    runs: list[tuple[int, dict[str, Any]]],
    keep: str | None = None,
    threads: int | None = None,
) -> tuple[list[dict[str, Any]], float]:
    """:func:`run_chunk`'s rows and the seconds it took (what sizes a sweep's later chunks).

    Parameters
    ----------
    base, runs, keep, threads
        As :func:`run_chunk`.
    """
    started = time.perf_counter()
    rows = run_chunk(base, runs, keep, threads)
    return rows, time.perf_counter() - started


def _design(sc: Scenario, designs: dict[Any, tuple[tuple[Any, ...], Design]]) -> Design:
    """design() of the scenario, shared by runs that differ only in their initial states.

    Not with a ``[safety]`` table without a ``sensing_range``: the default is judged from
    the fleet's speeds from the start (0.02 s a design at paper-sim2).

    Parameters
    ----------
    sc : Scenario
        The run's scenario.
    designs : dict
        The designs so far, by what they depend on, each with the objects its key names by
        identity (held, so that no other object takes their ids while it is kept).
    """
    gains = sc.gains
    key = (
        id(sc.topology),
        id(sc.formation),
        id(sc.vehicle),
        _channel_key(sc.channel),  # the certificate covers the channel too
        tuple(gains.K1),
        None if gains.K2 is None else tuple(gains.K2),
        sc.simulation,
        None if sc.safety is None else sc.safety.model_dump_json(),  # the design's safety block
        sc.events,  # the design judges each event
        sc.switching,
        sc.controller_period,
        # a filter's default sensing range is judged from the fleet's speeds from the
        # start: without a given range, a [safety] run's design is its own
        (sc.initial_position.tobytes(), sc.initial_velocity.tobytes())
        if sc.safety is not None and sc.safety.sensing_range is None
        else None,
    )
    held = (sc.topology, sc.formation, sc.vehicle)
    kept = designs.get(key)
    if kept is not None and all(a is b for a, b in zip(kept[0], held, strict=True)):
        return kept[1]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        # the capability check depends on the initial state, which the key leaves out,
        # and runs.csv reports neither it, nor the single losses (the events it judges),
        # nor the delay margin of ideal links
        made = design(sc, capability=False, resilience=False, margins=False)
    designs[key] = (held, made)
    return made


def _batches(ready: list[tuple[int, Scenario, Design]]) -> list[list[tuple[int, Scenario, Design]]]:
    """Group runs that can share one batched integration (same grid, edges and vehicle)."""
    groups: dict[Any, list[tuple[int, Scenario, Design]]] = defaultdict(list)
    for item in ready:
        _, sc, _ = item
        receivers, senders, _ = sc.topology.edges
        settings = sc.simulation
        switching = sc.formation.breakpoints(0.0, settings.duration)
        key = (
            sc.n_agents,
            sc.dimension,
            receivers.tobytes(),
            senders.tobytes(),
            _vehicle_kind(sc.vehicle),
            _channel_key(sc.channel),
            settings,
            np.round(switching, 9).tobytes(),
            None if item[2].safety is None else item[2].safety.safety,  # one filter a batch
            sc.events,  # one graph schedule a batch
            sc.controller_period,
        )
        groups[key].append(item)
    return list(groups.values())


def _vehicle_kind(vehicle: Vehicle) -> Hashable:
    """What runs must share to be batched together: the model's own ``batch_key``.

    AUVs batch with AUVs that alike have limits or not (each run keeps its own hull, loop
    and current); a model that declares no key batches only with itself.
    """
    return vehicle.batch_key()


def _channel_key(channel: Channel) -> Hashable:
    """Runs of one batch share their channel: equal values (frozen dataclasses) batch."""
    try:
        hash(channel)
    except TypeError:
        return id(channel)
    return channel


def _simulate_group(
    group: list[tuple[int, Scenario, Design]], keep: str | None
) -> list[tuple[int, dict[str, Any]]]:
    """Integrate one group as a batch; an adaptive-path batch that diverges is split up.

    Runs of a linear fleet that differ only in their initial states are superposed from
    the engine's basis runs instead (:mod:`shoal.sweep.superpose`), unless they are kept.
    """
    if keep is None and why_not_superposed(group) is None:
        result = superposed(group)
        if not result.partial:  # an unstable fleet's basis diverged: the engine says how
            return _rows(group, result, None, "superposition")
    first = group[0][1]
    settings = first.simulation
    topologies = {id(sc.topology) for _, sc, _ in group}
    weights = None
    if len(topologies) > 1:
        weights = np.stack([sc.topology.edges[2] for _, sc, _ in group])
    try:
        fleet = Fleet(
            first.topology,
            np.stack([cert.K1 for _, _, cert in group]),
            np.stack([cert.K2 for _, _, cert in group]),
            np.stack([sc.initial_position for _, sc, _ in group]),
            np.stack([sc.initial_velocity for _, sc, _ in group]),
            vehicle=[sc.vehicle for _, sc, _ in group],
            weights=weights,
        )
        plan = group[0][2].safety
        result = run(
            fleet,
            as_formation([sc.formation for _, sc, _ in group]),
            duration=settings.duration,
            dt=settings.dt,
            output_dt=settings.output_dt,
            channel=first.channel,
            integrator=settings.integrator,
            safety=None if plan is None else plan.safety,
            events=first.events,
            controller_period=first.controller_period,
        )
        if result.partial and result.diverged_time is None and len(group) > 1:
            # the adaptive path stops the whole batch at the first divergence: run each alone
            return [item for one in group for item in _simulate_group([one], keep)]
        return _rows(group, result, keep)
    except RUN_FAILURES as exc:  # one run's failure must not fail the others of its batch
        if len(group) > 1:
            return [item for one in group for item in _simulate_group([one], keep)]
        reason = f"integration failed: {type(exc).__name__}: {exc}"
        return [(group[0][0], _row(group[0][0], "failed", reason))]


def _rows(
    group: list[tuple[int, Scenario, Design]],
    result: SimulationResult,
    keep: str | None,
    route: str = "engine",
) -> list[tuple[int, dict[str, Any]]]:
    metrics = _metrics(group, result)
    out = []
    diverged = result.diverged_time
    for b, (run_id, sc, cert) in enumerate(group):
        status, failure = "ok", ""
        if diverged is not None and np.isfinite(diverged[b]):
            status = "diverged"
            failure = divergence_reason(float(diverged[b]))
        elif result.partial:
            status, failure = "diverged", result.reason
        elif not cert.ok:
            # finished, but the design does not achieve the formation (past a delay margin,
            # unstable, infeasible): its error may grow, and ok would say it holds
            status, failure = "uncertified", "; ".join(cert.failures)
        row = _row(run_id, status, failure, cert)
        row["route"] = route
        for name, values in metrics.items():
            row[name] = float(values[b]) if status in FINISHED else float("nan")
        if cert.safety is not None:
            row.update(_safety_columns(result, b, cert, status in FINISHED))
        if status not in FINISHED:
            row["peak_control"] = float(np.nanmax(np.linalg.norm(result.control[:, b], axis=-1)))
        out.append((run_id, row))
        if keep is not None:
            keep_run(keep, run_id, sc, cert, member(result, b, diverged))
    return out


def _metrics(
    group: list[tuple[int, Scenario, Design]], result: SimulationResult
) -> dict[str, np.ndarray]:
    """Every run's metrics: in one compiled pass when every run finished whole, else numpy."""
    t = result.times
    centre_x, centre_v = batch_centre(group, result)
    forms = as_formation([sc.formation for _, sc, _ in group])
    f = forms.evaluate(t)
    fx = f.position if f.position.ndim == 4 else f.position[:, None]
    fv = f.velocity if f.velocity.ndim == 4 else f.velocity[:, None]
    saturated = None
    limits = group[0][1].vehicle.limits
    saturation = roles.in_outputs(result.extra, roles.SATURATION)
    if saturation is not None and limits is not None:
        saturated = result.extra[saturation][1].astype(bool)
    diverged = result.diverged_time
    whole = not result.partial and (diverged is None or not np.isfinite(diverged).any())
    if whole and result.events is None:
        metrics = batch_metrics(
            t, result.position, result.velocity, result.control, (fx, fv), (centre_x, centre_v)
        )
        metrics.pop("error")
        if saturated is not None:
            metrics["saturation_time"] = saturation_time(t, saturated, result.output_dt)
        return metrics
    ex = result.position - fx - centre_x[:, :, None, :]
    ev = result.velocity - fv - centre_v[:, :, None, :]
    if result.events is not None:  # the vehicles lost count no more (their samples are NaN)
        gone = result.events.lost_at(t, ex.shape[-2])[:, None, :, None]
        ex, ev = np.where(gone, 0.0, ex), np.where(gone, 0.0, ev)
    error = formation_error(ex, ev)
    return run_metrics(t, error, result.position, result.control, saturated, result.output_dt)


def _safety_columns(
    result: SimulationResult, b: int, cert: Design, finished: bool
) -> dict[str, float]:
    """Run b's safety columns: violations after it was clear, the filter's activity."""
    if not finished or result.safety_counts is None:
        return dict.fromkeys(SAFETY_METRICS, float("nan"))
    plan = cert.safety
    assert plan is not None
    _, violations, _, _ = violations_after_clear(
        result.position[:, b], result.velocity[:, b], plan.requested, plan.safety.braking
    )
    return {
        "safety_violations": float(violations),
        "safety_active_fraction": float(result.extra["safety_active"][1][:, b].mean()),
        "safety_infeasible_steps": float(result.safety_counts[b, 0]),
        "safety_uncovered_steps": float(result.safety_counts[b, 2]),
    }


def _row(run_id: int, status: str, failure: str, cert: Design | None = None) -> dict[str, Any]:
    row: dict[str, Any] = {"run": run_id, "status": status, "failure": failure}
    row["conditions_met"] = None if cert is None else bool(cert.ok)
    k2 = None if cert is None else cert.K2
    row["k21"] = float("nan") if k2 is None else float(k2[0])
    row["k22"] = float("nan") if k2 is None else float(k2[1])
    for name in METRICS:
        row.setdefault(name, float("nan"))
    return row
