"""Sweeps of initial states over a linear fleet: every run from one small basis, exactly.

When the runs of a batch differ only in their initial states and the closed loop is linear
(double integrators; ideal, delay or TDMA links without losses, a range limit or
quantisation; no safety filter, no fleet events; fixed-step rk4), the engine's map from the
initial state theta(0) to everything it records is affine, and so is RK4's discrete map:

    x(t; theta0) = x(t; 0) + sum_k theta0_k (x(t; e_k) - x(t; 0))

for the positions, the velocities and the commands at every output time, where e_k is the
k-th unit initial state (k over agent, axis, position and velocity: 2 N n of them). The
engine integrates the 2 N n + 1 basis runs once, as one batch, and every run is a matrix
product: the forced response plus the free one. A batch with fewer runs than the basis, or
with anything nonlinear, takes the engine (:func:`why_not_superposed` says why).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from shoal.channels.delay import Delay
from shoal.channels.ideal import Ideal
from shoal.channels.packet_loss import LossKind
from shoal.channels.tdma import Tdma
from shoal.formation.batch import as_formation
from shoal.mission.design_result import Design
from shoal.scenario.load import Scenario
from shoal.sim import SimulationResult, run
from shoal.sim.fleet import Fleet

#: A group of the runner: (run id, scenario, design) per run.
Group = list[tuple[int, Scenario, Design]]


def why_not_superposed(group: Group) -> str | None:
    """Why the runs cannot be superposed (None: they can).

    Parameters
    ----------
    group : list of (int, Scenario, Design)
        Runs the runner would integrate as one batch.
    """
    first, cert = group[0][1], group[0][2]
    basis = 2 * first.n_agents * first.dimension + 1
    reasons = {
        "fewer runs than the basis": len(group) <= basis,
        "hulls (a nonlinear vehicle)": not first.vehicle.ideal,
        "an adaptive integrator": first.simulation.integrator != "rk4",
        "a channel that is not linear": not _linear_channel(first.channel),
        "a safety filter": cert.safety is not None,
        "fleet events": bool(first.events.events) or first.switching is not None,
        "runs that differ in more than their initial states": not _only_initial_states(group),
    }
    for reason, holds in reasons.items():
        if holds:
            return reason
    return None


def _linear_channel(channel: Any) -> bool:
    if isinstance(channel, Ideal | Delay):
        return True
    return (
        isinstance(channel, Tdma)
        and channel.loss.kind == LossKind.NONE
        and channel.loss.range_model is None
        and channel.quantizer is None
    )


def _only_initial_states(group: Group) -> bool:
    """Whether the runs share gains, graph, weights, formation and vehicle."""
    first, cert = group[0][1], group[0][2]
    for _, sc, other in group[1:]:
        same = (
            sc.topology is first.topology
            and sc.formation is first.formation
            and sc.vehicle is first.vehicle
            and np.array_equal(other.K1, cert.K1)
            and other.K2 is not None
            and cert.K2 is not None
            and np.array_equal(other.K2, cert.K2)
        )
        if not same:
            return False
    return True


def superposed(group: Group) -> SimulationResult:
    """Every run of ``group`` from the engine's basis runs (module docstring).

    Parameters
    ----------
    group : list of (int, Scenario, Design)
        Runs :func:`why_not_superposed` accepts.

    Returns
    -------
    SimulationResult
        As the engine's batch of the group would be (positions, velocities and commands per
        run; the vehicle states are the positions and velocities).
    """
    first = group[0][1]
    size = 2 * first.n_agents * first.dimension
    basis = _basis(first, group[0][2])
    theta0 = np.stack(
        [np.stack([sc.initial_position, sc.initial_velocity]).reshape(size) for _, sc, _ in group]
    )

    def compose(values: np.ndarray) -> np.ndarray:
        # (T, K + 1, N, n): the forced response, then one matrix product over every output
        # time at once (the free responses laid out (K, T N n): one GEMM, not T small ones)
        times, shape = values.shape[0], values.shape[2:]
        free = (values[:, 1:] - values[:, :1]).reshape(times, size, -1)
        flat = np.ascontiguousarray(free.transpose(1, 0, 2)).reshape(size, -1)
        runs = (theta0 @ flat).reshape(len(group), times, *shape)
        runs += values[None, :, 0]
        return runs.transpose(1, 0, 2, 3)  # (T, K, N, n), laid out run by run

    position, velocity = compose(basis.position), compose(basis.velocity)
    return dataclasses.replace(
        basis,
        position=position,
        velocity=velocity,
        control=compose(basis.control),
        states=(position, velocity),
        extra={},
        diverged_time=np.full(len(group), np.nan),
    )


#: The basis runs kept per process (a sweep's chunks of one base share theirs), and the most
#: bytes they may hold.
_BASES: dict[Any, tuple[Any, Any, SimulationResult]] = {}
BASIS_CACHE_BYTES = 500_000_000


def _basis(first: Scenario, cert: Design) -> SimulationResult:
    """The engine's 2 N n + 1 basis runs: run 0 from rest at the origin, run k + 1 from e_k."""
    assert cert.K2 is not None
    settings = first.simulation
    key = (
        id(first.topology),
        id(first.formation),
        tuple(cert.K1),
        tuple(cert.K2),
        first.channel,
        settings,
        first.controller_period,
    )
    if key in _BASES:  # the entry holds the topology and formation: their ids stay theirs
        return _BASES[key][2]
    n, axes = first.n_agents, first.dimension
    size = 2 * n * axes
    unit = np.eye(size + 1, size, k=-1).reshape(size + 1, 2, n, axes)
    basis = run(
        Fleet(first.topology, cert.K1, cert.K2, unit[:, 0], unit[:, 1], vehicle=first.vehicle),
        as_formation(first.formation),
        duration=settings.duration,
        dt=settings.dt,
        output_dt=settings.output_dt,
        channel=first.channel,
        integrator="rk4",
        controller_period=first.controller_period,
    )
    held = sum(entry[2].position.nbytes * 3 for entry in _BASES.values())
    if held + 3 * basis.position.nbytes > BASIS_CACHE_BYTES:
        _BASES.clear()
    _BASES[key] = (first.topology, first.formation, basis)
    return basis
