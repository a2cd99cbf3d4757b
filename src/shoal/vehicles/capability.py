"""What a formation demands of each vehicle, against what the hull can deliver.

Once the formation is achieved, agent i follows m_i(t) + c(t): velocity v = m_v + c_v and
acceleration a = m_v' + c_v' with c_v' = k11 c_x + k12 c_v (the centre's dynamics, Lemma 5);
its turn rate is |v x a| / |v|^2. The demands are taken over the horizon after the centre's
stable modes have decayed (t >= 4 / |max Re(mode)|; from t = 0 when a mode is marginal or
unstable, since then it never decays); the peaks of the initial transient are reported apart.

A course-keeping hull (heading = "course") makes its normal acceleration by turning, so its
acceleration demand is the along-track part a . v / |v|, against the surge limit; a hull at a
fixed heading must push sideways, so its demand is |a| against min(tau1/m11, tau2/m22). The
hull delivers at most:

- speed: the surge speed where drag balances the surge limit, d11(u) u = tau1_max, capped by
  the hull's rated speed;
- acceleration: tau1_max / m11 along track (course), or min(tau1_max / m11, tau2_max / m22);
- turn rate: the yaw rate where yaw drag balances the yaw limit, d33(r) r = tau3_max.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shoal.theory import center_modes
from shoal.vehicles.hulls import DAMPING_ENTRIES, Hull


@dataclass(frozen=True)
class Capability:
    """Peak demands per vehicle and the hull's limits.

    Attributes
    ----------
    ok : bool
        Every vehicle's peak speed, acceleration and turn rate are within the limits.
    peak_speed, peak_acceleration, peak_turn_rate : numpy.ndarray
        Per vehicle (m/s, m/s^2, rad/s), from ``window_start`` on.
    max_speed, max_acceleration, max_turn_rate : float
    window_start : float
        When the centre's stable modes have decayed (s).
    transient_peaks : tuple of numpy.ndarray
        Speed, acceleration and turn-rate peaks per vehicle before ``window_start``.
    """

    ok: bool
    peak_speed: np.ndarray
    peak_acceleration: np.ndarray
    peak_turn_rate: np.ndarray
    max_speed: float
    max_acceleration: float
    max_turn_rate: float
    window_start: float = 0.0
    transient_peaks: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def warnings(self) -> list[str]:
        """One line per demand the hull cannot meet (agents 1-based)."""
        out = []
        for label, peak, limit, unit in (
            ("speed", self.peak_speed, self.max_speed, "m/s"),
            ("acceleration", self.peak_acceleration, self.max_acceleration, "m/s^2"),
            ("turn rate", self.peak_turn_rate, self.max_turn_rate, "rad/s"),
        ):
            over = np.flatnonzero(peak > limit)
            if over.size:
                k = int(over[np.argmax(peak[over])])
                out.append(
                    f"the formation asks for a peak {label} of {peak[k]:.3g} {unit} (agent {k + 1}); "
                    f"the vehicle delivers at most {limit:.3g} {unit}"
                    + (f" ({over.size} of {peak.size} vehicles exceed it)" if over.size > 1 else "")
                )
        return out


def _positive_root(coefficients: list[float]) -> float:
    """Smallest positive real root of a polynomial (highest power first), or inf."""
    roots = np.roots(coefficients)
    real = roots[(np.abs(roots.imag) < 1e-9) & (roots.real > 0)].real
    return float(real.min()) if real.size else float("inf")


def hull_limits(
    hull: Hull, limits: tuple[float, float, float], course: bool = True
) -> tuple[float, float, float]:
    """(max speed, max acceleration, max turn rate) the hull delivers under ``limits``.

    Parameters
    ----------
    hull : Hull
        The vehicle type.
    limits : tuple of three floats
        Surge (N), sway (N) and yaw (N m) actuator limits.
    course : bool
        Whether the heading follows the course (velocity direction).
    """
    d = dict(zip(DAMPING_ENTRIES, hull.damping_coefficients(), strict=True))
    c0, cu, _, _, cuu, cus = d["d11"]
    # forward (u > 0): |u| = u, so the signed lift term adds to the quadratic one
    speed = (
        _positive_root([cuu, cu + cus, c0, -limits[0]]) if np.isfinite(limits[0]) else float("inf")
    )
    if hull.rated_speed is not None:
        speed = min(speed, hull.rated_speed)
    m11, m22 = np.add(hull.rigid_mass, hull.added_mass)[:2]
    accel = float(limits[0] / m11 if course else min(limits[0] / m11, limits[1] / m22))
    y0, yu, _, yr, _, ys = d["d33"]
    if np.isfinite(speed):  # the yaw damping's speed terms at that speed
        y0 = y0 + (yu + ys) * speed
    turn = _positive_root([yr, y0, -limits[2]]) if np.isfinite(limits[2]) else float("inf")
    return speed, accel, turn


def capability(
    time: np.ndarray,
    formation_velocity: np.ndarray,
    formation_acceleration: np.ndarray,
    center_position: np.ndarray,
    center_velocity: np.ndarray,
    K1: np.ndarray,
    hull: Hull,
    limits: tuple[float, float, float],
    course: bool = True,
) -> Capability:
    """Compare the formation's demands with the hull (see the module docstring).

    Parameters
    ----------
    time : array (time,)
    formation_velocity, formation_acceleration : arrays (time, agent, axis)
        m_v and m_v' sampled over the horizon.
    center_position, center_velocity : arrays (time, axis)
        The predicted centre c(t).
    K1 : array (2,)
    hull : Hull
    limits : (surge N, sway N, yaw N m)
    course : bool
        Whether the hull keeps its heading on its course (else it holds a fixed heading).
    """
    k11, k12 = np.asarray(K1, dtype=float)
    center_accel = k11 * center_position + k12 * center_velocity
    v = formation_velocity + center_velocity[:, None, :]
    a = formation_acceleration + center_accel[:, None, :]
    speed = np.linalg.norm(v, axis=-1)
    if course:
        accel = np.abs((v * a).sum(axis=-1)) / np.maximum(speed, 1e-9)
    else:
        accel = np.linalg.norm(a, axis=-1)
    if v.shape[-1] >= 2:
        cross = np.abs(v[..., 0] * a[..., 1] - v[..., 1] * a[..., 0])
        turn = np.where(speed > 0.1, cross / np.maximum(speed, 0.1) ** 2, 0.0)
    else:
        turn = np.zeros_like(speed)
    slowest = float(np.max(center_modes(K1).real))
    start = 4.0 / abs(slowest) if slowest < -1e-12 else 0.0
    late = time >= start if time[-1] >= start else np.ones(time.size, dtype=bool)
    early = ~late
    max_speed, max_accel, max_turn = hull_limits(hull, limits, course)
    peaks = speed[late].max(axis=0), accel[late].max(axis=0), turn[late].max(axis=0)
    transient = None
    if early.any():
        transient = (speed[early].max(axis=0), accel[early].max(axis=0), turn[early].max(axis=0))
    ok = bool(
        np.all(peaks[0] <= max_speed)
        and np.all(peaks[1] <= max_accel)
        and np.all(peaks[2] <= max_turn)
    )
    return Capability(ok, *peaks, max_speed, max_accel, max_turn, float(time[late][0]), transient)
