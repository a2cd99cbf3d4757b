"""Simulate a scenario end to end: design, run, assemble the result Dataset.

An infeasible or unstable design still simulates (users want to see it fail), with a loud
:class:`FailedConditionWarning` naming the failed condition; a run that diverges stops and
keeps what it had, flagged ``partial``, with a :class:`DivergenceWarning`.
"""

from __future__ import annotations

import warnings

import numpy as np
import xarray as xr

from shoal._version import __version__
from shoal.blas import one_blas_thread
from shoal.channels.ideal import Ideal
from shoal.errors import ScenarioError
from shoal.mission.design import design
from shoal.mission.design_result import Design
from shoal.mission.run_memory import check_run_memory
from shoal.scenario.load import Scenario
from shoal.sim import SimulationResult, run
from shoal.sim.integrators import integrator_named
from shoal.sim.remote import RemoteFleet
from shoal.sim.result import assemble
from shoal.sim.rk4 import ACCURACY_RADIUS, STABILITY_RADIUS
from shoal.vehicles import IDEAL_VEHICLE, Vehicle

#: Refuse a run whose output would pass this many bytes.
OUTPUT_LIMIT_BYTES = 2_000_000_000


class FailedConditionWarning(UserWarning):
    """The scenario fails a condition of Theorem 1 (or has no spanning tree)."""


class StepSizeWarning(UserWarning):
    """The step dt is coarse, or unstable, for the closed loop's fastest mode."""


class DivergenceWarning(UserWarning):
    """The simulated state diverged; the result is partial."""


def estimated_output_bytes(scenario: Scenario) -> int:
    """Bytes of the result arrays: 5 (time, agent, axis) variables plus small ones.

    Parameters
    ----------
    scenario : Scenario
        The scenario to be simulated.
    """
    sim = scenario.simulation
    n_out = int(np.floor(sim.duration / sim.output_dt + 1e-9)) + 1
    return 8 * n_out * (5 * scenario.n_agents * scenario.dimension + 2 * scenario.dimension + 3)


def check_output_size(scenario: Scenario) -> None:
    """Refuse, before any work, a run too large for its output or for the process.

    The output may not pass about 2 GB; output and channel history together must fit in
    the memory the process may use (:mod:`shoal.mission.run_memory`).

    Parameters
    ----------
    scenario : Scenario
        The scenario to be simulated.
    """
    size = estimated_output_bytes(scenario)
    if size > OUTPUT_LIMIT_BYTES:
        raise ScenarioError(
            "simulation.output_dt",
            f"the output would be about {size / 1e9:.1f} GB; increase output_dt "
            f"(decimate) or shorten duration",
        )
    check_run_memory(scenario, size)


def simulate(
    scenario: Scenario,
    integrator: str | None = None,
    certificate: Design | None = None,
    ideal_position: np.ndarray | None = None,
    remote: RemoteFleet | None = None,
) -> xr.Dataset:
    """Simulate the fleet of a scenario and return the result Dataset.

    Parameters
    ----------
    scenario : Scenario
    integrator : {"rk4", "adaptive"}, optional
        Overrides ``simulation.integrator`` of the scenario.
    certificate : Design, optional
        The scenario's design, when already computed (K2 is taken from it).
    ideal_position : array (time, agent, axis), optional
        The double-integrator fleet's positions for the same scenario and settings, when
        already simulated (3-DOF fleets are compared with it; otherwise it is run here).
    remote : RemoteFleet, optional
        The vehicles' controllers run elsewhere (``shoal sitl``): the engine integrates the
        hulls and takes their commands at each tick (:mod:`shoal.sim.remote`).

    Returns
    -------
    xarray.Dataset
        See :mod:`shoal.sim.result` for the contract.

    Raises
    ------
    ScenarioError
        When K2 cannot be designed (no spanning tree and none given), or the output would
        exceed about 2 GB.

    Warns
    -----
    FailedConditionWarning, StepSizeWarning, DivergenceWarning

    Examples
    --------
    >>> import shoal
    >>> ds = shoal.simulate(shoal.load_scenario("paper-sim1"))
    >>> bool(ds.formation_error[-1] < 1e-6)
    True
    """
    with one_blas_thread():
        check_output_size(scenario)
        cert = certificate or design(scenario)
        if cert.K2 is None:
            raise ScenarioError(
                "gains.K2", "cannot be designed without a spanning tree: give K2 to simulate anyway"
            )
        if not cert.ok:
            warnings.warn(
                f"{scenario.name}: the formation is not achievable: " + "; ".join(cert.failures),
                FailedConditionWarning,
                stacklevel=2,
            )
        rate = cert.fastest_rate
        if rate is not None and (integrator or scenario.simulation.integrator) == "rk4":
            step = integrator_named("rk4", scenario.simulation.dt).stability_warning(rate)
            if step is not None:
                warnings.warn(f"{scenario.name}: {step}", StepSizeWarning, stacklevel=2)
        result = _run(scenario, cert, integrator, scenario.vehicle, remote)
        if result.partial:
            numerical = ""
            rate, dt = cert.fastest_rate, scenario.simulation.dt
            if cert.ok and rate is not None and rate * dt > STABILITY_RADIUS:
                numerical = (
                    f"; the design is certified stable, so the divergence is numerical: rk4 "
                    f"at dt = {dt:g} s is unstable for the fastest closed-loop mode (|s| = "
                    f"{rate:.4g} 1/s), use dt below {ACCURACY_RADIUS / rate:.3g} s"
                )
            warnings.warn(
                f"{scenario.name}: {result.reason}; the result is partial{numerical}",
                DivergenceWarning,
                stacklevel=2,
            )
        ds = assemble(
            result,
            scenario.formation,
            cert.K1,
            cert.K2,
            cert.left_vector,
            scenario.initial_position,
            scenario.initial_velocity,
            attrs={
                "title": f"shoal simulation of {scenario.name}",
                "scenario_name": scenario.name,
                "scenario": scenario.source,
                "shoal_version": __version__,
                "K2_source": cert.K2_source,
                "vehicle": scenario.vehicle.describe(),
                "channel": scenario.channel.describe(),
            },
            topology=scenario.topology,
        )
        if cert.safety is not None:
            ds.attrs.update(_safety_attrs(cert, result))
        if not scenario.vehicle.ideal:
            limits = scenario.vehicle.limits
            if limits is not None:
                ds.attrs["vehicle_limits"] = np.asarray(limits, dtype=float)
            if ideal_position is None:
                ideal_position = _ideal_position(scenario, cert, integrator, ds["time"].values)
            n = ds.sizes["time"]
            ds["ideal_position"] = (
                ("time", "agent", "axis"),
                ideal_position[:n],
                {"units": "m", "long_name": "position of the ideal double-integrator fleet"},
            )
        return ds


def _ideal_position(
    scenario: Scenario, cert: Design, integrator: str | None, times: np.ndarray
) -> np.ndarray:
    """The ideal fleet's positions: the design's own run when it is this very run, else a run.

    The capability check already flew the ideal fleet with rk4 over ideal links; over an
    ideal channel, with rk4 and the same output times, that is the run needed here.
    """
    path = cert.ideal_path
    same = (
        path is not None
        and isinstance(scenario.channel, Ideal)
        and (integrator or scenario.simulation.integrator) == "rk4"
        and np.array_equal(path.time, times)
    )
    if same:
        return path.position
    return _run(scenario, cert, integrator, IDEAL_VEHICLE).position


def _run(
    scenario: Scenario,
    cert: Design,
    integrator: str | None,
    vehicle: Vehicle,
    remote: RemoteFleet | None = None,
) -> SimulationResult:
    """The engine on a scenario's values with the certificate's gains."""
    settings = scenario.simulation
    return run(
        scenario.fleet(cert.K1, cert.K2, vehicle),
        scenario.formation,
        duration=settings.duration,
        dt=settings.dt,
        output_dt=settings.output_dt,
        channel=scenario.channel,
        integrator=integrator or settings.integrator,
        safety=None if cert.safety is None else cert.safety.safety,
        events=scenario.events,
        controller_period=scenario.controller_period,
        remote=remote,
    )


def _safety_attrs(cert: Design, result: SimulationResult) -> dict[str, object]:
    """What the dataset records of the safety filter: its settings and its counts."""
    plan = cert.safety
    assert plan is not None and result.safety_counts is not None
    counts = np.asarray(result.safety_counts).reshape(-1, 3).sum(axis=0)
    return {
        "safety": plan.safety.describe(),
        "safety_distance": plan.requested,
        "safety_filter_distance": plan.safety.distance,
        "safety_speed_bound": plan.speed_bound,
        "safety_braking": plan.safety.braking,
        "safety_tracking_error": 0.5 * plan.margin,
        "safety_infeasible_steps": int(counts[0]),
        "safety_overflow_steps": int(counts[1]),
        "safety_uncovered_steps": int(counts[2]),
    }
