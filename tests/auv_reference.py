"""The 3-DOF AUV's inner loop and plant written independently in numpy (the test oracle).

The package computes the model in one compiled kernel (shoal.vehicles.auv_equations); this is
the same law of VEHICLES.md vectorised over arrays with matrix products instead of written
out per vehicle, kept here only to check the kernel against.
"""

from __future__ import annotations

import numpy as np

from shoal.vehicles.auv3dof import AUV3DOF, COURSE_MIN_SPEED


def ssa(angle):
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


class Model:
    def __init__(self, hull):
        self.m11, self.m22, self.m33, self.m23 = np.add(hull.rigid_mass, hull.added_mass)
        self.mass = hull.mass_matrix
        self.mass_inverse = np.linalg.inv(self.mass)
        self.damping_t = hull.damping_coefficients().T.copy()

    def coriolis_damping(self, nu):
        u, v, r = nu[..., 0], nu[..., 1], nu[..., 2]
        features = np.concatenate(
            [np.ones_like(u)[..., None], np.abs(nu), (u * u)[..., None], u[..., None]], axis=-1
        )
        d = features @ self.damping_t
        # C(nu) nu with C = [[0, 0, -m22 v - m23 r], [0, 0, m11 u], [m22 v + m23 r, -m11 u, 0]]
        coriolis = np.zeros((*nu.shape, 3))
        sway = self.m22 * v + self.m23 * r
        coriolis[..., 0, 2] = -sway
        coriolis[..., 1, 2] = self.m11 * u
        coriolis[..., 2, 0] = sway
        coriolis[..., 2, 1] = -self.m11 * u
        damping = np.zeros((*nu.shape, 3))
        damping[..., 0, 0] = d[..., 0]
        damping[..., 1, 1] = d[..., 1]
        damping[..., 1, 2] = d[..., 2]
        damping[..., 2, 1] = d[..., 3]
        damping[..., 2, 2] = d[..., 4]
        return np.einsum("...ij,...j->...i", coriolis + damping, nu)


def rotation(psi):
    """J(psi), (..., 3, 3)."""
    c, s = np.cos(psi), np.sin(psi)
    j = np.zeros((*np.shape(psi), 3, 3))
    j[..., 0, 0], j[..., 0, 1], j[..., 1, 0], j[..., 1, 1] = c, -s, s, c
    j[..., 2, 2] = 1.0
    return j


def skew(r):
    """S(r), (..., 3, 3)."""
    m = np.zeros((*np.shape(r), 3, 3))
    m[..., 0, 1], m[..., 1, 0] = -r, r
    return m


def rates(vehicle: AUV3DOF, vc, ac, eta, nu, command):
    """(eta', nu', applied tau, commanded tau) of every vehicle, by matrix products.

    vc, ac: the earth-frame current velocity and rate broadcast to (..., agent, 2).
    """
    psi, r = eta[..., 2], nu[..., 2]
    J = rotation(psi)
    Jt = np.swapaxes(J, -1, -2)
    S = skew(r)
    earth = np.einsum("...ij,...j->...i", J, nu)
    if vehicle.heading == "course":
        vel = earth[..., :2]
        speed2 = (vel**2).sum(-1)
        moving = speed2 > COURSE_MIN_SPEED**2
        psi_d = np.where(moving, np.arctan2(vel[..., 1], vel[..., 0]), psi)
        turn = (vel[..., 0] * command[..., 1] - vel[..., 1] * command[..., 0]) / np.where(
            moving, speed2, 1.0
        )
        r_d = np.where(moving, turn, 0.0)
    else:
        psi_d, r_d = np.full_like(psi, float(vehicle.heading)), np.zeros_like(psi)
    kp = vehicle.heading_natural_frequency**2
    kd = 2.0 * vehicle.heading_damping * vehicle.heading_natural_frequency
    r_ref = np.clip(r_d - kp / kd * ssa(psi - psi_d), -vehicle.max_turn_rate, vehicle.max_turn_rate)
    a3 = np.concatenate([command, (-kd * (r - r_ref))[..., None]], axis=-1)
    nu_cmd_dot = np.einsum("...ij,...j->...i", Jt, a3) - np.einsum("...ij,...j->...i", S, nu)
    vc3 = np.concatenate([vc, np.zeros((*vc.shape[:-1], 1))], axis=-1)
    ac3 = np.concatenate([ac, np.zeros((*ac.shape[:-1], 1))], axis=-1)
    nu_c = np.einsum("...ij,...j->...i", Jt, vc3)
    nu_c_dot = -np.einsum("...ij,...j->...i", S, nu_c) + np.einsum("...ij,...j->...i", Jt, ac3)
    nu_r = nu - nu_c
    ctrl, plant = Model(vehicle.controller), Model(vehicle.plant)
    if vehicle.feedforward:
        wanted = (nu_cmd_dot - nu_c_dot) @ ctrl.mass + ctrl.coriolis_damping(nu_r)
    else:
        wanted = nu_cmd_dot @ ctrl.mass + ctrl.coriolis_damping(nu)
    tau = wanted
    if vehicle.limits is not None:
        lim = np.asarray(vehicle.limits, dtype=float)
        tau = np.clip(wanted, -lim, lim)
    nu_r_dot = (tau - plant.coriolis_damping(nu_r)) @ plant.mass_inverse
    return earth, nu_r_dot + nu_c_dot, tau, wanted
