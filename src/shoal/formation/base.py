"""What every formation is: the Formation protocol and its state.

A formation gives, at any times, each agent's position, velocity and acceleration offsets
(:class:`FormationState`); :class:`Formation` is the contract the design, the centre
function and the engine read, whatever built it (expressions, a shape, a Python callable).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class FormationState:
    """m_x, m_v and m_v' of every agent at one or more times.

    Attributes
    ----------
    position, velocity, acceleration : numpy.ndarray
        Shaped (..., agent, axis): m_x, m_v and d/dt m_v.
    """

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


@runtime_checkable
class Formation(Protocol):
    """What the simulator and the theory need of a formation."""

    n_agents: int
    dimension: int

    def evaluate(self, t: Any, reference: Any = None) -> FormationState:
        """m_x, m_v, m_v' at times ``t`` (scalar -> (agent, axis); (T,) -> (T, agent, axis)).

        ``reference`` (same shape as ``t``) is a time inside the smooth piece to evaluate:
        discontinuous parts take their value there.

        Parameters
        ----------
        t : float or array_like
            Time (s) or times shaped (T,).
        reference : array_like, optional
            A time inside the smooth piece to evaluate, shaped like ``t``: switches take
            their sign there (right-continuous at ``t`` without it).
        """
        ...

    def breakpoints(self, t0: float, t1: float) -> np.ndarray:
        """Sorted times in the open interval (t0, t1) where m_v' may jump.

        Parameters
        ----------
        t0, t1 : float
            The open interval of time searched (s).
        """
        ...
