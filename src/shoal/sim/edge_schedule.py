"""The edge weights of a run whose graph changes at event times (docs/resilience.md).

Also what a run with events records: the live links, and NaN for a vehicle that has left.

A lost vehicle's links (to and from it) and a cut link weigh zero from the event on; a
restored link weighs its own weight again. The protocol (Eq. 14) reads the weights it is
given, so zero weights are all a change of graph is: every channel keeps deciding what a
receiver holds, and what it holds over a dead link is multiplied by zero. The integrators
end a step (and a compiled block) on every event time and call :meth:`EdgeSchedule.change`
there, so a step never straddles two graphs.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from shoal.errors import ScenarioError
from shoal.graph.events import FleetEvents
from shoal.sim.protocol import EdgeList
from shoal.sim.safety import Safety

#: Two times closer than this (s) are one knot (as :func:`shoal.sim.trajectory.step_grid`).
KNOT_TOLERANCE = 1e-9


@dataclass(frozen=True, eq=False)
class EdgeSchedule:
    """Per-run edge weights from t = 0 and after each event time.

    Attributes
    ----------
    times : numpy.ndarray
        The distinct event times (s), increasing.
    pieces : numpy.ndarray
        (piece, runs, edge): the weights of each piece (piece 0 from t = 0).
    live : numpy.ndarray
        (runs, edge), C-contiguous: the weights the loop reads now, changed in place.
    current : numpy.ndarray
        (1,) int: the piece ``live`` holds.
    snapshots : list of (float, numpy.ndarray, numpy.ndarray)
        The outer-loop position and velocity (..., agent, axis) at each event time reached,
        as the integrator ended a step there (for the centre restarted at the event).
    """

    times: np.ndarray
    pieces: np.ndarray
    live: np.ndarray
    current: np.ndarray = field(default_factory=lambda: np.zeros(1, dtype=np.int64))
    snapshots: list[tuple[float, np.ndarray, np.ndarray]] = field(default_factory=list)

    @classmethod
    def build(
        cls, events: FleetEvents, edges: EdgeList, weights: np.ndarray | None
    ) -> EdgeSchedule:
        """The schedule of ``events`` over the edge list.

        Parameters
        ----------
        events : FleetEvents
        edges : EdgeList
            Receiver-row edges.
        weights : numpy.ndarray or None
            Per-run weights (runs, edge); the edge list's own when None.
        """
        base = edges.weights[None, :] if weights is None else np.asarray(weights, dtype=float)
        pieces = []
        for piece in events.pieces():
            alive = np.ones(edges.senders.size, dtype=bool)
            for vehicle in piece.lost:
                alive &= (edges.senders != vehicle) & (edges.receivers != vehicle)
            for sender, receiver in piece.cut:
                alive &= ~((edges.senders == sender) & (edges.receivers == receiver))
            pieces.append(base * alive)
        stacked = np.stack(pieces)
        return cls(events.times, stacked, np.ascontiguousarray(stacked[0].copy()))

    def piece_at(self, t: float) -> int:
        """The piece in force just after time ``t`` (right-continuous).

        Parameters
        ----------
        t : float
            The time (s).
        """
        return int(np.searchsorted(self.times, t + KNOT_TOLERANCE, side="right"))

    def change(self, piece: int, t: float, position: np.ndarray, velocity: np.ndarray) -> None:
        """Make ``piece`` (:meth:`piece_at` a step's end) the live weights, and keep the state.

        Parameters
        ----------
        piece : int
            The piece in force after ``t``, not the one :attr:`live` holds.
        t : float
            The time the step just taken ended (s).
        position, velocity : numpy.ndarray
            The outer loop's state there, (..., agent, axis).
        """
        self.live[:] = self.pieces[piece]
        self.current[0] = piece
        self.snapshots.append((float(t), np.array(position), np.array(velocity)))

    def output_pieces(self, times: np.ndarray) -> np.ndarray:
        """Each output time's piece (right-continuous: an event's own time is after it).

        Parameters
        ----------
        times : numpy.ndarray
        """
        return np.searchsorted(self.times, np.asarray(times) + KNOT_TOLERANCE, side="right")


def schedule_of(
    events: FleetEvents | None,
    edges: EdgeList,
    weights: np.ndarray | None,
    duration: float,
    safety: Safety | None,
) -> EdgeSchedule | None:
    """The graph's schedule of weights over the run (None without events).

    Parameters
    ----------
    events : FleetEvents or None
    edges : EdgeList
    weights : numpy.ndarray or None
        Per-run weights (runs, edge); the edge list's own when None.
    duration : float
        The run (s): every event must fall inside it.
    safety : Safety or None
        The run's filter: a lost vehicle with one is refused.

    Raises
    ------
    ScenarioError
        Naming ``events[k]``.
    """
    if events is None:
        return None
    if not isinstance(events, FleetEvents):
        raise ScenarioError("events", f"expected shoal FleetEvents, got {type(events).__name__}")
    if not events.events and not events.start_cut:
        return None
    for k, event in enumerate(events.events):
        named = [event.vehicle] if event.kind == "lose" else list(event.link)
        if not 0.0 < event.time < duration or not all(0 <= v < edges.n_agents for v in named):
            raise ScenarioError(f"events[{k}]", f"{event.describe()}: not in this run or fleet")
        if event.kind == "lose" and safety is not None:
            raise ScenarioError(
                f"events[{k}]",
                "a lost vehicle with the safety filter: where it goes is not modelled (the "
                "filter would keep sensing it); cut links instead",
            )
    return EdgeSchedule.build(events, edges, weights)


def edge_live(schedule: EdgeSchedule, times: np.ndarray, batch: tuple[int, ...]) -> np.ndarray:
    """(time, ..., edge) whether each link is live at each output time.

    Parameters
    ----------
    schedule : EdgeSchedule
    times : numpy.ndarray
        Output times (s).
    batch : tuple of int
        The batch's axes.
    """
    live = schedule.pieces[schedule.output_pieces(times)] > 0  # (time, runs or 1, edge)
    return np.broadcast_to(live, (times.size, int(np.prod(batch)) or 1, live.shape[-1])).reshape(
        (times.size, *batch, live.shape[-1])
    )


def extra_without_lost(entry: tuple, gone: np.ndarray) -> tuple:
    """A declared variable with NaN where a vehicle has left (float, per time and agent).

    Parameters
    ----------
    entry : tuple
        (dims, values, attrs) as a vehicle or channel declares it.
    gone : numpy.ndarray
        (time, agent) True where the vehicle has left.
    """
    dims, values, attrs = entry
    values = np.asarray(values)
    if not dims or dims[0] != "time" or "agent" not in dims or values.dtype.kind != "f":
        return entry
    axis = dims.index("agent")
    shape = [1] * values.ndim
    shape[0], shape[axis] = gone.shape
    return dims, np.where(gone.reshape(shape), np.nan, values), attrs


def without_lost(values: np.ndarray, gone: np.ndarray) -> np.ndarray:
    """NaN where a vehicle has left the fleet.

    Parameters
    ----------
    values : numpy.ndarray
        (time, ..., agent, axis).
    gone : numpy.ndarray
        (time, agent) True where the vehicle has left.
    """
    shape = (gone.shape[0], *(1,) * (values.ndim - 3), gone.shape[1], 1)
    return np.where(gone.reshape(shape), np.nan, values)
