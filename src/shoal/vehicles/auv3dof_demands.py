"""What a formation demands of a fully actuated hull (auv3dof), by inverse dynamics along the ideal path.

tau = M (nu' - nu_c') + C(nu_r) nu_r + D(nu_r) nu_r with nu = [U, 0, chi'] on its course
(or J^T v, r = 0 at a fixed heading); without a known current the inner loop commands
C(nu) nu + D(nu) nu instead, and the difference is an acceleration the outer loop must
reject, turned into a predicted shape error by the formation loop's peak-to-peak gain.
The windows, the verdict and the shared motion helpers are :mod:`shoal.vehicles.capability`.
"""

from __future__ import annotations

import numpy as np

from shoal.vehicles.capability import (
    DRIFT_SHARE,
    Capability,
    Demand,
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


def auv3dof_demands(
    path: IdealPath,
    hull: Hull,
    limits: tuple[float, float, float],
    course: bool,
    feedforward: bool,
    heading_loop: tuple[float, float, float, float] = (1.0, 2.0, 0.5, 0.0),
) -> Capability:
    """The check of a fully actuated hull under computed torque (module docstring).

    Parameters
    ----------
    path : IdealPath
        The ideal fleet's path and the current.
    hull : Hull
        The hull (the plant is taken equal to the model).
    limits : tuple of three floats
        Surge (N), sway (N) and yaw (N m) limits (inf for none).
    course : bool
        Course-keeping heading (else a fixed heading).
    feedforward : bool
        Whether the inner loop knows the current.
    heading_loop : tuple of four floats
        k_p, k_d and the turn-rate limit of the heading loop, and the fixed heading (rad)
        when ``course`` is False.
    """
    speed, _, turn, _ = course_rates(path.time, path.velocity, path.acceleration)
    vc = path.current_velocity[:, None, :]
    ac = path.current_acceleration[:, None, :]
    heading, r, rdot = _heading(path, speed, turn, course, heading_loop)
    c, s = np.cos(heading), np.sin(heading)
    # nu = J(psi)^T v over ground and nu' = J^T a - S(r) nu: the heading may lag the course
    ax, ay = path.acceleration[..., 0], path.acceleration[..., 1]
    vx, vy = path.velocity[..., 0], path.velocity[..., 1]
    u, v = c * vx + s * vy, -s * vx + c * vy
    udot, vdot = (c * ax + s * ay) + r * v, (-s * ax + c * ay) - r * u
    bc0, bc1 = c * vc[..., 0] + s * vc[..., 1], -s * vc[..., 0] + c * vc[..., 1]
    ba0, ba1 = c * ac[..., 0] + s * ac[..., 1], -s * ac[..., 0] + c * ac[..., 1]
    cd0, cd1 = r * bc1 + ba0, -r * bc0 + ba1  # nu_c' in the body frame
    m11, m22, m33, m23 = np.add(hull.rigid_mass, hull.added_mass)
    acc = np.stack([udot - cd0, vdot - cd1, rdot], axis=-1)
    inertia = np.stack(
        [
            m11 * acc[..., 0],
            m22 * acc[..., 1] + m23 * acc[..., 2],
            m23 * acc[..., 1] + m33 * acc[..., 2],
        ],
        axis=-1,
    )
    needed = inertia + _forces(hull, u - bc0, v - bc1, r)
    demands = [
        _demand(path, "speed", "m/s", _rated(hull), np.linalg.norm(path.velocity - vc, axis=-1)),
        _demand(path, "surge force", "N", limits[0], np.abs(needed[..., 0])),
        _demand(path, "sway force", "N", limits[1], np.abs(needed[..., 1])),
        _demand(path, "yaw moment", "N m", limits[2], np.abs(needed[..., 2])),
    ]
    notes = ["inverse dynamics along the ideal fleet's path, the plant taken as the model"]
    if not feedforward and np.abs(path.current_velocity).max() > 0:
        commanded = np.stack(
            [m11 * udot, m22 * vdot + m23 * rdot, m23 * vdot + m33 * rdot], axis=-1
        ) + _forces(hull, u, v, r)
        miss = commanded - needed  # what the unknown current adds, as a body force
        demands += _unknown_current(path, hull, limits, miss, c, s)
        notes.append(
            "an unknown current: the inner loop's error, as an acceleration, times the "
            "formation loop's peak-to-peak gains bound the shape error and the centre's "
            "drift it causes"
        )
    demands += _separation(path, hull.length)
    return Capability(tuple(demands), path.window_start, tuple(notes))


def _heading(
    path: IdealPath,
    speed: np.ndarray,
    turn: np.ndarray,
    course: bool,
    heading_loop: tuple[float, float, float, float],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The heading, its rate and its acceleration the heading loop flies along the path."""
    if not course:
        heading = np.full_like(speed, heading_loop[3])
        return heading, np.zeros_like(speed), np.zeros_like(speed)
    chi = np.arctan2(path.velocity[..., 1], path.velocity[..., 0])
    # below 0.1 m/s the loop holds its heading (COURSE_MIN_SPEED)
    chi = _hold_last(np.where(speed > 0.1, chi, np.nan))
    heading, r, rdot, _ = heading_response(
        path.time,
        chi,
        np.where(speed > 0.1, turn, 0.0),
        heading_loop[1],
        heading_loop[0] / heading_loop[1],
        heading_loop[2],
    )
    return heading, r, rdot


def _unknown_current(
    path: IdealPath,
    hull: Hull,
    limits: tuple[float, float, float],
    miss: np.ndarray,
    c: np.ndarray,
    s: np.ndarray,
) -> list[Demand]:
    """The drift an unknown current causes, from the body force it adds (``miss``)."""
    m11, m22, m33, m23 = np.add(hull.rigid_mass, hull.added_mass)
    det = m22 * m33 - m23 * m23
    ab = np.stack(
        [
            miss[..., 0] / m11,
            (m33 * miss[..., 1] - m23 * miss[..., 2]) / det,
        ],
        axis=-1,
    )
    earth = np.stack([c * ab[..., 0] - s * ab[..., 1], s * ab[..., 0] + c * ab[..., 1]], -1)
    n = path.position.shape[1]
    weights = np.full(n, 1.0 / n) if path.weights is None else path.weights
    common = np.einsum("j,tjk->tk", weights, earth)[:, None, :]
    spread = np.linalg.norm(earth - common, axis=-1).max(axis=1, keepdims=True)
    demands = []
    # per axis |e| <= gain sup |w - w_mean| (the common part only moves the centre),
    # and the centre moves by at most its own gain times the common part
    for name, gain, size in (
        ("current drift (shape)", path.shape_gain, spread),
        (
            "current drift (centre)",
            path.centre_gain,
            np.linalg.norm(common[:, 0], axis=-1)[:, None],
        ),
    ):
        bound = np.inf if gain is None else np.sqrt(2.0) * gain
        values = np.broadcast_to(bound * size, (size.shape[0], n))
        demands.append(_demand(path, name, "m", DRIFT_SHARE * path.tolerance, values))
    if np.isfinite(limits).any():
        # the computed torque then takes the current's cross component for sideslip:
        # its heading settles off the course and the forces off the inverse dynamics
        # (measured: 72 N of sway for 14 N predicted), which this check does not model
        speed = float(np.linalg.norm(path.current_velocity, axis=-1).max())
        demands.append(
            Demand(
                "limits in an unknown current",
                "m/s",
                0.0,
                np.full(n, speed),
                advice=f"a {speed:.2g} m/s current that the inner loop does not know, under "
                "actuator limits, is not predicted by this check (the computed torque reads "
                "its cross component as sideslip); set environment.current_feedforward",
            )
        )
    return demands
