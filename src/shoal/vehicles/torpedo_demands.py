"""What a formation demands of a torpedo, along its references' path through the water.

Along w = v - V_c at speed |w| turning at chi_w': the sideslip v_r and rudder angle that
balance the sway and yaw equations, the thrust that balances surge, the rudder's rate (the
tracker's asked turn rate, before its clip, against the turn-rate limit), and the speed
against the rudder's minimum. The windows, the verdict and the shared motion helpers are
:mod:`shoal.vehicles.capability`.
"""

from __future__ import annotations

import numpy as np

from shoal.vehicles.capability import (
    Capability,
    IdealPath,
    _demand,
    _forces,
    _hold_last,
    _rated,
    _separation,
    course_rates,
    heading_response,
)
from shoal.vehicles.hulls import Hull


def torpedo_demands(
    path: IdealPath,
    hull: Hull,
    rudder_force: float,
    rudder_moment: float,
    thrust_max: float,
    rudder_max: float,
    rudder_rate: float,
    min_speed: float,
    max_turn_rate: float,
    length: float,
    loop: tuple[float, float] = (1.0, 0.5),
) -> Capability:
    """The check of a torpedo tracking the ideal path (module docstring).

    Parameters
    ----------
    path : IdealPath
        The references' path and the current.
    hull : Hull
        The hull (the plant is taken equal to the model).
    rudder_force, rudder_moment : float
        Y_d and N_d.
    thrust_max, rudder_max, rudder_rate : float
        Thrust (N), rudder angle (rad) and rudder rate (rad/s) limits.
    min_speed : float
        The slowest speed through the water at which the rudder steers (m/s).
    max_turn_rate : float
        The tracker's turn-rate limit (rad/s).
    length : float
        Hull length (m).
    loop : tuple of two floats
        The tracker's yaw-rate and heading gains k_r, k_psi (1/s).
    """
    water = path.velocity - path.current_velocity[:, None, :]
    water_accel = path.acceleration - path.current_acceleration[:, None, :]
    speed, along, turn, _ = course_rates(path.time, water, water_accel)
    # below the rudder's minimum speed its angle means nothing: that demand speaks there
    u = np.maximum(speed, min_speed)
    m11, _, m33, m23 = np.add(hull.rigid_mass, hull.added_mass)
    chi = _hold_last(np.where(speed > 0.1, np.arctan2(water[..., 1], water[..., 0]), np.nan))
    _, r, rdot, asked = heading_response(
        path.time, chi, np.where(speed > 0.1, turn, 0.0), loop[0], loop[1], max_turn_rate
    )

    def mismatch(v: np.ndarray) -> np.ndarray:
        f = _forces(hull, u, v, r)
        sway = m23 * rdot + f[..., 1]
        yaw = m33 * rdot + f[..., 2]
        return rudder_moment * sway - rudder_force * yaw

    # the sideslip that lets one rudder angle balance sway and yaw: a scalar root per
    # sample, by the secant method from a straight run
    v0, v1 = np.zeros_like(u), np.full_like(u, 0.01)
    f0, f1 = mismatch(v0), mismatch(v1)
    for _ in range(30):
        step = np.where(np.abs(f1 - f0) > 1e-14, f1 * (v1 - v0) / (f1 - f0 + 1e-300), 0.0)
        v0, f0 = v1, f1
        v1 = np.clip(v1 - step, -u, u)
        f1 = mismatch(v1)
    forces = _forces(hull, u, v1, r)
    rudder = (m23 * rdot + forces[..., 1]) / (rudder_force * u * u)
    thrust = m11 * along + forces[..., 0]
    rate = np.abs(np.gradient(rudder, path.time, axis=0)) if path.time.size > 1 else 0 * rudder
    demands = [
        _demand(path, "speed", "m/s", _rated(hull), speed),
        _demand(path, "minimum speed", "m/s", min_speed, speed, floor=True),
        _demand(path, "thrust", "N", thrust_max, np.abs(thrust)),
        _demand(path, "turn rate", "rad/s", max_turn_rate, np.abs(asked)),
        _demand(path, "rudder angle", "rad", rudder_max, np.abs(rudder)),
        _demand(path, "rudder rate", "rad/s", rudder_rate, rate),
    ]
    demands += _separation(path, length)
    notes = (
        "inverse dynamics along the references' path through the water, the plant taken as "
        "the model; the sideslip balances the sway and yaw equations with one rudder angle",
    )
    return Capability(tuple(demands), path.window_start, notes)
