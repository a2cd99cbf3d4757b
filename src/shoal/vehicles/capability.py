"""What a formation demands of each hull along the ideal fleet's path, against its limits.

The ideal fleet (the double integrators of the paper, or a torpedo fleet's references) is
what the inner loops are asked to follow: positions p_i(t), velocities v_i(t) and
accelerations a_i(t) = u_i(t). For each hull this module computes, by inverse dynamics along
that path, the forces, moments, rudder angle, speeds and turn rates following it exactly
would take, with the Coriolis, Munk and added-mass terms of the hull's model, and compares
them with the limits (docs/vehicles.md, "The capability check"):

- a fully actuated hull (:func:`shoal.vehicles.auv3dof_demands.auv3dof_demands`): tau = M (nu' - nu_c') + C(nu_r) nu_r +
  D(nu_r) nu_r with nu = [U, 0, chi'] on its course (or J^T v, r = 0 at a fixed heading);
  without a known current the inner loop commands C(nu) nu + D(nu) nu instead, and the
  difference is an acceleration the outer loop must reject, turned into a predicted shape
  error by the formation loop's peak-to-peak gain (:func:`shape_gain`);
- a torpedo (:func:`shoal.vehicles.torpedo_demands.torpedo_demands`): along the path through the water w = v - V_c at speed
  |w| turning at chi_w', the sideslip v_r and rudder angle that balance the sway and yaw
  equations, the thrust that balances surge, the rudder's rate, and the speed against the
  rudder's minimum.

Both report the closest approach between vehicles against the hull's length. The demands
are split at ``window_start``, when the ideal fleet has settled; ``ok`` needs both windows
within the limits.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from shoal.vehicles.auv_equations import coriolis_damping_rows, pack_model
from shoal.vehicles.hulls import Hull

#: Closest approach allowed, in hull lengths (a hull's path is followed within its tracking
#: error, and two hulls a length apart already touch when they turn).
SEPARATION_LENGTHS = 2.0
#: A formation holds when its shape error stays below this fraction of its size
#: (the largest distance of a vehicle from the formation's centre).
HOLDS_FRACTION = 0.1
#: The predicted shape error of an unknown current may use this share of the tolerance.
DRIFT_SHARE = 0.5


@dataclass(frozen=True)
class Demand:
    """One demand per vehicle against one limit.

    Attributes
    ----------
    name, unit : str
        What is demanded ("yaw moment", "N m").
    limit : float
        The hull's limit (an upper bound, or a floor when ``floor``).
    peak : numpy.ndarray
        Per vehicle, from ``window_start`` on: the largest value (the smallest for a floor).
    transient : numpy.ndarray or None
        The same before ``window_start`` (None when the window starts at 0).
    floor : bool
        Whether the limit is a minimum (speed for the rudder, separation).
    advice : str
        When set, the one line a broken limit reports instead of the numbers.
    """

    name: str
    unit: str
    limit: float
    peak: np.ndarray
    transient: np.ndarray | None = None
    floor: bool = False
    advice: str = ""

    def holds(self, values: np.ndarray | None) -> bool:
        """Whether these values are within the limit (True for None).

        Parameters
        ----------
        values : numpy.ndarray or None
            Per-vehicle peaks.
        """
        if values is None or not np.isfinite(self.limit):
            return True
        flown = values[~np.isnan(values)]  # NaN: a vehicle that left the fleet (fleet events)
        return bool(np.all(flown >= self.limit) if self.floor else np.all(flown <= self.limit))

    @property
    def ok(self) -> bool:
        """Both windows within the limit."""
        return self.holds(self.peak) and self.holds(self.transient)

    def reasons(self) -> list[str]:
        """One line per window that breaks the limit (agents 1-based)."""
        out = []
        if self.advice and not self.ok:
            return [f"{self.name}: {self.advice}"]
        for label, values in (("", self.peak), (" during the transient", self.transient)):
            if self.holds(values):
                continue
            worst = int(np.nanargmin(values) if self.floor else np.nanargmax(values))
            over = values < self.limit if self.floor else values > self.limit
            word = "at least" if self.floor else "at most"
            verb = "falls to" if self.floor else "asks for"
            out.append(
                f"{self.name}{label}: the formation {verb} {values[worst]:.3g} {self.unit} "
                f"(agent {worst + 1}); the vehicle needs {word} {self.limit:.3g} {self.unit}"
                + (f" ({int(over.sum())} of {values.size} vehicles)" if over.sum() > 1 else "")
            )
        return out

    def as_json(self) -> dict:
        """The demand as plain JSON values."""
        return {
            "name": self.name,
            "unit": self.unit,
            "limit": self.limit if np.isfinite(self.limit) else None,
            "floor": self.floor,
            "peak": self.peak.tolist(),
            "transient_peak": None if self.transient is None else self.transient.tolist(),
            "ok": self.ok,
        }


@dataclass(frozen=True)
class Capability:
    """The demands of a formation on a fleet's hulls.

    Attributes
    ----------
    demands : tuple of Demand
    window_start : float
        When the ideal fleet has settled (s).
    notes : tuple of str
        What the check assumed.
    """

    demands: tuple[Demand, ...]
    window_start: float
    notes: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        """Every demand within its limit, in both windows."""
        return all(d.ok for d in self.demands)

    def demand(self, name: str) -> Demand:
        """The demand called ``name``.

        Parameters
        ----------
        name : str
            Such as ``speed`` or ``rudder angle``.
        """
        return next(d for d in self.demands if d.name == name)

    def warnings(self) -> list[str]:
        """One line per demand the hull cannot meet."""
        return [line for d in self.demands for line in d.reasons()]

    def as_json(self) -> dict:
        """The check as plain JSON values."""
        return {
            "ok": self.ok,
            "window_start": self.window_start,
            "demands": [d.as_json() for d in self.demands],
            "reasons": self.warnings(),
            "notes": list(self.notes),
        }


@dataclass(frozen=True)
class IdealPath:
    """The path the inner loops are asked to follow, sampled in time.

    Attributes
    ----------
    time : numpy.ndarray
        (T,) seconds.
    position, velocity, acceleration : numpy.ndarray
        (T, agent, 2) each, earth frame.
    current_velocity, current_acceleration : numpy.ndarray
        (T, 2) each: the current (zeros for none).
    window_start : float
        When the ideal fleet has settled (s).
    tolerance : float
        The shape error the formation may keep (m): HOLDS_FRACTION of its size.
    shape_gain, centre_gain : float or None
        Peak-to-peak gains of the formation loop from a per-vehicle acceleration disturbance
        to the shape error, and from a common one to the centre (:func:`peak_gain`); None
        when not available (an unstable or marginal loop, or a large fleet).
    weights : numpy.ndarray or None
        The left eigenvector u (the centre's weights), (agent,).
    """

    time: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    current_velocity: np.ndarray
    current_acceleration: np.ndarray
    window_start: float
    tolerance: float = np.inf
    shape_gain: float | None = None
    centre_gain: float | None = None
    weights: np.ndarray | None = None


def _split(path: IdealPath, values: np.ndarray, floor: bool = False) -> tuple:
    """(peak from window_start on, peak before it or None) per vehicle of (T, agent) values."""
    late = path.time >= path.window_start
    if not late.any():
        late = np.ones(path.time.size, dtype=bool)
    early = ~late
    return _peaks(values[late], floor), (_peaks(values[early], floor) if early.any() else None)


def _peaks(values: np.ndarray, floor: bool) -> np.ndarray:
    """Per vehicle, the least (floor) or largest sample, NaN (a vehicle lost) left out.

    A vehicle with no sample in the window has a NaN peak, which :meth:`Demand.holds` skips.
    """
    if not np.isnan(values).any():  # the common case, exactly as before
        return values.min(axis=0) if floor else values.max(axis=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # an all-NaN vehicle: a NaN peak
        return np.nanmin(values, axis=0) if floor else np.nanmax(values, axis=0)


def _demand(
    path: IdealPath, name: str, unit: str, limit: float, values: np.ndarray, floor: bool = False
) -> Demand:
    return Demand(name, unit, float(limit), *_split(path, values, floor), floor=floor)


def course_rates(
    time: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Speed, its rate, course rate and course acceleration of planar motion.

    Parameters
    ----------
    time : numpy.ndarray
        (T,) seconds.
    velocity, acceleration : numpy.ndarray
        (T, ..., 2) each.

    Returns
    -------
    speed, speed_rate, turn_rate, turn_acceleration : numpy.ndarray
        (T, ...) each; the turn rate is (v x a) / |v|^2 (0 below 0.05 m/s) and its rate a
        finite difference in time.
    """
    speed = np.linalg.norm(velocity, axis=-1)
    safe = np.maximum(speed, 0.05)
    along = (velocity * acceleration).sum(axis=-1) / safe
    cross = velocity[..., 0] * acceleration[..., 1] - velocity[..., 1] * acceleration[..., 0]
    turn = np.where(speed > 0.05, cross / safe**2, 0.0)
    turn_rate = np.gradient(turn, time, axis=0) if time.size > 1 else np.zeros_like(turn)
    return speed, along, turn, turn_rate


def heading_response(
    time: np.ndarray,
    course: np.ndarray,
    course_rate: np.ndarray,
    rate_gain: float,
    heading_gain: float,
    max_turn_rate: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The heading a course-keeping loop flies: psi, r, r' and the rate it asks for.

    Integrates r' = g_r (clip(chi' - g_psi ssa(psi - chi), +-max_turn_rate) - r) from
    psi(0) = chi(0), r(0) = 0 (the form of both inner loops' heading: computed torque with
    g_r = k_d, g_psi = k_p / k_d; the torpedo's tracker with its yaw-rate and heading gains),
    the course and its rate linear between samples, by semi-implicit Euler steps of at
    most 0.02 / g_r.
    A course whose rate jumps (a figure-eight's curvature flip) asks for an infinite r'; the
    loop answers with a finite one, and that is what the hull must deliver.

    Parameters
    ----------
    time : numpy.ndarray
        (T,) seconds.
    course, course_rate : numpy.ndarray
        (T, agent): chi (rad, unwrapped or not) and chi'.
    rate_gain, heading_gain, max_turn_rate : float
        g_r (1/s), g_psi (1/s) and the rate limit (rad/s).

    Returns
    -------
    psi, r, r_dot, asked : numpy.ndarray
        (T, agent) each; ``asked`` is the turn rate the loop asks for before its limit,
        chi' - g_psi ssa(psi - chi): above ``max_turn_rate`` the loop is saturated and the
        heading falls behind the course (a hull that starts with no yaw rate on a turn at
        0.995 of the limit catches up at 0.005 of it).
    """
    psi = np.empty_like(course)
    r = np.empty_like(course)
    rdot = np.empty_like(course)
    asked = np.empty_like(course)
    heading, rate = course[0].astype(float).copy(), np.zeros(course.shape[1])

    def wanted(chi: np.ndarray, chi_rate: np.ndarray) -> np.ndarray:
        return chi_rate - heading_gain * ((heading - chi + np.pi) % (2 * np.pi) - np.pi)

    def accel(ask: np.ndarray) -> np.ndarray:
        return rate_gain * (np.clip(ask, -max_turn_rate, max_turn_rate) - rate)

    for k in range(time.size):
        asked[k] = wanted(course[k], course_rate[k])
        psi[k], r[k], rdot[k] = heading, rate, accel(asked[k])
        if k + 1 == time.size:
            break
        span = time[k + 1] - time[k]
        steps = max(1, int(np.ceil(span * rate_gain / 0.02)))
        h = span / steps
        turn = (course[k + 1] - course[k] + np.pi) % (2 * np.pi) - np.pi
        for j in range(steps):
            w = (j + 0.5) / steps  # the course and its rate, linear between the samples
            chi_rate = (1 - w) * course_rate[k] + w * course_rate[k + 1]
            rate = rate + h * accel(wanted(course[k] + w * turn, chi_rate))
            heading = heading + h * rate
    return psi, r, rdot, asked


def _forces(hull: Hull, u: np.ndarray, v: np.ndarray, r: np.ndarray) -> np.ndarray:
    """C(nu) nu + D(nu) nu of ``hull`` elementwise: (..., 3)."""
    u, v, r = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (u, v, r)))
    out = np.empty((u.size, 3))
    flat = [np.ascontiguousarray(x).ravel() for x in (u, v, r)]
    coriolis_damping_rows(pack_model(hull), *flat, out)
    return out.reshape((*u.shape, 3))


#: The closest approach is checked up to this many vehicles (it costs time x N^2).
SEPARATION_MAX_AGENTS = 500


def _separation(path: IdealPath, length: float | None) -> list[Demand]:
    n = path.position.shape[1]
    if length is None or n < 2 or n > SEPARATION_MAX_AGENTS:
        return []
    closest = np.empty(path.position.shape[:2])
    chunk = max(1, 2_000_000 // (n * n))
    for lo in range(0, path.time.size, chunk):
        p = path.position[lo : lo + chunk]
        gaps = np.linalg.norm(p[:, :, None, :] - p[:, None, :, :], axis=-1)
        gaps[:, np.arange(n), np.arange(n)] = np.inf
        gaps[np.isnan(gaps)] = np.inf  # a lost vehicle (NaN) is nobody's neighbour
        closest[lo : lo + chunk] = gaps.min(axis=2)
    return [_demand(path, "separation", "m", SEPARATION_LENGTHS * length, closest, floor=True)]


def peak_gain(A: np.ndarray, B: np.ndarray, C: np.ndarray, horizon: float) -> float:
    """Peak-to-peak gain of x' = A x + B w, y = C x, bounded by the impulse response's L1 norm.

    sup |y|_inf <= (integral of ||C e^{At} B||_inf dt) sup |w|_inf, the integral taken by the
    trapezoid rule on 400 steps to ``horizon`` (chosen so the modes have decayed).

    Parameters
    ----------
    A, B, C : numpy.ndarray
        The system (n x n, n x m, p x n).
    horizon : float
        Seconds integrated.
    """
    steps = 400
    h = horizon / steps
    step = expm(A * h)
    state = B.astype(float).copy()
    previous = np.abs(C @ state).sum(axis=1).max()
    total = 0.0
    for _ in range(steps):
        state = step @ state
        current = np.abs(C @ state).sum(axis=1).max()
        total += 0.5 * h * (previous + current)
        previous = current
    return float(total)


def _hold_last(values: np.ndarray) -> np.ndarray:
    """NaN samples replaced by the last number before them (0 before any)."""
    out = values.copy()
    out[0] = np.nan_to_num(out[0], nan=0.0)
    for k in range(1, out.shape[0]):
        out[k] = np.where(np.isnan(out[k]), out[k - 1], out[k])
    return out


def _rated(hull: Hull) -> float:
    return float(hull.rated_speed) if hull.rated_speed is not None else float("inf")


__all__ = [
    "HOLDS_FRACTION",
    "Capability",
    "Demand",
    "IdealPath",
    "peak_gain",
]
