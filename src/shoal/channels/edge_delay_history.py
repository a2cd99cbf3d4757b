"""The past of every sender, read at a different time on every edge (and in every run).

A constant uniform delay reads every sender at one past time
(:class:`shoal.channels.delay.DelayHistory`). Per-edge delays, and propagation delays
that follow the distance between the vehicles, read edge e at t - tau_e (per run, since
the distances differ between runs). The step ends are kept in growing arrays and each edge
interpolates its sender (and, for ``relative`` information, its receiver) by the same cubic
through the four nearest step ends, vectorised over edges and runs. Before t = 0 a
receiver holds the errors at t = 0.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from shoal.channels.delay_history import HISTORY_POINTS, grown


class EdgeDelayHistory:
    """Step ends of the errors (and the last positions), read per edge at past times.

    Parameters
    ----------
    ex, ev : numpy.ndarray
        The errors at t = 0, (..., agent, axis).
    position : numpy.ndarray, optional
        The positions at t = 0 (for propagation delays).
    keep_positions : bool
        Keep the positions of every step end too (propagation delays read them).
    """

    def __init__(
        self,
        ex: np.ndarray,
        ev: np.ndarray,
        position: np.ndarray | None = None,
        keep_positions: bool = False,
    ) -> None:
        self.shape = ex.shape
        self.runs = int(np.prod(ex.shape[:-2], dtype=np.int64))
        capacity = 256
        self.times = np.empty(capacity)
        self.x = np.empty((capacity, self.runs, *ex.shape[-2:]))
        self.v = np.empty_like(self.x)
        self.p = np.empty_like(self.x) if keep_positions and position is not None else None
        self.count = 0
        self._append(0.0, ex, ev, position)

    def _append(self, t: float, ex: np.ndarray, ev: np.ndarray, position: Any) -> None:
        if self.count == self.times.size:
            size = 2 * self.times.size
            self.times, self.x, self.v = (grown(a, size) for a in (self.times, self.x, self.v))
            if self.p is not None:
                self.p = grown(self.p, size)
        self.times[self.count] = t
        self.x[self.count] = ex.reshape(self.x.shape[1:])
        self.v[self.count] = ev.reshape(self.v.shape[1:])
        if self.p is not None and position is not None:
            self.p[self.count] = position.reshape(self.p.shape[1:])
        self.count += 1

    def position_before(self, t: float) -> np.ndarray | None:
        """The positions at the last step end strictly before ``t`` (at t = 0: the initial).

        The command at an output time, formed after the run, reads the same positions as
        the RK4 stage that ended there did.

        Parameters
        ----------
        t : float
            A time (s).
        """
        if self.p is None:
            return None
        k = max(int(np.searchsorted(self.times[: self.count], t, side="left")) - 1, 0)
        return self.p[k].reshape(self.shape)

    def add(
        self,
        t: float,
        ex: np.ndarray,
        ev: np.ndarray,
        position: np.ndarray | None = None,
        velocity: np.ndarray | None = None,
    ) -> None:
        """Remember the errors at a step end, and the positions there.

        Parameters
        ----------
        t : float
            The step end (s).
        ex, ev : numpy.ndarray
            The errors there, (..., agent, axis).
        position, velocity : numpy.ndarray, optional
            The vehicles' states there (the positions set the propagation delays).
        """
        self._append(t, ex, ev, position)

    def at(self, when: np.ndarray, agents: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each edge's agent's errors at its own past time.

        Parameters
        ----------
        when : numpy.ndarray
            Times (s), (..., edge): the batch's leading axes (or none) and one per edge.
        agents : numpy.ndarray
            The agent read on each edge, (edge,).

        Returns
        -------
        ex, ev : numpy.ndarray
            (..., edge, axis) each, with the batch's leading axes.
        """
        lead = self.shape[:-2]
        n_edges = agents.size
        s = np.broadcast_to(np.asarray(when, dtype=float), (*lead, n_edges))
        s = s.reshape(self.runs, n_edges)
        times = self.times[: self.count]
        nodes = min(HISTORY_POINTS, self.count)
        k = np.searchsorted(times, s, side="right") - 1
        lo = np.clip(k - 1, 0, self.count - nodes)
        index = lo[..., None] + np.arange(nodes)  # (runs, edge, nodes)
        t_nodes = times[index]
        weights = np.ones(index.shape)
        for a in range(nodes):
            for b in range(nodes):
                if a != b:
                    weights[..., a] *= (s - t_nodes[..., b]) / (t_nodes[..., a] - t_nodes[..., b])
        before = s <= 0.0  # the constant initial history
        weights = np.where(before[..., None], np.eye(nodes)[0], weights)
        index = np.where(before[..., None], 0, index)
        run = np.arange(self.runs)[:, None, None]
        agent = agents[None, :, None]
        ex = np.einsum("rek,reka->rea", weights, self.x[index, run, agent])
        ev = np.einsum("rek,reka->rea", weights, self.v[index, run, agent])
        out_shape = (*lead, n_edges, self.shape[-1])
        return ex.reshape(out_shape), ev.reshape(out_shape)
