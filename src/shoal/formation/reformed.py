"""Formations that change with the fleet: re-formed after a loss, or read for some agents only.

:class:`ReformedFormation` is a formation whose remaining agents take another formation's
slots from a time on (the shape for N - 1, respaced, after a vehicle is lost:
docs/resilience.md); the agents it does not name keep the formation they had. The change is
a breakpoint, so the integrators land on it and each step sees one piece.
:class:`AgentSubset` reads a formation for some of its agents (the vehicles a reduced graph
keeps), renumbered in their order.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from shoal.formation.base import Formation, FormationState


@dataclass(frozen=True, eq=False)
class ReformedFormation:
    """``base``, with ``agents`` taking ``formation``'s slots from ``start`` on, piece by piece.

    Parameters
    ----------
    base : Formation
        The formation from t = 0.
    pieces : tuple of (float, Formation, tuple of int)
        In time order: from ``start``, agent ``agents[k]`` (0-based in ``base``) takes slot k
        of ``formation`` (which has ``len(agents)`` agents and ``base``'s axes).
    """

    base: Formation
    pieces: tuple[tuple[float, Formation, tuple[int, ...]], ...]

    @property
    def n_agents(self) -> int:
        """N, the base's."""
        return self.base.n_agents

    @property
    def dimension(self) -> int:
        """The axes, the base's."""
        return self.base.dimension

    def evaluate(self, t: Any, reference: Any = None) -> FormationState:
        """m_x, m_v, m_v' at ``t``; see :class:`~shoal.formation.base.Formation`.

        A piece is in force where the reference time (``t`` without one) has reached its
        start: right-continuous at the change, and a step that ends on it keeps the piece
        before.

        Parameters
        ----------
        t : float or array_like
        reference : array_like, optional
        """
        t_arr = np.asarray(t, dtype=float)
        tt = np.atleast_1d(t_arr)
        ref = tt if reference is None else np.atleast_1d(np.asarray(reference, dtype=float))
        out = self.base.evaluate(tt, None if reference is None else ref)
        parts = [np.array(a, dtype=float) for a in (out.position, out.velocity, out.acceleration)]
        for start, formation, agents in self.pieces:
            at = ref >= start
            if not at.any():
                continue
            piece = formation.evaluate(tt[at], ref[at])
            index = np.asarray(agents, dtype=np.int64)
            for whole, new in zip(
                parts, (piece.position, piece.velocity, piece.acceleration), strict=True
            ):
                rows = whole[at]
                rows[:, index, :] = new
                whole[at] = rows
        if t_arr.ndim == 0:
            parts = [a[0] for a in parts]
        return FormationState(*parts)

    def breakpoints(self, t0: float, t1: float) -> np.ndarray:
        """The base's and the pieces' breakpoints, and each piece's start, inside (t0, t1).

        Parameters
        ----------
        t0, t1 : float
        """
        times = [self.base.breakpoints(t0, t1)]
        for start, formation, _ in self.pieces:
            if t0 < start < t1:
                times.append(np.array([start]))
            times.append(formation.breakpoints(max(t0, start), t1))
        return np.unique(np.concatenate(times))


@dataclass(frozen=True, eq=False)
class AgentSubset:
    """``formation`` read for ``agents`` only, renumbered 0..M-1 in their order.

    Parameters
    ----------
    formation : Formation
        The whole fleet's.
    agents : tuple of int
        The agents kept (0-based).
    """

    formation: Formation
    agents: tuple[int, ...]

    @property
    def n_agents(self) -> int:
        """M."""
        return len(self.agents)

    @property
    def dimension(self) -> int:
        """The formation's axes."""
        return self.formation.dimension

    def evaluate(self, t: Any, reference: Any = None) -> FormationState:
        """The formation's values for the agents kept.

        Parameters
        ----------
        t : float or array_like
        reference : array_like, optional
        """
        out = self.formation.evaluate(t, reference)
        index = np.asarray(self.agents, dtype=np.int64)
        return FormationState(
            out.position[..., index, :],
            out.velocity[..., index, :],
            out.acceleration[..., index, :],
        )

    def breakpoints(self, t0: float, t1: float) -> np.ndarray:
        """The formation's.

        Parameters
        ----------
        t0, t1 : float
        """
        return self.formation.breakpoints(t0, t1)
