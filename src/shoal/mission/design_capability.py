"""The capability check of a design: the ideal fleet flown through the hulls' demands.

For a fleet of hulls :func:`shoal.mission.design.design` simulates the ideal double-integrator fleet
from the scenario's initial state (the engine: here, and for the safety filter's speeds in
:mod:`shoal.mission.design_safety`, a certificate runs it) and asks the hulls' models whether they can fly what it demands
(:mod:`shoal.vehicles.capability`), with the disturbance gains of the shape and the centre.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from shoal.certify.theory import center_matrix, center_modes
from shoal.scenario.load import Scenario
from shoal.sim.safety import Safety
from shoal.vehicles import IDEAL_VEHICLE
from shoal.vehicles.capability import HOLDS_FRACTION, IdealPath, peak_gain


def _ideal_path(
    scenario: Scenario,
    K1: np.ndarray,
    K2: np.ndarray | None,
    left: np.ndarray | None,
    stab: Any,
    safety: Safety | None = None,
) -> IdealPath | None:
    """The ideal fleet's path the capability check asks the hulls to fly (None: no check).

    The ideal fleet (double integrators over ideal links) is simulated with the design's
    gains, and with the safety filter when given (so that the hulls are asked its
    corrections too); its path comes with the current and the formation loop's
    peak-to-peak gain.
    """
    vehicle = scenario.vehicle
    if not vehicle.checks_capability or left is None or K2 is None:
        return None
    from shoal.sim.engine import run  # a certificate running the engine (and design_safety)

    sim = scenario.simulation
    step = max(sim.output_dt, sim.duration / 20_000)  # the run's own samples, 20,000 at most
    output = sim.dt * max(1, round(step / sim.dt))
    # the ideal fleet: double integrators over ideal links, by RK4 at the scenario's step
    ideal = run(
        scenario.fleet(K1, K2, IDEAL_VEHICLE),
        scenario.formation,
        duration=sim.duration,
        dt=sim.dt,
        output_dt=output,
        safety=safety,
        events=scenario.events,  # the fleet the run will be: its losses and cuts too
        controller_period=scenario.controller_period,
    )
    t = ideal.times
    f = scenario.formation.evaluate(t)
    offset = ideal.position - f.position
    disagreement = offset - np.einsum("j,tjk->tk", left, offset)[:, None, :]
    spread = np.linalg.norm(disagreement, axis=-1).max(axis=1)
    m = f.position
    size = float(np.linalg.norm(m - m.mean(axis=1, keepdims=True), axis=-1).max())
    settled = spread <= max(0.01 * float(spread[0]), 1e-3 * size, 1e-9)
    unsettled = np.flatnonzero(~settled)  # settled from the sample after the last of these
    start = float(t[min(unsettled[-1] + 1, t.size - 1)]) if unsettled.size else 0.0
    slowest = float(np.max(center_modes(K1).real))
    if slowest < -1e-12:
        start = max(start, min(4.0 / abs(slowest), float(t[-1])))
    vc, ac = vehicle.current_at(t, (t.size,))
    shape, centre = _drift_gains(scenario, K1, K2, stab, left)
    path = IdealPath(
        t,
        ideal.position,
        ideal.velocity,
        ideal.control,
        vc,
        ac,
        start,
        HOLDS_FRACTION * max(size, 1e-9),
        shape,
        centre,
        np.asarray(left, dtype=float),
    )
    return path


#: The formation loop's peak-to-peak gain is computed up to this many agents.
DRIFT_GAIN_MAX_AGENTS = 60


def _drift_gains(
    scenario: Scenario, K1: np.ndarray, K2: np.ndarray, stab: Any, left: np.ndarray
) -> tuple[float | None, float | None]:
    """Peak-to-peak gains of the formation loop: to the shape, and to the centre.

    From a per-vehicle acceleration disturbance to the shape error (the positions' part
    off the weighted centre), and from a common one to the centre
    (:func:`shoal.vehicles.capability.peak_gain`). Each is None when its modes do not
    decay, and the shape's when the fleet has more than DRIFT_GAIN_MAX_AGENTS vehicles.
    """
    n = scenario.n_agents
    centre_modes_ = center_modes(K1).real
    centre = None
    if centre_modes_.max() < -1e-9:
        centre = peak_gain(
            center_matrix(K1),
            np.array([[0.0], [1.0]]),
            np.array([[1.0, 0.0]]),
            12.0 / abs(centre_modes_.max()),
        )
    if stab is None or not stab.stable or n > DRIFT_GAIN_MAX_AGENTS or n < 2:
        return None, centre
    L = scenario.topology.laplacian().toarray()
    A = np.kron(np.eye(n), center_matrix(K1)) - np.kron(L, np.array([[0.0, 0.0], list(K2)]))
    slowest = float(np.max(stab.max_real_part)) if stab.max_real_part.size else -1.0
    B = np.zeros((2 * n, n))
    B[1::2, :] = np.eye(n)
    C = np.zeros((n, 2 * n))
    C[:, 0::2] = np.eye(n)
    projection = np.eye(n) - np.outer(np.ones(n), left)
    return peak_gain(A, B, projection @ C, 12.0 / max(abs(slowest), 1e-3)), centre
