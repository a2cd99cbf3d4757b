"""A formation given by a Python function (for notebooks and libraries, never files)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from shoal.formation.base import FormationState


@dataclass(frozen=True, eq=False)
class CallableFormation:
    """A formation given by a Python function (for notebooks and libraries, never files).

    Parameters
    ----------
    function : callable
        ``function(t)`` with ``t`` an array (T,) returns ``(m_x, m_v, m_v')``, each shaped
        (T, N, n). It may accept a keyword ``reference`` (the piece's reference times).
    n_agents, dimension : int
        N and n.
    breakpoint_times : sequence of float
        Times where m_v' jumps (none by default).
    """

    function: Callable[..., tuple[Any, Any, Any]]
    n_agents: int
    dimension: int
    breakpoint_times: tuple[float, ...] = ()

    def evaluate(self, t: Any, reference: Any = None) -> FormationState:
        """m_x, m_v, m_v' at ``t``; see :class:`Formation`.

        Parameters
        ----------
        t : float or array_like
            Time (s) or times shaped (T,).
        reference : array_like, optional
            A time inside the smooth piece to evaluate, shaped like ``t``: switches take
            their sign there (right-continuous at ``t`` without it).
        """
        t_arr = np.asarray(t, dtype=float)
        tt = np.atleast_1d(t_arr)
        try:
            out = self.function(
                tt, reference=None if reference is None else np.atleast_1d(reference)
            )
        except TypeError:
            out = self.function(tt)
        shape = (tt.size, self.n_agents, self.dimension)
        arrays = [np.broadcast_to(np.asarray(a, dtype=float), shape) for a in out]
        if t_arr.ndim == 0:
            arrays = [a[0] for a in arrays]
        return FormationState(*arrays)

    def breakpoints(self, t0: float, t1: float) -> np.ndarray:
        """The given breakpoint times inside (t0, t1).

        Parameters
        ----------
        t0, t1 : float
            The open interval of time searched (s).
        """
        b = np.asarray(sorted(self.breakpoint_times), dtype=float)
        return b[(b > t0) & (b < t1)]
