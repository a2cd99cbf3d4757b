"""The 3-DOF horizontal-plane AUV under the paper's two-loop scheme (paper §2.2, Figure 2).

Plant (docs/vehicles.md), on the velocity relative to the water nu_r = nu - nu_c:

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
:mod:`shoal.vehicles.auv_equations`; this class holds the numbers and shapes the arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shoal import roles
from shoal.vehicles.auv3dof_demands import auv3dof_demands
from shoal.vehicles.auv_equations import (
    COURSE_MIN_SPEED,
    LIMITS_OFFSET,
    auv_rates_rows,
    auv_stage_rates,
    auv_view,
    pack_model,
    pack_settings,
)
from shoal.vehicles.base import FastPath, State, pack_parts, unpack_parts
from shoal.vehicles.capability import Capability, IdealPath
from shoal.vehicles.currents import Current, GaussMarkov
from shoal.vehicles.frames import ssa, to_body, to_earth
from shoal.vehicles.hull_fleet import HullFleet, hull_outputs
from shoal.vehicles.hulls import Hull

__all__ = ["AUV3DOF", "COURSE_MIN_SPEED", "Current", "GaussMarkov", "ssa"]

#: The compiled loop spreads an AUV fleet over the cores from this many state floats per
#: run, 384 vehicles (a vehicle's rates cost about ten times a double integrator's;
#: measured with 2 threads: 0.77x at 128 agents, 1.1x at 256, 1.4x at 512, 1.2-1.6x at 1000).
PARALLEL_MIN_VALUES = 384 * 6


@dataclass(frozen=True, eq=False)
class AUV3DOF(HullFleet):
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

    #: The registry name.
    kind = "auv3dof"
    #: The fleet is not the outer loop's double integrator.
    ideal = False

    def __post_init__(self) -> None:
        settings = pack_settings(
            self.heading_natural_frequency,
            self.heading_damping,
            self.max_turn_rate,
            self.limits,
            self.heading,
            self.feedforward and self.current is not None,
        )
        row = np.concatenate([pack_model(self.plant), pack_model(self.controller), settings])
        object.__setattr__(self, "_parameters", row[None])
        object.__setattr__(self, "_currents", (self.current,))
        headings = None
        if self.initial_heading is not None:
            headings = np.asarray(self.initial_heading, dtype=float).reshape(1, -1)
        object.__setattr__(self, "_headings", headings)

    @classmethod
    def stack(cls, members: tuple[AUV3DOF, ...]) -> AUV3DOF:
        """One model for a batch whose run b is driven by ``members[b]``.

        Each run keeps its own hull, inner loop, limits and current: its parameter row and
        its current. The other fields are the first member's (for summaries).

        Parameters
        ----------
        members : tuple of AUV3DOF
            One model per run.
        """
        stacked = members[0]._stacked(members)
        if any(m._headings is not None for m in members):
            width = next(m._headings.shape[1] for m in members if m._headings is not None)
            rows = [
                np.full((1, width), np.nan) if m._headings is None else m._headings for m in members
            ]
            object.__setattr__(stacked, "_headings", np.concatenate(rows))
        return stacked

    def batch_key(self) -> tuple:
        """What runs must share to be integrated as one batch: limits given or not."""
        return (self.kind, self.limits is None)

    def fast_path(self, n_axes: int) -> FastPath | None:
        """The compiled twin: one parameter row and forcing per run (or one for all).

        None for a subclass: it may change the arithmetic, and declares its own.

        Parameters
        ----------
        n_axes : int
            The formation's axes (2 for the plane).
        """
        if type(self) is not AUV3DOF:
            return None
        return FastPath(
            kind="auv3dof",
            width=6,
            view=auv_view,
            rates=auv_stage_rates,
            parameters=np.ascontiguousarray(self._parameters),
            forcing=self.forcing,
            aux_width=2,
            parallel_min_values=PARALLEL_MIN_VALUES,
            pack=pack_parts,
            unpack=unpack_parts(3, 3),
        )

    def describe(self) -> str:
        """One line for summaries: hull, heading, limits, current, plant mismatch."""
        parts = [f"auv3dof {self.controller.name}", f"heading {self.heading}"]
        if self.limits is not None:
            parts.append(f"limits {list(self.limits)}")
        if self.current is not None:
            parts.append(f"current {self.current.speed} m/s, feed-forward {self.feedforward}")
        if self.plant is not self.controller:
            parts.append("plant differs from the controller's model")
        return "; ".join(parts)

    def capability(self, path: IdealPath) -> Capability:
        """The hull's demands along the ideal fleet's path (:func:`auv3dof_demands`).

        Limits that are not set are the hull's published or assumed ones.

        Parameters
        ----------
        path : IdealPath
            The ideal fleet's path, the current and the formation loop's gains.
        """
        limits = self.limits or self.controller.limits
        feedforward = self.feedforward and self.current is not None
        return auv3dof_demands(
            path,
            self.controller,
            limits,
            self.heading == "course",
            feedforward,
            (
                self.heading_natural_frequency**2,
                2 * self.heading_damping * self.heading_natural_frequency,
                self.max_turn_rate,
                0.0 if self.heading == "course" else float(self.heading),
            ),
        )

    # ---------------------------------------------------------------- Vehicle
    def initial_state(self, position: np.ndarray, velocity: np.ndarray) -> State:
        """State (eta, nu): eta = [x, y, psi0] and nu = [J(psi0)^T v, 0].

        psi0 is the given initial heading, else the course of the initial velocity (0 when
        slower than COURSE_MIN_SPEED).

        Parameters
        ----------
        position, velocity : numpy.ndarray
            theta(0), each shaped (..., agent, axis).
        """
        position = np.asarray(position, dtype=float)
        velocity = np.asarray(velocity, dtype=float)
        speed = np.linalg.norm(velocity, axis=-1)
        psi = np.where(
            speed > COURSE_MIN_SPEED, np.arctan2(velocity[..., 1], velocity[..., 0]), 0.0
        )
        if self._headings is not None:
            given = self._headings[0] if self.runs == 1 else self._headings
            given = np.broadcast_to(given, psi.shape)
            psi = np.where(np.isnan(given), psi, given)
        eta = np.concatenate([position, psi[..., None]], axis=-1)
        nu = np.concatenate([to_body(psi, velocity), np.zeros_like(psi)[..., None]], axis=-1)
        return (eta, nu)

    def outer_state(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        """NED position and velocity over ground, each (..., agent, 2).

        Parameters
        ----------
        state : State
            The vehicle's state tuple.
        """
        eta, nu = state
        return eta[..., :2], to_earth(eta[..., 2], nu[..., :2])

    def derivative(self, t: float, state: State, command: np.ndarray) -> State:
        """d/dt (eta, nu) with the inner loop following ``command`` (NED acceleration).

        Parameters
        ----------
        t : float
            Time (s).
        state : State
            The vehicle's state tuple.
        command : numpy.ndarray
            The commanded acceleration u, shaped (..., agent, axis).
        """
        eta_dot, nu_dot, _, _ = self.rates(t, state, command)
        return (eta_dot, nu_dot)

    # ---------------------------------------------------------------- inner loop
    def inner_loop(
        self, t: float | np.ndarray, state: State, command: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Computed torque: (applied tau after saturation, commanded tau), each (..., agent, 3).

        Parameters
        ----------
        t : float or numpy.ndarray
            Time (s), or times with a leading axis.
        state : State
            The vehicle's state tuple.
        command : numpy.ndarray
            The commanded acceleration u, shaped (..., agent, axis).
        """
        _, _, tau, wanted = self.rates(t, state, command)
        return tau, wanted

    def rates(
        self, t: float | np.ndarray, state: State, command: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(eta', nu', applied tau, commanded tau), each (..., agent, 3).

        ``t`` is a time, or times shaped to broadcast against the state's leading axes.

        Parameters
        ----------
        t : float or numpy.ndarray
            Time (s), or times with a leading axis.
        state : State
            The vehicle's state tuple.
        command : numpy.ndarray
            The commanded acceleration u, shaped (..., agent, axis).
        """
        eta, nu = state
        shape = eta.shape[:-1]
        vc, ac = self.current_at(t, shape)
        flat = int(np.prod(shape, dtype=np.int64))
        out = np.empty((flat, 12))
        auv_rates_rows(
            np.ascontiguousarray(eta, dtype=float).reshape(flat, 3),
            np.ascontiguousarray(nu, dtype=float).reshape(flat, 3),
            np.ascontiguousarray(np.broadcast_to(command, (*shape, 2)), dtype=float).reshape(
                flat, 2
            ),
            vc.reshape(flat, 2),
            ac.reshape(flat, 2),
            self._parameters,
            self._rows(shape).reshape(flat),
            out,
        )
        out = out.reshape((*shape, 12))
        return out[..., 0:3], out[..., 3:6], out[..., 6:9], out[..., 9:12]

    # ---------------------------------------------------------------- outputs
    def extra_outputs(
        self, times: np.ndarray, states: State, command: np.ndarray
    ) -> dict[str, tuple]:
        """Dataset variables: heading, body velocity, force, saturation, commanded acceleration.

        Parameters
        ----------
        times : numpy.ndarray
            Output times (s), shaped (T,).
        states : State
            The saved states, each part with a leading time axis.
        command : numpy.ndarray
            The commanded acceleration at those times, (T, ..., agent, axis).
        """
        eta, nu = states
        tau, wanted = self.inner_loop(
            times.reshape(times.shape + (1,) * (eta.ndim - 2)), states, command
        )
        limits = self._parameters[:, LIMITS_OFFSET : LIMITS_OFFSET + 3]  # inf: no limit
        limits = limits[0] if self.runs == 1 else limits[:, None, :]
        saturated = np.abs(wanted) > limits
        dof = ("time", "agent", "dof")
        return {
            **hull_outputs(eta[..., 2], nu),
            "force": (
                dof,
                tau,
                {
                    "units": "N (surge, sway); N m (yaw)",
                    "long_name": "applied tau after saturation",
                    "role": roles.ACTUATOR,
                    "channels": "surge (N), sway (N), yaw (N m)",
                },
            ),
            "saturated": (
                dof,
                saturated.astype(np.int8),
                {"units": "1", "long_name": "tau channel at its limit", "role": roles.SATURATION},
            ),
            "commanded_acceleration": (
                ("time", "agent", "axis"),
                command,
                {"units": "m s-2", "long_name": "outer-loop NED acceleration"},
            ),
            **self._current_output(times, command.ndim),
        }
