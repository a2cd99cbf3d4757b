"""Result assembly: a run, the predicted centre and E(t) as an xarray Dataset.

The dataset contract (issue 3): coordinates ``time`` (s), ``agent`` (1..N), ``axis``;
``position``, ``velocity``, ``control``, ``formation_position``, ``formation_velocity``
(time, agent, axis); ``center_position``, ``center_velocity`` (time, axis): c(t) predicted
by the Lemma 5 formula, not measured from the run; ``formation_error`` and
``formation_error_position`` (time): E(t) of docs/theory.md §5 with the predicted centre. CF-style
``units`` and ``long_name`` on every variable.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # xarray loads on first use (about 0.4 s with pandas)
    import xarray as xr

from shoal.certify.center import formation_center
from shoal.certify.event_centre import piece_weights, piecewise_centre
from shoal.formation import Formation, FormationState
from shoal.graph.topology import Topology
from shoal.sim.engine import SimulationResult

AXIS_NAMES = ("x", "y", "z")


def formation_error(
    position_error: np.ndarray, velocity_error: np.ndarray | None = None
) -> np.ndarray:
    """E(t) = max_i || theta_i - m_i - c ||_2 over (time, ..., agent, axis) arrays (docs/theory.md §5).

    Parameters
    ----------
    position_error : array (..., agent, axis)
        x_i - m_ix - c_x.
    velocity_error : array (..., agent, axis), optional
        v_i - m_iv - c_v; without it, the position-only variant.
    """
    squared = (position_error**2).sum(axis=-1)
    if velocity_error is not None:
        squared = squared + (velocity_error**2).sum(axis=-1)
    return np.sqrt(squared.max(axis=-1))


def assemble(
    result: SimulationResult,
    formation: Formation,
    K1: np.ndarray,
    K2: np.ndarray,
    left_vector: np.ndarray | None,
    initial_position: np.ndarray,
    initial_velocity: np.ndarray,
    attrs: Mapping[str, Any] | None = None,
    topology: Topology | None = None,
) -> xr.Dataset:
    """Build the result Dataset of one run (no batch axis).

    Parameters
    ----------
    result : SimulationResult
    formation : Formation
    K1, K2 : arrays (2,)
    left_vector : array (agent,) or None
        u1~, for the predicted centre; None without a spanning tree (centre and E are NaN).
    initial_position, initial_velocity : arrays (agent, axis)
        theta(0), for the predicted centre.
    attrs : mapping, optional
        Extra global attributes (scenario name and text, version).
    topology : Topology, optional
        The graph before any event: with the run's events, the centre restarted at each, E(t)
        over the vehicles in the fleet, and the live graph (:func:`_event_variables`).
    """
    import xarray as xr

    t = result.times
    n_agents, n_axes = result.position.shape[-2:]
    f = formation.evaluate(t)
    cx, cv = _centre(
        result, formation, K1, left_vector, initial_position, initial_velocity, topology
    )
    if left_vector is None:
        left_vector = np.full(n_agents, np.nan)
    ex, ev = _errors(result, f, cx, cv)
    dims3 = ("time", "agent", "axis")
    ds = xr.Dataset(
        {
            "position": (dims3, result.position, _meta("m", "position (earth frame)")),
            "velocity": (dims3, result.velocity, _meta("m s-1", "velocity (earth frame)")),
            "control": (dims3, result.control, _meta("m s-2", "commanded acceleration u (Eq. 14)")),
            "formation_position": (dims3, f.position, _meta("m", "formation offset m_x")),
            "formation_velocity": (dims3, f.velocity, _meta("m s-1", "formation offset m_v")),
            "center_position": (
                ("time", "axis"),
                cx,
                _meta("m", "formation centre c_x (Lemma 5, predicted)"),
            ),
            "center_velocity": (
                ("time", "axis"),
                cv,
                _meta("m s-1", "formation centre c_v (Lemma 5, predicted)"),
            ),
            "formation_error": (
                "time",
                formation_error(ex, ev),
                _meta("1", "formation error E(t), positions and velocities"),
            ),
            "formation_error_position": (
                "time",
                formation_error(ex),
                _meta("m", "formation error E(t), positions only"),
            ),
            "left_eigenvector": (
                "agent",
                np.asarray(left_vector, float),
                _meta("1", "u1~, left null vector of L"),
            ),
        },
        coords={
            "time": ("time", t, _meta("s", "time")),
            "agent": ("agent", np.arange(1, n_agents + 1), _meta("1", "agent number")),
            "axis": ("axis", list(AXIS_NAMES[:n_axes]), {"long_name": "axis"}),
        },
        attrs={
            "K1": np.asarray(K1, float),
            "K2": np.asarray(K2, float),
            "integrator": result.integrator,
            "dt": result.dt,
            "output_dt": result.output_dt,
            "duration": result.duration,
            "partial": int(result.partial),
            "partial_reason": result.reason,
            "Conventions": "CF-1.8",
            **dict(attrs or {}),
        },
    )
    for name, (dims, values, meta) in result.extra.items():
        ds[name] = (dims, values, meta)
    if result.edge_pairs is not None:  # who hears whom, for the graph figure
        ds = ds.assign_coords(
            edge_receiver=("edge", result.edge_pairs[:, 0], _meta("1", "receiving agent")),
            edge_sender=("edge", result.edge_pairs[:, 1], _meta("1", "sending agent")),
        )
    if result.events is not None and topology is not None:
        _event_variables(ds, result, topology)
    if "dof" in ds.dims:
        names = ["surge", "sway", "yaw"][: ds.sizes["dof"]]
        ds = ds.assign_coords(dof=("dof", names, {"long_name": "degree of freedom"}))
    return ds


def _centre(
    result: SimulationResult,
    formation: Formation,
    K1: np.ndarray,
    left_vector: np.ndarray | None,
    initial_position: np.ndarray,
    initial_velocity: np.ndarray,
    topology: Topology | None,
) -> tuple[np.ndarray, np.ndarray]:
    """The predicted centre: Lemma 5 from theta(0), or restarted at each event.

    NaN without a spanning tree (no u1~).
    """
    t = result.times
    if left_vector is None:
        nan = np.full((t.size, result.position.shape[-1]), np.nan)
        return nan, nan
    if result.events is None or topology is None:
        return formation_center(t, initial_position, initial_velocity, formation, K1, left_vector)
    starts = [(0.0, initial_position, initial_velocity), *result.event_states]
    return piecewise_centre(t, formation, K1, topology, result.events, starts)


def _errors(
    result: SimulationResult, f: FormationState, cx: np.ndarray, cv: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """theta_i - m_i - c per agent; zero for a vehicle lost (its samples are NaN)."""
    ex = result.position - f.position - cx[:, None, :]
    ev = result.velocity - f.velocity - cv[:, None, :]
    if result.events is not None:
        gone = result.events.lost_at(result.times, ex.shape[-2])[..., None]
        ex, ev = np.where(gone, 0.0, ex), np.where(gone, 0.0, ev)
    return ex, ev


def _event_variables(ds: xr.Dataset, result: SimulationResult, topology: Topology) -> None:
    """The live links, the vehicles in the fleet and each piece's u1~, for a run with events.

    The centre is Lemma 5 restarted at each event
    (:func:`shoal.certify.event_centre.piecewise_centre`).
    """
    events = result.events
    assert events is not None and result.edge_live is not None
    n_agents = ds.sizes["agent"]
    ds["edge_live"] = (("time", "edge"), result.edge_live, _meta("1", "the link is live"))
    ds["in_fleet"] = (
        ("time", "agent"),
        ~events.lost_at(ds["time"].values, n_agents),
        _meta("1", "the vehicle is in the fleet (not lost)"),
    )
    weights = [
        np.full(n_agents, np.nan) if w is None else w for w in piece_weights(topology, events)
    ]
    ds["piece_left_eigenvector"] = (
        ("piece", "agent"),
        np.stack(weights),
        _meta("1", "u1~ of the graph after each event (NaN: no spanning tree)"),
    )
    ds.coords["piece_start"] = (
        "piece",
        np.append(0.0, events.times),
        _meta("s", "when the piece's graph comes into force"),
    )
    ds.attrs["events"] = "; ".join(e.describe() for e in events.events)


def _meta(units: str, long_name: str) -> dict[str, str]:
    return {"units": units, "long_name": long_name}
