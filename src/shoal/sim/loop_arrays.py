"""The arrays the compiled RK4 loop reads and writes, grouped as four named tuples.

The formation's stage tables, the protocol's arrays, the vehicle's parameters and forcing,
and the outputs: plain numpy arrays (batch, agent, ...), built by :mod:`shoal.sim.rk4` and
passed whole to the loop of :mod:`shoal.sim.compiled_rk4`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class FormationTables(NamedTuple):
    """The formation at each step's start, midpoint and end (see :func:`shoal.sim.compiled_rk4.formation_agent`).

    Attributes
    ----------
    table : numpy.ndarray
        Tabular values (step, stage, batch, agent, axis, component), or empty.
    coefficients : numpy.ndarray
        Separable coefficients (batch, agent, axis, component, q), or empty.
    basis : numpy.ndarray
        Separable basis values (step, stage, batch, q), or empty.
    tabular : bool
        Which of the two forms is used.
    """

    table: np.ndarray
    coefficients: np.ndarray
    basis: np.ndarray
    tabular: bool


class ProtocolArrays(NamedTuple):
    """Receiver-row edges and the gains.

    Receiver i's edges are ``indptr[i]:indptr[i + 1]``; edge e reads the held values at
    ``held_index[e]`` (its sender for a channel that holds one value per sender, e itself
    for one that holds one per edge); per-run ``weights``, ``k1``, ``k2``.

    Attributes
    ----------
    indptr : (N + 1,) int
        Receiver i's edges are ``indptr[i]:indptr[i + 1]``.
    held_index : (E,) int
        Where edge e reads its held values.
    weights : (1 or B, E)
        w_ij per edge.
    k1, k2 : (1 or B, 2)
        [k11, k12] and [k21, k22].
    """

    indptr: np.ndarray
    held_index: np.ndarray
    weights: np.ndarray
    k1: np.ndarray
    k2: np.ndarray


class VehicleArrays(NamedTuple):
    """The vehicle's ``parameters`` (1 or B, P) and ``forcing`` (1 or B, K, 3, F).

    Attributes
    ----------
    parameters : (1 or B, P)
        The vehicle's parameters.
    forcing : (1 or B, K, 3, F)
        External forcing per step and stage.
    """

    parameters: np.ndarray
    forcing: np.ndarray


class Outputs(NamedTuple):
    """Where a block's saved states go, and each run's divergence time.

    ``states`` (n_saves, B, N, W) receive the saved states; ``ends`` (K,) are the step end
    times; ``diverged_time`` (B,) is NaN for a live run.

    Attributes
    ----------
    states : (n_saves, B, N, W)
        Receive the saved states.
    ends : (K,)
        The step end times (s).
    diverged_time : (B,)
        NaN for a live run, else when it diverged (s).
    """

    states: np.ndarray
    ends: np.ndarray
    diverged_time: np.ndarray
