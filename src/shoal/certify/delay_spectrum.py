"""The rightmost characteristic roots of the protocol over a constant delay, at any hold.

Over a constant delay tau the formation errors obey a linear delay equation
e'(t) = M0 e(t) + M1(tau) e(t - tau) (see :mod:`shoal.certify.delay_margin` for M0 and M1 of each
information model). With the zero-order hold M1 is constant and the crossing equations of
:mod:`shoal.certify.delay_margin` give the margin in closed form. The first-order hold sends
h_x = e_x(t - tau) + tau e_v(t - tau): the delayed term is M1 (I (x) T_tau) with
T_tau = [[1, tau], [0, 1]], whose coefficients depend on the delay, so those equations no
longer apply. This module computes the roots themselves:

1. **Collocation.** The delay equation is the abstract ODE u' = A u on the functions over
   [-tau, 0]; A's matrix on the Chebyshev points theta_k = tau (cos(k pi / M) - 1) / 2
   (k = 0..M) has the derivative (the Chebyshev differentiation matrix) in its rows k >= 1,
   and the equation itself, M0 u(0) + M1 u(-tau), in its row 0 (Breda, Maset and
   Vermiglio's pseudospectral method). Its eigenvalues converge to the rightmost roots
   exponentially in M.
2. **Newton.** Each candidate near the right of the spectrum is refined on the exact
   characteristic equation det(s I - M0 - M1 e^{-s tau}) = 0, by Newton's method on the
   determinant (the step -1 / tr(Delta(s)^-1 Delta'(s))), so the roots reported are roots
   of the true equation to rounding, whatever M.

The margin is then the smallest delay at which the rightmost root reaches the imaginary
axis: the rightmost real part is scanned over a grid of delays and the first sign change
refined by Brent's method. Tests hold this route against the closed-form margin of the
zero-order hold and against simulation at 0.95 and 1.05 of each first-order margin.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.optimize

from shoal.certify.cost import SCAN_SECONDS, DelaySystem, describe_cost, evaluation_seconds
from shoal.certify.delay_roots import COLLOCATION_POINTS, continued_roots, rightmost_roots
from shoal.certify.links import Hold, Information
from shoal.certify.theory import center_matrix
from shoal.errors import WorkBoundError

#: Delays of the scan for the first crossing, per doubling of its range.
SCAN_POINTS = 160
#: Scan delays per block: the roots are continued by Newton's method from delay to delay
#: inside a block and computed whole (collocation, then Newton) at its last delay.
SCAN_BLOCK = 8
#: The scan's range doubles from its start up to this many times before it gives up.
SCAN_DOUBLINGS = 8
#: Evaluations counted for the margin's refinement (Brent's method to 1e-12, the crossing's
#: frequency, the two ends of the scan).
FIXED_EVALUATIONS = 45
#: Most agents for the roots of the first-order hold (a mode is a 2 x 2 delay equation,
#: about 0.1 s each for the scan).
SPECTRUM_MODES = 100

#: A system: the delay gives (M0, M1) of e' = M0 e + M1 e(t - tau).


def delay_systems(
    K1: Sequence[float],
    K2: Sequence[float],
    laplacian: np.ndarray,
    information: Information,
    hold: Hold,
    whole_system_agents: int,
) -> tuple[list[DelaySystem], str] | None:
    """The delay equations of the protocol over a constant delay.

    With the zero-order hold T_tau is the identity below. ``relative``: one 2 x 2 system
    per non-zero Laplacian eigenvalue lambda, M0 = A, M1 = -lambda G T_tau. ``messages`` on
    equal in-degrees d: one per non-zero lambda with mu = d - lambda, M0 = A - d G,
    M1 = mu G T_tau, and the consensus mode, the centre's, with M0 = A - d G and
    M1 = d G T_tau, when the centre's modes decay (an oscillating or growing centre is
    left to the centre's note). ``messages`` otherwise: the whole system
    M0 = I (x) A - D (x) G, M1 = (W (x) G)(I (x) T_tau), when the graph has at most
    ``whole_system_agents`` agents and the centre's modes (which that system holds) decay.
    Returns the systems and the method's name, or None.

    Parameters
    ----------
    K1, K2 : two numbers each
        The gains.
    laplacian : numpy.ndarray
        L (receiver rows), dense (N, N).
    information : Information
        ``messages`` or ``relative``.
    hold : Hold
        ``zero-order`` or ``first-order``.
    whole_system_agents : int
        The largest fleet of the whole-system route.
    """
    A = center_matrix(K1)
    G = np.array([[0.0, 0.0], [float(K2[0]), float(K2[1])]])

    extrapolates = hold == Hold.FIRST_ORDER

    def held(tau: float) -> np.ndarray:  # T_tau
        return np.array([[1.0, tau if extrapolates else 0.0], [0.0, 1.0]])

    L = np.asarray(laplacian, dtype=float)
    degree = np.diag(L)
    centre_decays = bool(np.all(np.linalg.eigvals(A).real < 0))
    eigenvalues = np.linalg.eigvals(L)
    nonzero = eigenvalues[np.abs(eigenvalues) > 1e-9 * max(1.0, float(np.abs(eigenvalues).max()))]
    if information == Information.RELATIVE:
        systems = [
            (lambda tau, lam=lam: (A.astype(complex), -lam * G @ held(tau))) for lam in nonzero
        ]
        return systems, "per-mode"
    if np.ptp(degree) <= 1e-12 * max(1.0, float(degree.max())):
        d = float(degree[0])
        systems = [
            (lambda tau, mu=d - lam: ((A - d * G).astype(complex), mu * G @ held(tau)))
            for lam in nonzero
        ]
        if centre_decays:  # the consensus mode is delayed too; it must not cross
            systems.append(consensus_system(K1, K2, d, hold))
        return systems, "per-mode"
    if L.shape[0] > whole_system_agents or not centre_decays:
        return None  # the whole system holds the centre's modes: they must decay
    M0 = np.kron(np.eye(L.shape[0]), A) - np.kron(np.diag(degree), G)
    weights = np.diag(degree) - L
    return [lambda tau: (M0, np.kron(weights, G @ held(tau)))], "whole-system"


def consensus_system(
    K1: Sequence[float], K2: Sequence[float], degree: float, hold: Hold
) -> DelaySystem:
    """The consensus (centre) mode of ``messages`` on equal in-degrees ``degree``.

    M0 = A - d G and M1 = d G T_tau: its roots at tau = 0 are the centre modes of K1.

    Parameters
    ----------
    K1, K2 : two numbers each
        The gains.
    degree : float
        The common in-degree d.
    hold : Hold
        ``zero-order`` or ``first-order``.
    """
    A = center_matrix(K1).astype(complex)
    G = np.array([[0.0, 0.0], [float(K2[0]), float(K2[1])]])
    extrapolates = hold == Hold.FIRST_ORDER

    def system(tau: float) -> tuple[np.ndarray, np.ndarray]:
        held = np.array([[1.0, tau if extrapolates else 0.0], [0.0, 1.0]])
        return A - degree * G, degree * G @ held

    return system


def rightmost_real_part(systems: Sequence[DelaySystem], tau: float) -> float:
    """The largest real part of any root of any of ``systems`` at delay ``tau`` (1/s).

    Parameters
    ----------
    systems : sequence of callables
        tau -> (M0, M1).
    tau : float
        The delay (s).
    """
    return _largest_real_part(_roots_of(systems, tau))


def _roots_of(systems: Sequence[DelaySystem], tau: float) -> list[np.ndarray]:
    """Each system's rightmost roots at ``tau`` (:func:`rightmost_roots`), rightmost first."""
    return [rightmost_roots(*system(tau), tau) for system in systems]


def _largest_real_part(roots: Sequence[np.ndarray]) -> float:
    """The largest real part over the systems' roots, each list rightmost first."""
    return max(float(r[0].real) for r in roots)


@dataclass(frozen=True)
class SpectrumMargin:
    """The first-order hold's margin from the roots themselves.

    Attributes
    ----------
    margin : float or None
        The smallest delay (s) at which the rightmost root reaches the imaginary axis;
        None when the scan up to ``scanned`` found none.
    scanned : float
        The longest delay scanned (s).
    rightmost : float
        The rightmost real part at the channel's delay (1/s): stable when negative.
    crossing_frequency : float or None
        |w| of the root on the axis at the margin (rad/s).
    bounded : bool
        Whether the scan stopped short of its SCAN_DOUBLINGS for its time bound.
    """

    margin: float | None
    scanned: float
    rightmost: float
    crossing_frequency: float | None
    bounded: bool = False


def spectrum_margin(
    systems: Sequence[DelaySystem],
    delay: float,
    start: float = 0.0,
    seconds: float = SCAN_SECONDS,
) -> SpectrumMargin:
    """The margin and the rightmost real part at ``delay``.

    The margin is the first delay at which the rightmost root reaches the axis. The scan
    starts from ``start``, a delay below which stability is known (0, or the proven age
    bound), over [start, start + max(2 delay, 1 s)], and doubles its range up to
    :data:`SCAN_DOUBLINGS` times; within a range it samples :data:`SCAN_POINTS` delays
    and refines the first sign change by Brent's method. Its evaluations are counted
    first (:mod:`shoal.certify.cost`): it doubles only as often as ``seconds`` allows, and
    when not even one range fits it is refused.

    Parameters
    ----------
    systems : sequence of callables
        tau -> (M0, M1), stable at every delay below ``start``.
    delay : float
        The channel's delay (s).
    start : float
        The scan's first delay (s).
    seconds : float
        The scan's time bound (s).

    Raises
    ------
    WorkBoundError
        When one range of the scan would take longer than ``seconds``.
    """
    each = evaluation_seconds(systems, COLLOCATION_POINTS)
    ranges = int((seconds / each - FIXED_EVALUATIONS) // SCAN_POINTS)
    if ranges < 1:
        needed = each * (SCAN_POINTS + FIXED_EVALUATIONS)
        raise WorkBoundError(
            f"the roots' scan needs about {needed:.3g} s ({SCAN_POINTS + FIXED_EVALUATIONS} "
            f"evaluations of {describe_cost(systems, COLLOCATION_POINTS)}), more than its "
            f"bound of {seconds:g} s"
        )
    doublings = min(SCAN_DOUBLINGS, ranges - 1)

    def rightmost(tau: float) -> float:
        return rightmost_real_part(systems, tau)

    at_delay = rightmost(delay)
    scan = _ScanRoots(systems)
    low, high = start, start + max(2.0 * delay, 1.0)
    previous = scan.whole(start)
    for _ in range(doublings + 1):
        grid = np.linspace(low, high, SCAN_POINTS + 1)[1:]
        last = low
        for first in range(0, SCAN_POINTS, SCAN_BLOCK):
            block = [float(tau) for tau in grid[first : first + SCAN_BLOCK]]
            for tau, value in zip(block, scan.block(block), strict=True):
                if previous < 0.0 <= value:
                    margin = scipy.optimize.brentq(rightmost, last, tau, xtol=1e-12)
                    frequency = max(
                        (r[0] for r in _roots_of(systems, margin)), key=lambda s: s.real
                    ).imag
                    return SpectrumMargin(float(margin), tau, at_delay, abs(float(frequency)))
                previous, last = value, tau
        low, high = high, start + 2.0 * (high - start)
    return SpectrumMargin(None, float(low), at_delay, None, doublings < SCAN_DOUBLINGS)


class _ScanRoots:
    """The rightmost real part along the scan, the roots carried from delay to delay.

    :meth:`block` gives the rightmost real part at a block of delays with a fraction of
    the eigenvalue problems of :func:`rightmost_real_part` at each: inside a block the roots
    are continued by Newton's method from the previous delay's (each a root of the exact
    equation, so the value is at most the true rightmost real part); at the block's last
    delay they are computed whole. Only a quiet block is left continued: every continued
    value negative, the whole value at its end negative and equal to the continued one there
    (no root came in from outside the carried ones). Any other block is computed whole at
    every delay, so a sign change is always bracketed by whole values, as a scan of whole
    values at every delay brackets it.
    """

    def __init__(self, systems: Sequence[DelaySystem]) -> None:
        self.systems = systems
        self.roots: list[np.ndarray] = []

    def whole(self, tau: float) -> float:
        self.roots = _roots_of(self.systems, tau)
        return _largest_real_part(self.roots)

    def continued(self, tau: float) -> float:
        """The carried roots' largest real part (+inf when a system lost them all)."""
        roots = [
            continued_roots(*system(tau), tau, previous)
            for system, previous in zip(self.systems, self.roots, strict=True)
        ]
        if any(r.size == 0 for r in roots):
            return math.inf  # never quiet: the block is computed whole
        self.roots = roots
        return _largest_real_part(roots)

    def block(self, delays: list[float]) -> list[float]:
        continued = [self.continued(tau) for tau in delays]
        end = self.whole(delays[-1])
        quiet = (
            all(value < 0.0 for value in continued)
            and end < 0.0
            and abs(continued[-1] - end) <= 1e-9 * (1.0 + abs(end))
        )
        if quiet:
            return [*continued[:-1], end]
        kept = self.roots
        values = [self.whole(tau) for tau in delays[:-1]]
        self.roots = kept
        return [*values, end]


def center_modes_with_delay(
    K1: Sequence[float],
    K2: Sequence[float],
    degree: float,
    delay: float,
    hold: Hold = Hold.ZERO_ORDER,
) -> np.ndarray:
    """The centre's two rightmost modes under ``messages`` with in-degree ``degree``.

    The consensus mode's equation s^2 - k12 s - k11 + d (k22 s + k21) - d e^{-s tau}
    (k22' s + k21) = 0, with k22' = k22 (zero-order hold) or k22 + tau k21 (first-order:
    the sent position extrapolated over the delay), has the centre modes of K1 at
    tau = 0. Its roots come from the root finder of the delay margins
    (:func:`shoal.certify.delay_spectrum.rightmost_roots`: collocation, then Newton's method on the
    exact equation), so a root that a continuation from tau = 0 would never reach (one
    coming in from the left half-plane's far side) is found, and two roots that have met on
    the real axis and parted are two roots, not one found twice.

    Parameters
    ----------
    K1, K2 : two numbers each
        The gains.
    degree : float
        The common in-degree d.
    delay : float
        The channel's delay (s).
    hold : Hold
        ``zero-order`` or ``first-order``.

    Returns
    -------
    numpy.ndarray
        The two rightmost distinct roots (complex), rightmost first.
    """
    M0, M1 = consensus_system(K1, K2, degree, hold)(delay)
    roots = rightmost_roots(M0, M1, delay)
    distinct: list[complex] = []
    for r in roots:
        if all(abs(r - q) > 1e-8 * (1.0 + abs(r)) for q in distinct):
            distinct.append(complex(r))
    return np.array(distinct[:2], dtype=complex)
