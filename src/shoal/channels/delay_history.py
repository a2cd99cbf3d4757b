"""What a delayed receiver hears: the senders' errors at past step ends, interpolated.

The history of the constant-delay channel (:mod:`shoal.channels.delay`) and the
helpers the per-edge history (:mod:`shoal.channels.edge_delay_history`) shares with it: the
growing record, and the interpolation nodes around a past time (fourth order, so a
step must be at most a third of the delay).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from shoal.certify.links import Hold, Information

#: Step ends the interpolation reads (a cubic).
HISTORY_POINTS = 4
#: Steps per delay at least (the interpolation's four nodes must all be in the past).
STEPS_PER_DELAY = 3


def grown(array: np.ndarray, size: int) -> np.ndarray:
    """``array`` with room for ``size`` rows along its first axis (its rows kept in front).

    Parameters
    ----------
    array : numpy.ndarray
        Rows of a growing record.
    size : int
        The rows wanted, at least ``len(array)``.
    """
    out = np.empty((size, *array.shape[1:]), dtype=array.dtype)
    out[: len(array)] = array
    return out


class DelayHistory:
    """The senders' formation errors at past step ends, interpolated at any past time.

    The step ends are kept in arrays (``times``, and ``values`` (step end, 2, ..., agent,
    axis)) that grow by doubling, ``count`` of them filled; the compiled loop writes into
    the same arrays (:func:`~shoal.channels.delay.delay_record`).

    Parameters
    ----------
    ex, ev : numpy.ndarray
        The errors at t = 0, (..., agent, axis); they are also the history before it.
    """

    def __init__(self, ex: np.ndarray, ev: np.ndarray) -> None:
        self.first = (ex, ev)
        self.times = np.zeros(HISTORY_POINTS)
        self.values = np.empty((HISTORY_POINTS, 2, *np.broadcast_shapes(ex.shape, ev.shape)))
        self.values[0] = ex, ev
        self.count = np.ones(1, dtype=np.int64)  # an array: the compiled loop advances it

    def reserve(self, size: int) -> None:
        """Make room for ``size`` step ends in all.

        Parameters
        ----------
        size : int
            The step ends to hold (those kept so far included).
        """
        if size > self.times.size:
            self.times, self.values = grown(self.times, size), grown(self.values, size)

    def add(
        self,
        t: float,
        ex: np.ndarray,
        ev: np.ndarray,
        position: np.ndarray | None = None,
        velocity: np.ndarray | None = None,
    ) -> None:
        """Remember the errors at a step end.

        All of them are kept: the commands at the output times are formed from this
        history after the run (32 bytes per agent and axis per step).

        Parameters
        ----------
        t : float
            The step end (s).
        ex, ev : numpy.ndarray
            The errors there, (..., agent, axis).
        position, velocity : numpy.ndarray, optional
            The vehicles' states there (unused: a constant delay needs only the errors).
        """
        n = int(self.count[0])
        if n == self.times.size:
            self.reserve(2 * n)
        self.times[n] = t
        self.values[n] = ex, ev
        self.count[0] = n + 1

    def at(self, s: float) -> tuple[np.ndarray, np.ndarray]:
        """The errors at time ``s`` (s): the initial ones before 0, else the cubic.

        Parameters
        ----------
        s : float
            A past time (s), at most the last step end.
        """
        if s <= 0.0:
            return self.first
        lo, nodes, weights = cubic_nodes(self.times, int(self.count[0]), s)
        ex = ev = 0.0
        for q in range(nodes):
            ex = ex + weights[q] * self.values[lo + q, 0]
            ev = ev + weights[q] * self.values[lo + q, 1]
        return ex, ev  # type: ignore[return-value]

    def compiled_state(
        self, steps: int, edges: Any, delay: float, hold: Hold, information: Information
    ) -> tuple:
        """The arrays the compiled delay channel reads and writes.

        What :func:`~shoal.channels.delay.delay_heard` and
        :func:`~shoal.channels.delay.delay_record` take. Views of this history, with room for ``steps`` more step ends, runs flattened to
        one batch axis; then the delay, the hold and the model as numbers, the edges, and
        the buffers ``heard`` fills.

        Parameters
        ----------
        steps : int
            The steps of the run.
        edges : EdgeList
            The graph's edges.
        delay, hold, information : float, str, str
            The channel's delay (s), hold and information model.
        """
        self.reserve(int(self.count[0]) + steps)
        n_agents, n_axes = self.values.shape[-2:]
        values = self.values.reshape(self.times.size, 2, -1, n_agents, n_axes)
        n_batch = values.shape[2]
        flags = np.array(
            [
                delay,
                float(hold == Hold.FIRST_ORDER),
                float(information == Information.RELATIVE),
            ]
        )
        return (
            self.times,
            values,
            self.count,
            flags,
            edges.senders,
            edges.receivers,
            np.empty((2, n_batch, n_agents, n_axes)),
            np.empty((2, n_batch, edges.senders.size, n_axes)),
        )


@njit(cache=True, nogil=True)
def cubic_nodes(times, count, s):
    """The interpolation at past time s > 0: (first node, nodes, Lagrange weights).

    The nodes are the (up to) :data:`HISTORY_POINTS` step ends nearest s among the first
    ``count`` of ``times``, from the one before the last step end at or before s; the
    weights are the Lagrange basis at s, each a product in node order. The one
    implementation for the numpy history (:meth:`DelayHistory.at`) and the compiled
    :func:`delay_heard`.

    Parameters
    ----------
    times : (C,) array
        Step-end times, the first ``count`` filled.
    count : int
        The filled step ends.
    s : float
        The past time (s), > 0.
    """
    left, right = 0, count  # bisect_right over the filled step ends
    while left < right:
        middle = (left + right) // 2
        if s < times[middle]:
            right = middle
        else:
            left = middle + 1
    lo = min(max(left - 2, 0), max(count - HISTORY_POINTS, 0))
    nodes = min(HISTORY_POINTS, count - lo)
    weights = np.ones(HISTORY_POINTS)
    for q in range(nodes):
        for r in range(nodes):
            if r != q:
                weights[q] *= (s - times[lo + r]) / (times[lo + q] - times[lo + r])
    return lo, nodes, weights
