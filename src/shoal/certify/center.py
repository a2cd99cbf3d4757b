"""The formation centre c(t) of Lemma 5, as corrected (its explicit form, per axis).

c(t) is the u1~-weighted mean of theta_i - m_i: the point the whole fleet's formation
moves with. It is propagated from theta(0) by the centre's dynamics A and the formation's
own motion, interval by interval, without simulating the fleet.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np
import scipy.linalg as sla

from shoal.certify.theory import center_matrix
from shoal.errors import ScenarioError
from shoal.formation.base import Formation
from shoal.formation.batch import weighted_sums

#: Gauss-Legendre nodes per quadrature interval of the centre integral.
CENTER_GAUSS_NODES = 8
#: Longest quadrature interval of the centre integral (s).
CENTER_MAX_INTERVAL = 0.1


def _affine_prefix_scan(matrices: np.ndarray, offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Compose the affine maps y -> y M_k^T + c_k for k = 0..K-1 (Hillis-Steele scan).

    Parameters
    ----------
    matrices : array (K, 2, 2)
        M_k.
    offsets : array (K, ..., 2)
        c_k (any middle axes, e.g. the formation's axes).

    Returns
    -------
    through, offset : arrays (K, 2, 2) and (K, ..., 2)
        The map y0 -> y_{k+1} of the recursion y_{k+1} = y_k M_k^T + c_k is
        y0 -> y0 through_k^T + offset_k.
    """
    through = matrices.copy()
    offset = offsets.copy()
    step = 1
    while step < through.shape[0]:
        # composing the map ending at k - step, then the one ending at k:
        # y (M_k M_j)^T + c_j M_k^T + c_k
        later = through[step:]
        offset[step:] = offset[step:] + np.einsum("k...d,ked->k...e", offset[:-step], later)
        through[step:] = np.einsum("kab,kbc->kac", later, through[:-step])
        step *= 2
    return through, offset


def formation_center(
    t: np.ndarray,
    initial_position: np.ndarray,
    initial_velocity: np.ndarray,
    formation: Formation,
    K1: Sequence[float],
    left_vector: np.ndarray,
    start: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """The formation centre c(t) by the corrected Lemma 5 (docs/theory.md §5), per axis.

        c(t) = e^{At} (u^T (x) I_2) theta(0) +
               int_0^t e^{A(t-s)} B2 u^T (m_v'(s) - k11 m_x(s) - k12 m_v(s)) ds -
               (u^T (x) I_2) m(t)

    with u = u1~ (``left_vector``). The integral is propagated interval by interval,
    y(b) = e^{A(b-a)} y(a) + int_a^b e^{A(b-s)} B2 f(s) ds, with Gauss-Legendre quadrature
    (:data:`CENTER_GAUSS_NODES` nodes, intervals at most :data:`CENTER_MAX_INTERVAL` s) on
    intervals split at the formation's breakpoints, each evaluated with its own piece's
    switch values. Never uses e^{-As}, which overflows for a stable A.

    Parameters
    ----------
    t : array (T,)
        Non-negative, non-decreasing times (s).
    initial_position, initial_velocity : arrays (..., N, n)
        theta(0); leading batch axes give a centre per run (the formation part is shared).
    formation : Formation
    K1 : two numbers
    left_vector : array (N,)
        u1~ of the Laplacian (u1~^T L = 0, u1~^T 1 = 1).
    start : float
        The time theta is given at (s): Lemma 5 restarted there, with t - start for t and
        the integral from ``start`` (the centre of a graph that changed at that time, with
        the new graph's u1~ and the fleet's state then: docs/resilience.md).

    Returns
    -------
    center_position, center_velocity : arrays (T, ..., n)
    """
    t = np.atleast_1d(np.asarray(t, dtype=float))
    if t.size == 0:
        return np.empty((0, formation.dimension)), np.empty((0, formation.dimension))
    if t[0] < start or np.any(np.diff(t) < 0):
        raise ScenarioError("time", f"centre times must be at least {start:g} s and non-decreasing")
    u = np.asarray(left_vector, dtype=float)
    x0 = np.einsum("j,...jk->...k", u, np.asarray(initial_position, dtype=float))
    v0 = np.einsum("j,...jk->...k", u, np.asarray(initial_velocity, dtype=float))
    batch = np.broadcast_shapes(x0.shape, v0.shape)[:-1]
    grid, through, offset, index, mean_x, mean_v = _propagator(t, formation, K1, u, start)
    n_axes = formation.dimension
    y = np.empty((grid.size, *batch, n_axes, 2))
    y[0, ..., 0], y[0, ..., 1] = x0, v0
    if grid.size > 1:
        # y0 S^T written as its two terms (the einsum's own sums, in its order: the same
        # bits, four times faster on a batch)
        lead = (grid.size - 1, *(1,) * len(batch), 1, 2)
        free = y[0][None, ..., 0, None] * through[:, :, 0].reshape(lead) + y[0][
            None, ..., 1, None
        ] * through[:, :, 1].reshape(lead)
        y[1:] = free + offset.reshape((grid.size - 1, *(1,) * len(batch), n_axes, 2))
    shape = (t.size, *(1,) * len(batch), n_axes)
    cx = y[index, ..., 0] - mean_x.reshape(shape)
    cv = y[index, ..., 1] - mean_v.reshape(shape)
    return cx, cv


#: Propagators kept per process: a sweep's chunks share their formation, K1 and times.
_PROPAGATORS: dict[tuple, tuple] = {}
_PROPAGATOR_LIMIT = 16


def _propagator(
    t: np.ndarray, formation: Formation, K1: Sequence[float], u: np.ndarray, start: float
) -> tuple:
    """What :func:`formation_center` needs besides theta(0), kept per process.

    (grid, through, offset, index, mean_x, mean_v): the quadrature grid, the composed maps
    y0 -> y[k+1] (their matrices and offsets), each time's place on the grid and the
    u-weighted formation at the times. Keyed by the formation's identity (held with the
    value), K1, u, the times and the start.
    """
    key = (id(formation), tuple(np.asarray(K1, float)), u.tobytes(), t.tobytes(), start)
    kept = _PROPAGATORS.get(key)
    if kept is not None and kept[0] is formation:
        return kept[1]
    A = center_matrix(K1)  # [[0, 1], [k11, k12]], checked
    k11, k12 = A[1]
    t_end = float(t[-1])
    knots = np.unique(np.concatenate([[start], t, formation.breakpoints(start, t_end)]))
    # split long intervals so the quadrature stays at machine precision
    pieces = []
    for a, b in itertools.pairwise(knots):
        m = max(1, int(np.ceil((b - a) / CENTER_MAX_INTERVAL)))
        pieces.append(np.linspace(a, b, m + 1)[:-1])
    grid = np.append(np.concatenate(pieces), t_end) if pieces else np.array([0.0])
    lo, hi = grid[:-1], grid[1:]
    n_axes = formation.dimension
    through = np.empty((0, 2, 2))
    offset = np.empty((0, n_axes, 2))
    if lo.size:
        nodes, weights = np.polynomial.legendre.leggauss(CENTER_GAUSS_NODES)
        half = 0.5 * (hi - lo)
        mid = 0.5 * (hi + lo)
        s = mid[:, None] + half[:, None] * nodes[None, :]
        ux, uv, ua = weighted_sums(formation, u, s.ravel(), np.repeat(mid, CENTER_GAUSS_NODES))
        forcing = (ua - k11 * ux - k12 * uv).reshape(lo.size, CENTER_GAUSS_NODES, n_axes)
        # e^{A (b - s)} B2 at every node: the second column of the matrix exponential
        kernel = sla.expm(A[None, :, :] * (hi[:, None] - s).ravel()[:, None, None])[:, :, 1]
        kernel = kernel.reshape(lo.size, CENTER_GAUSS_NODES, 2)
        increments = np.einsum(
            "q,kq,kqd,kqa->kad", weights, np.broadcast_to(half[:, None], s.shape), kernel, forcing
        )
        steps = sla.expm(A[None, :, :] * (hi - lo)[:, None, None])
        # y[k+1] = y[k] S_k^T + b_k for every k at once: the composed maps y0 -> y[k+1]
        # by a prefix scan, in log2(K) vectorised steps (no per-interval matrix product,
        # whose BLAS calls fight other processes for the cores)
        through, offset = _affine_prefix_scan(steps, increments)
    index = np.minimum(np.searchsorted(grid, t), grid.size - 1)
    mean_x, mean_v, _ = weighted_sums(formation, u, t)
    value = (grid, through, offset, index, mean_x, mean_v)
    if len(_PROPAGATORS) >= _PROPAGATOR_LIMIT:
        _PROPAGATORS.clear()
    _PROPAGATORS[key] = (formation, value)
    return value
