"""A batch of formations, one per run of a batched simulation.

A :class:`FormationBatch` is itself a :class:`~shoal.formation.Formation` whose values carry
a leading batch axis: (..., batch, agent, axis). Its members must switch at the same times,
because the runs of a batch share one step grid (a breakpoint of one run inserted into
another's grid would change that run's steps, and so its result beyond 1e-12).

The compiled RK4 loop reads formation values as stage tables
(:mod:`shoal.sim.stage_tables`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from shoal.errors import ArgumentError
from shoal.formation.base import Formation, FormationState
from shoal.formation.core import ExpressionFormation
from shoal.formation.separable import SeparableFormation, separate


@dataclass(frozen=True, eq=False)
class FormationBatch:
    """The formations of the runs of a batch (same agent count, axes and breakpoints).

    Parameters
    ----------
    members : sequence of Formation
        One per run.
    """

    members: tuple[Formation, ...]

    def __post_init__(self) -> None:
        if not self.members:
            raise ArgumentError("a formation batch needs at least one member")
        first = self.members[0]
        for k, f in enumerate(self.members):
            if (f.n_agents, f.dimension) != (first.n_agents, first.dimension):
                raise ArgumentError(
                    f"formation batch member {k} has {f.n_agents} agents on {f.dimension} "
                    f"axes, member 0 {first.n_agents} on {first.dimension}"
                )

    @property
    def n_agents(self) -> int:
        """N, shared by every member."""
        return self.members[0].n_agents

    @property
    def dimension(self) -> int:
        """Number of axes, shared by every member."""
        return self.members[0].dimension

    def evaluate(self, t: Any, reference: Any = None) -> FormationState:
        """m_x, m_v, m_v' of every member, shaped (T, batch, agent, axis) or (batch, ...).

        A formation shared by several members is evaluated once.

        Parameters
        ----------
        t : float or array_like
            Time or times (s).
        reference : array_like, optional
            A time inside the smooth piece to evaluate, shaped like ``t``: switches take
            their sign there (right-continuous at ``t`` without it).
        """
        unique, index = unique_members(self.members)
        states = [f.evaluate(t, reference) for f in unique]
        axis = 0 if np.ndim(t) == 0 else 1
        return FormationState(
            *(
                np.take(np.stack([getattr(s, part) for s in states], axis=axis), index, axis=axis)
                for part in ("position", "velocity", "acceleration")
            )
        )

    def breakpoints(self, t0: float, t1: float) -> np.ndarray:
        """The members' common breakpoints; ValueError if any member switches elsewhere.

        Parameters
        ----------
        t0, t1 : float
            The open interval of time searched (s).
        """
        first = self.members[0].breakpoints(t0, t1)
        for k, f in enumerate(self.members[1:], start=1):
            bp = f.breakpoints(t0, t1)
            if bp.shape != first.shape or np.abs(bp - first).max(initial=0.0) > 1e-9:
                raise ArgumentError(
                    f"formation batch member {k} switches at other times than member 0; "
                    "runs whose formations switch differently cannot share a batch"
                )
        return first


def members(formation: Formation) -> tuple[Formation, ...]:
    """The per-run formations: the batch's members, or the one shared formation.

    Parameters
    ----------
    formation : Formation
        A formation or a :class:`FormationBatch`.
    """
    return formation.members if isinstance(formation, FormationBatch) else (formation,)


def separable_form(formation: Formation) -> SeparableFormation | None:
    """The separable form of an expression formation, computed once and cached.

    Parameters
    ----------
    formation : Formation
        Any formation; only expression formations have a separable form.
    """
    if not isinstance(formation, ExpressionFormation):
        return None
    if "separable" not in formation._cache:
        formation._cache["separable"] = separate(formation)
    return formation._cache["separable"]


def unique_members(forms: Sequence[Formation]) -> tuple[list[Formation], np.ndarray]:
    """The distinct formation objects of a batch and, per member, its index among them.

    Parameters
    ----------
    forms : sequence of Formation
        The per-run formations, possibly repeating one object.
    """
    position: dict[int, int] = {}
    unique: list[Formation] = []
    index = np.empty(len(forms), dtype=np.int64)
    for k, f in enumerate(forms):
        if id(f) not in position:
            position[id(f)] = len(unique)
            unique.append(f)
        index[k] = position[id(f)]
    return unique, index


def as_formation(formations: Formation | Sequence[Formation]) -> Formation:
    """One formation, or a batch of several.

    A batch whose members are all one formation object is that formation (shared by the
    runs, evaluated once per time).

    Parameters
    ----------
    formations : Formation or sequence of Formation
        One formation, or one per run.
    """
    if isinstance(formations, Sequence):
        forms = tuple(formations)
        if forms and all(f is forms[0] for f in forms):
            return forms[0]
        return FormationBatch(forms)
    return formations


#: Floats of formation values evaluated at once by :func:`weighted_sums` (about 32 MB).
SUM_BUDGET = 4_000_000


def weighted_sums(
    formation: Formation, weights: np.ndarray, t: np.ndarray, reference: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """sum_i w_i m_ix, sum_i w_i m_iv and sum_i w_i m_iv' at times ``t``, each (T, axis).

    From the separable form when there is one (O(basis) per time, whatever the fleet
    size), else by direct evaluation in blocks of times that bound the memory.

    Parameters
    ----------
    formation : Formation
        The formation (or batch) summed over its agents.
    weights : numpy.ndarray
        Per-agent weights w_i, shaped (agent,) (u1~ for the centre).
    t : numpy.ndarray
        Times (s), shaped (T,).
    reference : numpy.ndarray, optional
        A time inside the smooth piece to evaluate, shaped like ``t``: switches take their
        sign there (right-continuous at ``t`` without it).
    """
    t = np.asarray(t, dtype=float)
    w = np.asarray(weights, dtype=float)
    sep = separable_form(formation)
    if sep is not None:
        # (axis, component, q) coefficients of the weighted sum, times the basis
        summed = np.einsum("i,iacq->acq", w, sep.coefficients)
        values = np.einsum("acq,tq->tca", summed, sep.basis(t))
        return values[:, 0], values[:, 1], values[:, 2]
    block = max(1, SUM_BUDGET // (3 * formation.n_agents * formation.dimension))
    parts = []
    for lo in range(0, t.size, block):
        ref = None if reference is None else reference[lo : lo + block]
        f = formation.evaluate(t[lo : lo + block], ref)
        parts.append(
            np.stack(
                [np.einsum("j,tjk->tk", w, v) for v in (f.position, f.velocity, f.acceleration)]
            )
        )
    values = np.concatenate(parts, axis=1) if parts else np.zeros((3, 0, formation.dimension))
    return values[0], values[1], values[2]
