"""The formation centre of a fleet whose graph changes: Lemma 5 restarted at each event.

Between two events the graph is fixed, so the centre of that piece is Lemma 5's with the
piece's own u1~ (:meth:`shoal.certify.resilience.ReducedGraph.centre_weights`, zero for the
vehicles lost) started from the fleet's state at the piece's start: theta(0) for the first,
the state the run reached at the event time for the others (docs/resilience.md). A piece
without a spanning tree has no centre (NaN).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from shoal.certify.center import formation_center
from shoal.certify.resilience import reduced_graph
from shoal.formation import Formation
from shoal.graph.events import FleetEvents
from shoal.graph.topology import Topology


def piece_weights(topology: Topology, events: FleetEvents) -> list[np.ndarray | None]:
    """u1~ of each piece's graph (N,), or None where the piece has no spanning tree.

    Parameters
    ----------
    topology : Topology
        Receiver-row weights, before any event.
    events : FleetEvents
    """
    return [
        reduced_graph(topology, piece.lost, piece.cut).centre_weights() for piece in events.pieces()
    ]


def piecewise_centre(
    t: np.ndarray,
    formation: Formation,
    K1: np.ndarray,
    topology: Topology,
    events: FleetEvents,
    starts: Sequence[tuple[float, np.ndarray, np.ndarray]],
) -> tuple[np.ndarray, np.ndarray]:
    """c(t) piece by piece: (time, ..., axis) position and velocity.

    Parameters
    ----------
    t : numpy.ndarray
        Sample times (s), non-decreasing, from 0.
    formation : Formation
    K1 : numpy.ndarray
    topology : Topology
        Before any event.
    events : FleetEvents
    starts : sequence of (time, position, velocity)
        The fleet's state at t = 0 and at each event time reached, (..., agent, axis).
        A piece that the run did not reach (it stopped) gets no samples.
    """
    t = np.asarray(t, dtype=float)
    weights = piece_weights(topology, events)
    bounds = np.append(events.times, np.inf)
    batch = starts[0][1].shape[:-2]
    n_axes = starts[0][1].shape[-1]
    cx = np.full((t.size, *batch, n_axes), np.nan)
    cv = np.full_like(cx, np.nan)
    for k, (start, position, velocity) in enumerate(starts):
        at = (t >= start - 1e-9) & (t < bounds[k] - 1e-9)  # right-continuous at an event
        if weights[k] is None or not at.any():
            continue
        cx[at], cv[at] = formation_center(
            np.maximum(t[at], start), position, velocity, formation, K1, weights[k], start=start
        )
    return cx, cv
