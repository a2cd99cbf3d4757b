"""Planar frames of a vehicle: angle wrapping, earth-body rotations and a current in them.

J(psi) rotates a body-frame vector (surge, sway) into the earth frame; J(psi)^T back.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from shoal.vehicles.auv_equations import ssa as _ssa
from shoal.vehicles.currents import Current


@njit(cache=True)
def _ssa_flat(angle, out):
    for k in range(angle.size):
        out[k] = _ssa(angle[k])


def ssa(angle: np.ndarray) -> np.ndarray:
    """Smallest signed angle: wrap to [-pi, pi) (the kernel's own, on arrays).

    Parameters
    ----------
    angle : numpy.ndarray
        Angles (rad).
    """
    a = np.asarray(angle, dtype=float)
    out = np.empty(a.size)
    _ssa_flat(np.ascontiguousarray(a.ravel()), out)
    return out.reshape(a.shape)


def current_values(
    current: Current | None, t: float | np.ndarray, shape: tuple[int, ...]
) -> tuple[np.ndarray, np.ndarray]:
    """One current's earth-frame velocity and rate at ``t``, each broadcast to shape + (2,).

    Parameters
    ----------
    current : Current or None
        The current (None: still water, zeros).
    t : float or numpy.ndarray
        Time or times (s); time-shaped values broadcast over the vehicle axes.
    shape : tuple of int
        The shape (..., agent) to broadcast to.
    """
    if current is None:
        zero = np.zeros((*shape, 2))
        return zero, zero
    tt = np.asarray(t, dtype=float)
    extra = len(shape) - tt.ndim  # time-shaped values broadcast over the vehicle axes
    parts = []
    for values in (current.velocity(tt), current.acceleration(tt)):
        values = values.reshape(tt.shape + (1,) * extra + (2,))
        parts.append(np.ascontiguousarray(np.broadcast_to(values, (*shape, 2))))
    return parts[0], parts[1]


def to_body(psi: np.ndarray, vec: np.ndarray) -> np.ndarray:
    """J(psi)^T applied to the planar part of ``vec`` (..., 2): earth to body frame.

    Parameters
    ----------
    psi : numpy.ndarray
        Headings (rad).
    vec : numpy.ndarray
        Earth-frame vectors (..., 2).
    """
    c, s = np.cos(psi), np.sin(psi)
    return np.stack(
        [c * vec[..., 0] + s * vec[..., 1], -s * vec[..., 0] + c * vec[..., 1]], axis=-1
    )


def to_earth(psi: np.ndarray, vec: np.ndarray) -> np.ndarray:
    """J(psi) applied to a planar body vector (..., 2): body to earth frame.

    Parameters
    ----------
    psi : numpy.ndarray
        Headings (rad).
    vec : numpy.ndarray
        Body-frame vectors (..., 2).
    """
    c, s = np.cos(psi), np.sin(psi)
    return np.stack([c * vec[..., 0] - s * vec[..., 1], s * vec[..., 0] + c * vec[..., 1]], axis=-1)
