"""The 3-DOF horizontal-plane AUV under the paper's two-loop scheme (paper §2.2, Figure 2).

Plant (VEHICLES.md), on the velocity relative to the water nu_r = nu - nu_c:

    eta' = J(psi) nu,   M nu_r' + C(nu_r) nu_r + D(nu_r) nu_r = tau

with eta = [x, y, psi] (north, east, heading), nu = [u, v, r] over ground in the body frame,
nu_c = J(psi)^T [V_cx, V_cy, 0] the current in the body frame (nu_c' = -S(r) nu_c + J^T V_c').

Inner loop (computed torque with the controller's own, nominal, model), given the outer
loop's NED acceleration a and a heading reference (psi_d, r_d):

    q = -k_d (r - r_d) - k_p ssa(psi - psi_d),  nu_cmd' = J^T [a_x, a_y, q] - S(r) nu
    tau = M^ nu_cmd' + C^(nu) nu + D^(nu) nu                         (no feed-forward)
    tau = M^ (nu_cmd' - nu_c') + C^(nu_r) nu_r + D^(nu_r) nu_r       (current feed-forward)

then each channel is saturated at its limit. With the model equal to the plant, no
saturation and a known (or no) current, eta'' = [a, q] exactly: the fleet reproduces the
double-integrator fleet. Full planar actuation (a sway force) is the paper's idealisation.

The arithmetic of the inner loop and the plant lives in one compiled kernel,
:mod:`shoal.vehicles.auv_kernel`; this class holds the numbers and shapes the arrays.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from shoal.vehicles.auv_kernel import (
    COURSE_MIN_SPEED,
    auv_rates_array,
    auv_stage_rates,
    auv_view,
    pack_model,
    pack_settings,
)
from shoal.vehicles.auv_kernel import ssa as _ssa
from shoal.vehicles.base import FastPath, State, pack_parts, unpack_parts
from shoal.vehicles.hulls import Hull

__all__ = ["AUV3DOF", "COURSE_MIN_SPEED", "Current", "GaussMarkov", "ssa"]

#: The compiled loop spreads an AUV fleet over the cores from this many state floats per
#: run, 384 vehicles (a vehicle's rates cost about ten times a double integrator's;
#: measured with 2 threads: 0.77x at 128 agents, 1.1x at 256, 1.4x at 512, 1.2-1.6x at 1000).
PARALLEL_MIN_VALUES = 384 * 6


@njit(cache=True)
def _ssa_flat(angle, out):
    for k in range(angle.size):
        out[k] = _ssa(angle[k])


def ssa(angle: np.ndarray) -> np.ndarray:
    """Smallest signed angle: wrap to [-pi, pi) (the kernel's own, on arrays)."""
    a = np.asarray(angle, dtype=float)
    out = np.empty(a.size)
    _ssa_flat(np.ascontiguousarray(a.ravel()), out)
    return out.reshape(a.shape)


@dataclass(frozen=True)
class GaussMarkov:
    """First-order Gauss-Markov current speed V' + mu V = w, clipped to [low, high].

    Realised once on a grid of ``step`` seconds (seeded) and interpolated linearly, so the
    speed is continuous and its rate piecewise constant (Fossen 2011, ch. 8).
    """

    mu: float
    sigma: float
    seed: int
    low: float = 0.0
    high: float = 1.0
    step: float = 0.5


@dataclass(frozen=True, eq=False)
class Current:
    """An earth-fixed current of speed V_c (m/s) towards ``direction`` (radians from north).

    Parameters
    ----------
    speed : float
        The (initial) speed.
    direction : float
        beta_c, radians from north (x) towards east (y).
    gauss_markov : GaussMarkov, optional
        Makes the speed a seeded random process.
    horizon : float
        Seconds to realise the random process over.
    """

    speed: float
    direction: float
    gauss_markov: GaussMarkov | None = None
    horizon: float = 60.0
    _grid: tuple[np.ndarray, np.ndarray] | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        gm = self.gauss_markov
        if gm is None:
            return
        n = int(np.ceil(self.horizon / gm.step)) + 2
        rng = np.random.default_rng(gm.seed)
        speeds = np.empty(n)
        speeds[0] = self.speed
        noise = rng.normal(size=n - 1) * gm.sigma * np.sqrt(gm.step)
        for k in range(n - 1):
            speeds[k + 1] = np.clip(
                speeds[k] - gm.mu * speeds[k] * gm.step + noise[k], gm.low, gm.high
            )
        object.__setattr__(self, "_grid", (np.arange(n) * gm.step, speeds))

    def velocity(self, t: float | np.ndarray) -> np.ndarray:
        """Earth-frame current velocity [V_cx, V_cy] at ``t``, shaped (..., 2)."""
        speed = self.speed_at(t)
        return np.stack([speed * np.cos(self.direction), speed * np.sin(self.direction)], axis=-1)

    def speed_at(self, t: float | np.ndarray) -> np.ndarray:
        """V_c(t)."""
        if self._grid is None:
            return np.full(np.shape(t), self.speed, dtype=float)
        return np.interp(t, *self._grid)

    def acceleration(self, t: float | np.ndarray) -> np.ndarray:
        """d/dt of the earth-frame current velocity (piecewise constant for Gauss-Markov)."""
        if self._grid is None:
            return np.zeros((*np.shape(t), 2))
        grid, speeds = self._grid
        k = np.clip(np.searchsorted(grid, t, side="right") - 1, 0, grid.size - 2)
        rate = (speeds[k + 1] - speeds[k]) / (grid[k + 1] - grid[k])
        return np.stack([rate * np.cos(self.direction), rate * np.sin(self.direction)], axis=-1)


def _to_body(psi: np.ndarray, vec: np.ndarray) -> np.ndarray:
    """J(psi)^T applied to the planar part of ``vec`` (..., 2)."""
    c, s = np.cos(psi), np.sin(psi)
    return np.stack(
        [c * vec[..., 0] + s * vec[..., 1], -s * vec[..., 0] + c * vec[..., 1]], axis=-1
    )


def auv_fast_path(parameters: np.ndarray, forcing: Callable[[np.ndarray], np.ndarray]) -> FastPath:
    """The AUV's compiled twin: packed state [eta, nu], parameters (1 or runs, P)."""
    return FastPath(
        kind="auv3dof",
        width=6,
        view=auv_view,
        rates=auv_stage_rates,
        parameters=np.ascontiguousarray(parameters, dtype=float),
        forcing=forcing,
        aux_width=2,
        parallel_min_values=PARALLEL_MIN_VALUES,
        pack=pack_parts,
        unpack=unpack_parts(3, 3),
    )


def _to_earth(psi: np.ndarray, vec: np.ndarray) -> np.ndarray:
    """J(psi) applied to a planar body vector (..., 2)."""
    c, s = np.cos(psi), np.sin(psi)
    return np.stack([c * vec[..., 0] - s * vec[..., 1], s * vec[..., 0] + c * vec[..., 1]], axis=-1)


@dataclass(frozen=True, eq=False)
class AUV3DOF:
    """A fleet of planar AUVs driven by computed torque; state (eta, nu), each (..., agent, 3).

    Parameters
    ----------
    plant : Hull
        What the water sees (uncertainty already applied).
    controller : Hull
        The inner loop's nominal model.
    heading : "course" or float
        Course following (psi_d = atan2 of the earth velocity) or a fixed heading (rad).
    heading_natural_frequency, heading_damping : float
        k_p = w_n^2, k_d = 2 zeta w_n of the heading loop.
    max_turn_rate : float
        The heading loop's rate reference r_d - (k_p/k_d) ssa(psi - psi_d) is clipped here
        (rad/s). Unclipped, a course that jumps (at low speed it turns by up to pi) commands
        yaw rates at which an over-estimated quadratic yaw drag turns into positive feedback
        (measured: REMUS 100 with damping x0.8 diverged within 1 s).
    limits : (surge, sway, yaw) or None
        Saturation of tau per channel (N, N, N m); None for none.
    current : Current or None
    feedforward : bool
        Whether the inner loop knows the current.
    initial_heading : array (agent,) or None
        psi(0); by default the course of the initial velocity (0 when slower than 0.1 m/s).
    """

    plant: Hull
    controller: Hull
    heading: str | float = "course"
    heading_natural_frequency: float = 1.0
    heading_damping: float = 1.0
    max_turn_rate: float = 0.5
    limits: tuple[float, float, float] | None = None
    current: Current | None = None
    feedforward: bool = False
    initial_heading: np.ndarray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "_plant_model", pack_model(self.plant))
        object.__setattr__(self, "_controller_model", pack_model(self.controller))
        settings = pack_settings(
            self.heading_natural_frequency,
            self.heading_damping,
            self.max_turn_rate,
            self.limits,
            self.heading,
            self.feedforward and self.current is not None,
        )
        object.__setattr__(self, "_settings", settings)

    @property
    def packed(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(plant, controller, settings) as the compiled kernels read them."""
        return self._plant_model, self._controller_model, self._settings

    @property
    def parameters(self) -> np.ndarray:
        """:attr:`packed` as one row (PARAMETERS_SIZE,): plant, controller, settings."""
        return np.concatenate(self.packed)

    def forcing(self, times: np.ndarray) -> np.ndarray:
        """The current's velocity and rate at ``times``: times.shape + (4,)."""
        vc, ac = self.current_at(times, times.shape)
        return np.concatenate([vc, ac], axis=-1)

    def fast_path(self, n_axes: int) -> FastPath | None:
        """The compiled twin, one vehicle shared by every run.

        None for a subclass: it may change the arithmetic, and declares its own.
        """
        if type(self) is not AUV3DOF:
            return None
        return auv_fast_path(self.parameters[None], lambda times: self.forcing(times)[None])

    # ---------------------------------------------------------------- VehicleModel
    def initial_state(self, position: np.ndarray, velocity: np.ndarray) -> State:
        """State (eta, nu): eta = [x, y, psi0] and nu = [J(psi0)^T v, 0]."""
        position = np.asarray(position, dtype=float)
        velocity = np.asarray(velocity, dtype=float)
        if self.initial_heading is not None:
            psi = np.broadcast_to(
                np.asarray(self.initial_heading, float), position.shape[:-1]
            ).copy()
        else:
            speed = np.linalg.norm(velocity, axis=-1)
            psi = np.where(
                speed > COURSE_MIN_SPEED, np.arctan2(velocity[..., 1], velocity[..., 0]), 0.0
            )
        eta = np.concatenate([position, psi[..., None]], axis=-1)
        nu = np.concatenate([_to_body(psi, velocity), np.zeros_like(psi)[..., None]], axis=-1)
        return (eta, nu)

    def outer_state(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        """NED position and velocity over ground, each (..., agent, 2)."""
        eta, nu = state
        return eta[..., :2], _to_earth(eta[..., 2], nu[..., :2])

    def derivative(self, t: float, state: State, command: np.ndarray) -> State:
        """d/dt (eta, nu) with the inner loop following ``command`` (NED acceleration)."""
        eta_dot, nu_dot, _, _ = self.rates(t, state, command)
        return (eta_dot, nu_dot)

    # ---------------------------------------------------------------- inner loop
    def inner_loop(
        self, t: float | np.ndarray, state: State, command: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Computed torque: (applied tau after saturation, commanded tau), each (..., agent, 3)."""
        _, _, tau, wanted = self.rates(t, state, command)
        return tau, wanted

    def rates(
        self, t: float | np.ndarray, state: State, command: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(eta', nu', applied tau, commanded tau), each (..., agent, 3).

        ``t`` is a time, or times shaped to broadcast against the state's leading axes.
        """
        eta, nu = state
        shape = eta.shape[:-1]
        vc, ac = self.current_at(t, shape)
        flat = int(np.prod(shape, dtype=np.int64))
        out = np.empty((flat, 12))
        auv_rates_array(
            np.ascontiguousarray(eta, dtype=float).reshape(flat, 3),
            np.ascontiguousarray(nu, dtype=float).reshape(flat, 3),
            np.ascontiguousarray(np.broadcast_to(command, (*shape, 2)), dtype=float).reshape(
                flat, 2
            ),
            vc.reshape(flat, 2),
            ac.reshape(flat, 2),
            *self.packed,
            out,
        )
        out = out.reshape((*shape, 12))
        return out[..., 0:3], out[..., 3:6], out[..., 6:9], out[..., 9:12]

    def current_at(
        self, t: float | np.ndarray, shape: tuple[int, ...]
    ) -> tuple[np.ndarray, np.ndarray]:
        """Earth-frame current velocity and rate at ``t`` for every vehicle, each shape + (2,)."""
        if self.current is None:
            zero = np.zeros((*shape, 2))
            return zero, zero
        tt = np.asarray(t, dtype=float)
        extra = len(shape) - tt.ndim  # time-shaped values broadcast over the vehicle axes
        parts = []
        for values in (self.current.velocity(tt), self.current.acceleration(tt)):
            values = values.reshape(tt.shape + (1,) * extra + (2,))
            parts.append(np.ascontiguousarray(np.broadcast_to(values, (*shape, 2))))
        return parts[0], parts[1]

    # ---------------------------------------------------------------- outputs
    def extra_outputs(
        self, times: np.ndarray, states: State, command: np.ndarray
    ) -> dict[str, tuple]:
        """Dataset variables: heading, body velocity, force, saturation, commanded acceleration."""
        eta, nu = states
        tau, wanted = self.inner_loop(
            times.reshape(times.shape + (1,) * (eta.ndim - 2)), states, command
        )
        if self.limits is None:
            saturated = np.zeros(tau.shape, dtype=bool)
        else:
            saturated = np.abs(wanted) > np.asarray(self.limits, dtype=float)
        dof = ("time", "agent", "dof")
        return {
            "heading": (
                ("time", "agent"),
                eta[..., 2],
                {"units": "rad", "long_name": "heading psi"},
            ),
            "body_velocity": (
                dof,
                nu,
                {
                    "units": "m s-1 (u, v); rad s-1 (r)",
                    "long_name": "body velocity [u, v, r] over ground",
                },
            ),
            "force": (
                dof,
                tau,
                {
                    "units": "N (surge, sway); N m (yaw)",
                    "long_name": "applied tau after saturation",
                },
            ),
            "saturated": (
                dof,
                saturated.astype(np.int8),
                {"units": "1", "long_name": "tau channel at its limit"},
            ),
            "commanded_acceleration": (
                ("time", "agent", "axis"),
                command,
                {"units": "m s-2", "long_name": "outer-loop NED acceleration"},
            ),
        }
