"""A sweep batch's centre, and the runs a sweep keeps as result files of their own."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from shoal._version import __version__
from shoal.certify.center import formation_center
from shoal.certify.event_centre import piecewise_centre
from shoal.limits import divergence_reason
from shoal.mission.design_result import Design
from shoal.output.io import write_netcdf
from shoal.scenario.load import Scenario
from shoal.sim import SimulationResult
from shoal.sim.result import assemble


def batch_centre(
    group: list[tuple[int, Scenario, Design]], result: SimulationResult
) -> tuple[np.ndarray, np.ndarray]:
    """The predicted centre of every run of a batch, (time, run, axis) position and velocity.

    The centre is linear in theta(0): one Lemma-5 call per formation, K1 and u1~; with
    fleet events, restarted at each from the states the batch reached there.

    Parameters
    ----------
    group : list of (run id, Scenario, Design)
        The batch's runs.
    result : SimulationResult
        Their batched run.
    """
    t = result.times
    runs = len(group)
    centre_x = np.empty((t.size, runs, result.position.shape[-1]))
    centre_v = np.empty_like(centre_x)
    by_centre: dict[Any, list[int]] = defaultdict(list)
    for b, (_, sc, cert) in enumerate(group):
        by_centre[(id(sc.formation), tuple(cert.K1), id(sc.topology))].append(b)
    for members in by_centre.values():
        _, sc, cert = group[members[0]]
        x0 = np.stack([group[b][1].initial_position for b in members])
        v0 = np.stack([group[b][1].initial_velocity for b in members])
        if result.events is None:
            cx, cv = formation_center(t, x0, v0, sc.formation, cert.K1, cert.left_vector)
        else:
            starts = [(0.0, x0, v0)] + [
                (te, p[members], v[members]) for te, p, v in result.event_states
            ]
            cx, cv = piecewise_centre(t, sc.formation, cert.K1, sc.topology, result.events, starts)
        centre_x[:, members], centre_v[:, members] = cx, cv
    return centre_x, centre_v


def member(result: SimulationResult, b: int, diverged: np.ndarray | None) -> SimulationResult:
    """Run b of a batched result as a result of its own (cut at its divergence).

    Parameters
    ----------
    result : SimulationResult
        The batch's.
    b : int
        The run's place in the batch.
    diverged : numpy.ndarray or None
        Per run, when it diverged (NaN: it did not).
    """
    n = result.times.size
    reason = result.reason
    if diverged is not None and np.isfinite(diverged[b]):
        n = int(np.searchsorted(result.times, diverged[b]))
        reason = divergence_reason(float(diverged[b]))
    extra = {
        name: (dims, values[:n, b], meta) for name, (dims, values, meta) in result.extra.items()
    }
    return SimulationResult(
        times=result.times[:n],
        position=result.position[:n, b],
        velocity=result.velocity[:n, b],
        control=result.control[:n, b],
        states=tuple(s[:n, b] for s in result.states),
        partial=result.partial or n < result.times.size,
        reason=reason if n < result.times.size or result.partial else "",
        integrator=result.integrator,
        dt=result.dt,
        output_dt=result.output_dt,
        duration=result.duration,
        extra=extra,
        edge_pairs=result.edge_pairs,
        events=result.events,
        event_states=tuple((te, p[b], v[b]) for te, p, v in result.event_states),
        edge_live=None if result.edge_live is None else result.edge_live[:n, b],
    )


def keep_run(
    folder: str, run_id: int, sc: Scenario, cert: Design, result: SimulationResult
) -> None:
    """Write one kept run's result file, ``run-NNNNNN.nc`` in ``folder``.

    Parameters
    ----------
    folder : str
        The sweep's folder of kept runs.
    run_id : int
    sc : Scenario
        The run's scenario.
    cert : Design
        Its design.
    result : SimulationResult
        Its run (:func:`member`).
    """
    ds = assemble(
        result,
        sc.formation,
        cert.K1,
        cert.K2,
        cert.left_vector,
        sc.initial_position,
        sc.initial_velocity,
        attrs={
            "title": f"shoal sweep run {run_id} of {sc.name}",
            "scenario_name": sc.name,
            "sweep_run": run_id,
            "shoal_version": __version__,
            "vehicle": sc.vehicle.kind,
        },
        topology=sc.topology,
    )
    write_netcdf(ds, Path(folder) / f"run-{run_id:06d}.nc")
