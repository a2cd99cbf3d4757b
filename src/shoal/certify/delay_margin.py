"""The delay margin of the formation protocol over links with one constant delay tau.

Per axis, with e_i = theta_i - m_i (position and velocity errors), A = [[0, 1], [k11, k12]]
and G = B2 K2 = [[0, 0], [k21, k22]], the protocol over a channel that delays what each
receiver holds by tau gives a linear delay equation:

- ``relative`` information (the receiver senses the relative state, delayed as a whole):
  e' = (I (x) A) e - (L (x) G) e(t - tau). It splits by the eigenvalues lambda of L into
  P(s) + Q(s) e^{-s tau} = 0 with P = s^2 - k12 s - k11 and Q = lambda (k22 s + k21); the
  consensus mode (lambda = 0) has no delay: the centre moves as without it.
- ``messages`` (a packet carries the sender's state; the receiver's own state is current):
  e' = (I (x) A - D (x) G) e + (W (x) G) e(t - tau), D the in-degrees, W the weights. When
  every in-degree is the same d it splits by the eigenvalues mu = d - lambda of W, with
  P = s^2 + (d k22 - k12) s + (d k21 - k11) and Q = -mu (k22 s + k21). The consensus mode
  (mu = d) now has a delay: the centre's own motion changes, and its crossings count in the
  margin like any other mode's (see :func:`shoal.certify.delay_spectrum.center_modes_with_delay`); the centre modes K1
  gives at no delay (which may oscillate) are the design's own, and only a crossing that
  changes their count in the right half-plane makes the design unstable.
  Otherwise the whole 2N-dimensional equation is analysed (:func:`_full_crossings`).

A root crosses the imaginary axis at s = j w exactly when |P(jw)| = |Q(jw)| (a quartic in
w) and e^{-j w tau} = -P/Q, which gives the delays tau_k = tau_0 + 2 pi k / |w| of every
crossing. The direction of a crossing, sign Re(ds/dtau), is the sign of
Re[-P'/(s P) + Q'/(s Q)] at s = j w, the same for every k. Stable at tau = 0 (Theorem 1),
the system is stable at tau exactly when the crossings below tau, counted with their
directions, sum to zero; the delay margin is the first crossing, and with no crossing at
all stability holds for every delay. Unstable without delay, the count starts from the
roots in the right half-plane at tau = 0 (a delay can stabilise: it then must cancel them).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.sparse as sp

from shoal.certify.links import Information
from shoal.certify.theory import center_matrix, center_modes

#: A quartic root is a real frequency when its imaginary part is below this (relative).
REAL_ROOT_TOLERANCE = 1e-7
#: A centre mode whose real part is within this of zero is on the imaginary axis (1/s).
MARGINAL_REAL_PART = 1e-9
#: A crossing delay within this share of its period of 0 is the root on the axis at tau = 0.
AXIS_PHASE_TOLERANCE = 1e-9
#: Most agents for the whole-system analysis of ``messages`` with unequal in-degrees (a
#: generalised eigenproblem of 8 N^2 unknowns: 1,152 at 12 agents, about 2 s).
FULL_SYSTEM_AGENTS = 12


@dataclass(frozen=True)
class Crossing:
    """A root on the imaginary axis at s = j ``frequency`` when the delay is ``delay``.

    Attributes
    ----------
    delay : float
        The first delay of this crossing (s); it repeats every 2 pi / |frequency|.
    frequency : float
        w (rad/s); negative for a complex mode's root in the lower half-plane.
    direction : int
        +1 when the root moves into the right half-plane as the delay grows, -1 out of it.
    mode : complex or None
        The Laplacian eigenvalue lambda of the crossing mode (None for the whole system).
    """

    delay: float
    frequency: float
    direction: int
    mode: complex | None


@dataclass(frozen=True)
class DelayMargin:
    """What is certified about the protocol over a constant uniform delay.

    Attributes
    ----------
    margin : float or None
        The smallest delay (s) at which a root reaches the imaginary axis; None when none
        ever does (stable for every delay).
    crossings : tuple of Crossing
        Every crossing frequency, with its first delay and direction.
    method : str
        ``per-mode`` (the equation split by eigenvalues) or ``whole-system``.
    unstable_at_zero : int
        Roots in the right half-plane without delay (0 when Theorem 1's test passes and the
        centre's modes do not grow; a delay may then only destabilise, else it may also
        stabilise).
    centre_unstable_at_zero : int
        Of those, the centre's own (``messages`` on equal in-degrees: the consensus mode's
        roots at no delay are the centre modes of K1, which the user chose): a delay keeps
        the design stable while the count stays at this number.
    """

    margin: float | None
    crossings: tuple[Crossing, ...]
    method: str
    unstable_at_zero: int = 0
    centre_unstable_at_zero: int = 0

    @property
    def delay_independent(self) -> bool:
        """Stable for every delay: no root ever reaches the imaginary axis."""
        return self.margin is None

    def unstable_roots(self, delay: float) -> int:
        """Roots in the right half-plane at ``delay`` (the crossings below it, with signs).

        Parameters
        ----------
        delay : float
            The channel's delay (s).
        """
        count = self.unstable_at_zero
        for c in self.crossings:
            period = 2.0 * math.pi / abs(c.frequency)
            if delay > c.delay:
                count += c.direction * (int((delay - c.delay) // period) + 1)
        return count

    def stable_at(self, delay: float) -> bool:
        """Whether every non-centre root is in the open left half-plane at ``delay``.

        Parameters
        ----------
        delay : float
            The channel's delay (s).
        """
        on_axis = any(
            abs(((delay - c.delay) / (2.0 * math.pi / abs(c.frequency))) % 1.0) < 1e-12
            for c in self.crossings
            if delay >= c.delay
        )
        return not on_axis and self.unstable_roots(delay) == self.centre_unstable_at_zero


def mode_crossings(p1: complex, p0: complex, q1: complex, q0: complex) -> list[Crossing]:
    """The imaginary-axis crossings of s^2 + p1 s + p0 + (q1 s + q0) e^{-s tau} = 0.

    Parameters
    ----------
    p1, p0, q1, q0 : complex
        The coefficients (complex for a complex Laplacian eigenvalue).

    Returns
    -------
    list of Crossing
        With ``mode`` None (the caller knows it).
    """
    # |P(jw)|^2 - |Q(jw)|^2, a quartic in w (not even: the coefficients may be complex)
    quartic = [
        1.0,
        2.0 * p1.imag,
        abs(p1) ** 2 - 2.0 * p0.real - abs(q1) ** 2,
        2.0 * ((p0 * np.conj(p1)).imag - (q0 * np.conj(q1)).imag),
        abs(p0) ** 2 - abs(q0) ** 2,
    ]
    out = []
    for root in np.roots(quartic):
        if abs(root.imag) > REAL_ROOT_TOLERANCE * (1.0 + abs(root)):
            continue
        w = float(root.real)
        s = 1j * w
        p, q = s * s + p1 * s + p0, q1 * s + q0
        if abs(w) < 1e-12 or abs(q) == 0.0:
            continue  # s = 0 is a root for every delay or none: Theorem 1 decides it
        z = -p / q  # = e^{-j w tau}, of modulus one here
        tau = (
            ((-np.angle(z)) % (2.0 * math.pi)) / w
            if w > 0
            else (np.angle(z) % (2.0 * math.pi)) / -w
        )
        slope = (-(2.0 * s + p1) / (s * p) + q1 / (s * q)).real
        out.append(Crossing(float(tau), w, 1 if slope > 0 else -1, None))
    return out


def delay_margin(
    K1: Sequence[float],
    K2: Sequence[float],
    laplacian: np.ndarray,
    eigenvalues: np.ndarray,
    information: Information,
    whole_system: bool = True,
) -> DelayMargin | None:
    """The crossings and the delay margin of the protocol over a uniform delay.

    Parameters
    ----------
    K1, K2 : two numbers each
        The gains.
    laplacian : numpy.ndarray or scipy.sparse array
        L (receiver rows), (N, N); only its diagonal is read unless the whole-system
        route runs (at most :data:`FULL_SYSTEM_AGENTS` agents, densified there).
    eigenvalues : numpy.ndarray
        The non-zero eigenvalues lambda_2..lambda_N of L.
    information : Information
        ``messages`` or ``relative`` (module docstring).
    whole_system : bool
        Whether ``messages`` on unequal in-degrees may take the whole-system route (a dense
        eigenproblem: about 1-4 s at 12 agents); when False it gives None there.

    Returns
    -------
    DelayMargin or None
        None when no route applies (``messages`` on unequal in-degrees with more than
        :data:`FULL_SYSTEM_AGENTS` agents, or with centre modes that are not stable).
    """
    degree = np.asarray(laplacian.diagonal(), dtype=float)  # dense or sparse L
    crossings: list[Crossing] = []
    unstable = 0
    centre_unstable = 0
    if information == Information.RELATIVE or np.ptp(degree) <= 1e-12 * max(1.0, degree.max()):
        d = float(degree[0]) if information == Information.MESSAGES else 0.0
        modes = np.asarray(eigenvalues, dtype=complex)
        if information == Information.MESSAGES:
            modes = np.concatenate([[0.0], modes])  # the consensus mode (mu = d) is delayed too
        for lam in modes:
            p1, p0, q1, q0 = _mode_coefficients(K1, K2, complex(lam), d, information)
            found = mode_crossings(p1, p0, q1, q0)
            roots_at_zero = np.roots([1.0, p1 + q1, p0 + q0])
            if lam == 0.0:
                # the centre's own modes: what K1 makes them at no delay is the design's
                # intent (they may oscillate or grow); a crossing changes their count
                found = _leaving_the_axis(found)
                centre_unstable = int(np.sum(roots_at_zero.real > MARGINAL_REAL_PART))
            else:
                unstable += int(np.sum(roots_at_zero.real > 0))
            crossings += [Crossing(c.delay, c.frequency, c.direction, complex(lam)) for c in found]
        method = "per-mode"
    else:
        if (
            not whole_system
            or laplacian.shape[0] > FULL_SYSTEM_AGENTS
            or not np.all(center_modes(K1).real < 0)
        ):
            return None
        dense = laplacian.toarray() if sp.issparse(laplacian) else np.asarray(laplacian)
        crossings = _full_crossings(K1, K2, dense)
        M0, M1 = message_matrices(K1, K2, dense)
        unstable = int(np.sum(np.linalg.eigvals(M0 + M1).real > 0))
        method = "whole-system"
    crossings.sort(key=lambda c: c.delay)
    margin = crossings[0].delay if crossings else None
    return DelayMargin(
        margin, tuple(crossings), method, unstable + centre_unstable, centre_unstable
    )


def _mode_coefficients(
    K1: Sequence[float], K2: Sequence[float], lam: complex, degree: float, information: Information
) -> tuple[complex, complex, complex, complex]:
    """p1, p0, q1, q0 of one Laplacian mode's s^2 + p1 s + p0 + (q1 s + q0) e^{-s tau}."""
    k11, k12 = (float(k) for k in K1)
    k21, k22 = (float(k) for k in K2)
    if information == Information.RELATIVE:
        return -k12 + 0j, -k11 + 0j, lam * k22, lam * k21
    mu = degree - lam
    return degree * k22 - k12 + 0j, degree * k21 - k11 + 0j, -mu * k22, -mu * k21


def _leaving_the_axis(found: list[Crossing]) -> list[Crossing]:
    """The centre mode's crossings, where a root on the axis at no delay starts at tau = 0.

    A centre mode on the imaginary axis without delay (an oscillating centre) is a crossing
    at tau = 0: into the right half-plane it is kept (the margin is 0), out of it its first
    crossing is the next one, a period later (the root leaving the axis changes no count).
    """
    out = []
    for c in found:
        period = 2.0 * math.pi / abs(c.frequency)
        phase = c.delay % period
        if min(phase, period - phase) <= AXIS_PHASE_TOLERANCE * period:
            c = Crossing(0.0 if c.direction > 0 else period, c.frequency, c.direction, c.mode)
        out.append(c)
    return out


def _full_crossings(
    K1: Sequence[float], K2: Sequence[float], laplacian: np.ndarray
) -> list[Crossing]:
    """Crossings of det(sI - M0 - e^{-s tau} M1) = 0 for ``messages`` on any graph.

    If j w is an eigenvalue of M0 + z M1 with |z| = 1, then -j w is one of M0 + M1 / z (the
    matrices are real), so (M0 + z M1) (+) (M0 + M1 / z) is singular; times z, the quadratic
    eigenproblem z^2 (M1 (x) I) + z (M0 (+) M0) + (I (x) M1) gives every candidate z
    exactly (Chen, Gu and Nett's construction), and the eigenvalues of M0 + z M1 on the
    imaginary axis give w.
    """
    M0, M1 = message_matrices(K1, K2, laplacian)
    n = M0.shape[0]
    eye = np.eye(n)
    A2, A1, A0 = np.kron(M1, eye), np.kron(M0, eye) + np.kron(eye, M0), np.kron(eye, M1)
    size = n * n
    left = np.block([[np.zeros((size, size)), np.eye(size)], [-A0, -A1]])
    right = np.block([[np.eye(size), np.zeros((size, size))], [np.zeros((size, size)), A2]])
    z_all = scipy.linalg.eigvals(left, right)
    z_all = z_all[np.isfinite(z_all)]
    out: list[Crossing] = []
    seen: list[tuple[float, float]] = []
    for z in z_all[np.abs(np.abs(z_all) - 1.0) < 1e-6]:
        z = z / abs(z)
        values, right_vectors = np.linalg.eig(M0 + z * M1)
        for k in np.flatnonzero(np.abs(values.real) < 1e-7 * (1.0 + np.abs(values))):
            w = float(values[k].imag)
            if abs(w) < 1e-9:
                continue
            tau = (
                ((-np.angle(z)) % (2.0 * math.pi)) / w
                if w > 0
                else (np.angle(z) % (2.0 * math.pi)) / -w
            )
            if any(
                abs(w - w0) < 1e-6 * (1 + abs(w)) and abs(tau - t0) < 1e-6 * (1 + tau)
                for w0, t0 in seen
            ):
                continue
            seen.append((w, tau))
            v = right_vectors[:, k]
            left_values, left_vectors = np.linalg.eig((M0 + z * M1).conj().T)
            u = left_vectors[:, int(np.argmin(np.abs(left_values - np.conj(values[k]))))]
            s = 1j * w
            inverse_rate = -(u.conj() @ v) / (s * z * (u.conj() @ (M1 @ v)))
            out.append(Crossing(float(tau), w, 1 if inverse_rate.real > 0 else -1, None))
    return out


def message_matrices(
    K1: Sequence[float], K2: Sequence[float], laplacian: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """M0 = I (x) A - D (x) G and M1 = W (x) G of ``messages``: e' = M0 e + M1 e(t - tau).

    Parameters
    ----------
    K1, K2 : two numbers each
        The gains.
    laplacian : numpy.ndarray
        L (receiver rows), dense (N, N).

    Returns
    -------
    M0, M1 : numpy.ndarray
        (2N, 2N) each, agent-major (agent i's position and velocity errors at 2i, 2i + 1).
    """
    degree = np.diag(np.diag(laplacian))
    G = np.array([[0.0, 0.0], [float(K2[0]), float(K2[1])]])
    M0 = np.kron(np.eye(laplacian.shape[0]), center_matrix(K1)) - np.kron(degree, G)
    return M0, np.kron(degree - laplacian, G)


def dense_edges(laplacian: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The edges of a dense Laplacian: receivers, senders and weights (receiver-row order).

    Parameters
    ----------
    laplacian : numpy.ndarray
        L (receiver rows), dense (N, N).
    """
    receivers, senders = np.nonzero(np.diag(np.diag(laplacian)) - laplacian)
    return receivers, senders, -laplacian[receivers, senders]
