"""What a formation demands of each hull along the ideal fleet's path, against its limits.

The ideal fleet (the double integrators of the paper, or a torpedo fleet's references) is
what the inner loops are asked to follow: positions p_i(t), velocities v_i(t) and
accelerations a_i(t) = u_i(t). For each hull this module computes, by inverse dynamics along
that path, the forces, moments, rudder angle, speeds and turn rates following it exactly
would take, with the Coriolis, Munk and added-mass terms of the hull's model, and compares
them with the limits (docs/vehicles.md, "The capability check"):

- a fully actuated hull (:func:`auv3dof_demands`): tau = M (nu' - nu_c') + C(nu_r) nu_r +
  D(nu_r) nu_r with nu = [U, 0, chi'] on its course (or J^T v, r = 0 at a fixed heading);
  without a known current the inner loop commands C(nu) nu + D(nu) nu instead, and the
  difference is an acceleration the outer loop must reject, turned into a predicted shape
  error by the formation loop's peak-to-peak gain (:func:`shape_gain`);
- a torpedo (:func:`torpedo_demands`): along the path through the water w = v - V_c at speed
  |w| turning at chi_w', the sideslip v_r and rudder angle that balance the sway and yaw
  equations, the thrust that balances surge, the rudder's rate, and the speed against the
  rudder's minimum.

Both report the closest approach between vehicles against the hull's length. The demands
are split at ``window_start``, when the ideal fleet has settled; ``ok`` needs both windows
within the limits.
"""

from __future__ import annotations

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
        return bool(np.all(values >= self.limit) if self.floor else np.all(values <= self.limit))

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
            worst = int(np.argmin(values) if self.floor else np.argmax(values))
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
    reduce = np.min if floor else np.max
    early = ~late
    return reduce(values[late], axis=0), (reduce(values[early], axis=0) if early.any() else None)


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
    if course:
        chi = np.arctan2(path.velocity[..., 1], path.velocity[..., 0])
        # below 0.1 m/s the loop holds its heading (COURSE_MIN_SPEED)
        chi = np.where(speed > 0.1, chi, np.nan)
        chi = _hold_last(chi)
        heading, r, rdot, _ = heading_response(
            path.time, chi, np.where(speed > 0.1, turn, 0.0), heading_loop[1],
            heading_loop[0] / heading_loop[1], heading_loop[2],
        )  # fmt: skip
    else:
        heading = np.full_like(speed, heading_loop[3])
        r = rdot = np.zeros_like(speed)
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
        u = np.full(n, 1.0 / n) if path.weights is None else path.weights
        common = np.einsum("j,tjk->tk", u, earth)[:, None, :]
        spread = np.linalg.norm(earth - common, axis=-1).max(axis=1, keepdims=True)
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
        notes.append(
            "an unknown current: the inner loop's error, as an acceleration, times the "
            "formation loop's peak-to-peak gains bound the shape error and the centre's "
            "drift it causes"
        )
        if np.isfinite(limits).any():
            # the computed torque then takes the current's cross component for sideslip:
            # its heading settles off the course and the forces off the inverse dynamics
            # (measured: 72 N of sway for 14 N predicted), which this check does not model
            speed = float(np.linalg.norm(path.current_velocity, axis=-1).max())
            demands.append(
                Demand(
                    "limits in an unknown current", "m/s", 0.0,
                    np.full(path.position.shape[1], speed),
                    advice=f"a {speed:.2g} m/s current that the inner loop does not know, under "
                    "actuator limits, is not predicted by this check (the computed torque reads "
                    "its cross component as sideslip); set environment.current_feedforward",
                )
            )  # fmt: skip
    demands += _separation(path, hull.length)
    return Capability(tuple(demands), path.window_start, tuple(notes))


def _hold_last(values: np.ndarray) -> np.ndarray:
    """NaN samples replaced by the last number before them (0 before any)."""
    out = values.copy()
    out[0] = np.nan_to_num(out[0], nan=0.0)
    for k in range(1, out.shape[0]):
        out[k] = np.where(np.isnan(out[k]), out[k - 1], out[k])
    return out


def _rated(hull: Hull) -> float:
    return float(hull.rated_speed) if hull.rated_speed is not None else float("inf")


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


__all__ = [
    "HOLDS_FRACTION",
    "Capability",
    "Demand",
    "IdealPath",
    "auv3dof_demands",
    "peak_gain",
    "torpedo_demands",
]
