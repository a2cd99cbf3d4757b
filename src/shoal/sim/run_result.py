"""What a run of the engine returns: the output-time states and what produced them."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from shoal.graph.events import FleetEvents


@dataclass(frozen=True)
class SimulationResult:
    """Output-time states of a run and what produced them.

    Attributes
    ----------
    times : numpy.ndarray
        Output times reached (s).
    position, velocity : numpy.ndarray
        Earth-frame outer-loop states, (time, ..., agent, axis).
    control : numpy.ndarray
        The protocol's u at the output times (right-continuous in the formation).
    extra : dict
        Variables the vehicle model adds (``name: (dims, values, attrs)``), e.g. heading.
    states : tuple of numpy.ndarray
        The vehicle model's full state at the output times.
    partial : bool
        True when the run stopped early; ``reason`` says why.
    reason : str
    integrator : str
    dt, output_dt, duration : float
    diverged_time : numpy.ndarray or None
        Per run of a batch, when its state diverged (NaN for runs that did not); see
        :class:`shoal.sim.trajectory.Trajectory`.
    edge_pairs : numpy.ndarray or None
        (edge, 2): each edge's receiver and sender, numbered from 1 (the ``edge``
        dimension of channel outputs).
    safety_counts : numpy.ndarray or None
        With a safety filter, per run (..., 3): the steps whose QP was infeasible somewhere,
        those where some vehicle had more pair rows than it keeps, and those with a pair of
        two infeasible vehicles that no neighbour covered.
    events : FleetEvents or None
        The run's fleet events (None without).
    event_states : tuple of (float, numpy.ndarray, numpy.ndarray)
        At each distinct event time reached: the time and the outer loop's position and
        velocity (..., agent, axis) there, before any vehicle's samples are masked.
    edge_live : numpy.ndarray or None
        With events, (time, ..., edge) True where the link is live at the output time.
    """

    times: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    control: np.ndarray
    states: tuple[np.ndarray, ...]
    partial: bool
    reason: str
    integrator: str
    dt: float
    output_dt: float
    duration: float
    extra: dict[str, tuple] = field(default_factory=dict)
    diverged_time: np.ndarray | None = None
    edge_pairs: np.ndarray | None = None
    safety_counts: np.ndarray | None = None
    events: FleetEvents | None = None
    event_states: tuple[tuple[float, np.ndarray, np.ndarray], ...] = ()
    edge_live: np.ndarray | None = None
