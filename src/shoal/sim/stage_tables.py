"""The formation as the compiled RK4 loop reads it: values at each step's three stage times.

:func:`stage_values` gives the formation at the start, midpoint and end of each step of a
block: as a separable form (coefficients and time-basis values) when every member of the
batch has the same basis, else as a table of values.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shoal.formation import Formation
from shoal.formation.batch import members, separable_form, unique_members


@dataclass(frozen=True)
class StageValues:
    """The formation at the start, midpoint and end of each step of a block.

    Either ``tabular`` with ``table`` (step, stage, batch, agent, axis, component), or
    separable with ``coefficients`` (batch, agent, axis, component, q) and ``basis``
    (step, stage, batch, q); components are m_x, m_v, m_v'. The unused arrays are empty.

    Attributes
    ----------
    tabular : bool
        Which form is used.
    table : numpy.ndarray
        (step, stage, batch, agent, axis, component), or empty.
    coefficients : numpy.ndarray
        (batch, agent, axis, component, q), or empty.
    basis : numpy.ndarray
        (step, stage, batch, q), or empty.
    """

    tabular: bool
    table: np.ndarray
    coefficients: np.ndarray
    basis: np.ndarray

    def last_end(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """m_x, m_v, m_v' at the end of the block's last step, (batch, agent, axis) each.

        The values the compiled loop's last stage reads (the midpoint's switches), so a
        channel's history taking the fleet there needs no evaluation of its own.
        """
        if self.tabular:
            end = self.table[-1, 2]
        else:
            end = np.einsum("biacq,bq->biac", self.coefficients, self.basis[-1, 2])
        return end[..., 0], end[..., 1], end[..., 2]


def stage_values(
    formation: Formation, starts: np.ndarray, mids: np.ndarray, ends: np.ndarray
) -> StageValues:
    """Formation values at each step's start, midpoint and end, with the midpoint's switches.

    Parameters
    ----------
    formation : Formation
        The formation (or a batch).
    starts, mids, ends : numpy.ndarray
        Each step's start, midpoint and end times (s), (K,) each.
    """
    forms = members(formation)
    separable = [separable_form(f) for f in forms]
    times = np.stack([starts, mids, ends], axis=1)  # (step, stage)
    if all(s is not None for s in separable) and all(
        s.basis_exprs == separable[0].basis_exprs for s in separable
    ):
        basis = separable[0].basis(times.ravel()).reshape((*times.shape, 1, -1))
        coefficients = np.ascontiguousarray(np.stack([s.coefficients for s in separable]))
        return StageValues(False, _EMPTY_TABLE, coefficients, np.ascontiguousarray(basis))
    reference = np.repeat(mids, 3)
    unique, index = unique_members(forms)
    tables = []
    for f in unique:
        v = f.evaluate(times.ravel(), reference)
        table = np.stack([v.position, v.velocity, v.acceleration], axis=-1)
        tables.append(table.reshape((*times.shape, *table.shape[1:])))
    table = np.ascontiguousarray(np.take(np.stack(tables, axis=2), index, axis=2))
    return StageValues(True, table, _EMPTY_COEFFICIENTS, _EMPTY_BASIS)


def stage_table_size(formation: Formation) -> int:
    """Floats per step in a tabular block (3 stage times x members x agents x axes x 3).

    Parameters
    ----------
    formation : Formation
        The formation (or a batch).
    """
    return 9 * len(members(formation)) * formation.n_agents * formation.dimension


_EMPTY_TABLE = np.zeros((0, 3, 1, 0, 0, 3))
_EMPTY_COEFFICIENTS = np.zeros((1, 0, 0, 3, 0))
_EMPTY_BASIS = np.zeros((0, 3, 1, 0))
