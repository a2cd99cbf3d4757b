"""The protocol over TDMA links: stability from the exact monodromy over one round.

Per axis, with e the formation errors (2N) and h the errors each sender last broadcast
(2N), the closed loop over broadcast slots is linear and periodic. Within a slot nothing is
received: e' = M0 e + M1 h, h' = 0, with M0 = I (x) A - D (x) G and M1 = W (x) G (the
receiver's own state is current; G = B2 K2). At the start of slot k its sender j = order[k]
broadcasts: h_j <- e_j, a jump J_j. With ``relative`` information h holds, per edge, the
relative errors e_j - e_i sensed in j's slot, e_i' = A e_i + G sum_j w_ij h_ij, and j's slot
sets h_ij <- e_j - e_i on each of its edges. Over one round the state maps by the monodromy

    M = Phi J_{order[N-1]} ... Phi J_{order[0]},   Phi = exp([[M0, M1], [0, 0]] T_s),

exactly (no discretisation: the flow between jumps is a matrix exponential).

Two of M's eigenvalues per axis continue the centre's modes (exp(s_c N T_s) for the modes
s_c of K1, which they equal as the slot tends to zero): they are picked as the eigenvalues
nearest those values, and the rest are the formation's shape. The shape converges when the
rest lie inside the unit circle; their largest modulus rho_shape gives the shape's worst
convergence rate -ln(rho_shape) / (N T_s). The centre pair's modulus says how the slots
change the centre's motion: with centre modes on the imaginary axis (a moving centre) it
leaves the unit circle, so the centre's oscillation decays or grows; its eigenvector's
disagreement part is the steady distortion the slots leave in the moving formation. The
verdict is stable when the shape converges and the slots do not make a centre grow that did
not grow over ideal links. With stable centre modes every error decays, at the rate of the
whole spectral radius.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from shoal.certify.links import Hold, Information
from shoal.certify.tdma_monodromy import round_monodromy
from shoal.certify.theory import center_modes

#: The slot scan for the first loss of stability grows the slot by this factor.
SCAN_FACTOR = 1.1
#: Shortest and longest slot (s) scanned.
SCAN_RANGE = (1e-3, 1e3)
#: Most agents for the scan (about 170 monodromies: 0.2 s at 12 agents, 15 s at 30).
SCAN_AGENTS = 12
#: The centre pair is followed from this slot (s) ...
TRACK_START = 1e-3
#: ... by steps of this factor.
TRACK_FACTOR = 1.05
#: Monodromies of the slot scan, counted for its bound (growth by SCAN_FACTOR over
#: SCAN_RANGE, then bisection to 1e-9).
SCAN_MONODROMIES = 170


@dataclass(frozen=True)
class RoundSpectrum:
    """The round's monodromy split into the centre pair and the shape (module docstring).

    Attributes
    ----------
    spectral_radius : float
        rho of the whole monodromy.
    shape_radius : float
        The largest modulus among the shape's eigenvalues.
    centre_factor : float
        The largest modulus of the centre pair (per round).
    centre_distortion : float or None
        For the slower of the centre pair's eigenvectors, the agents' position disagreement
        relative to their centre (RMS over agents over |centre|): the formation's steady
        distortion while the centre moves. None when not computed.
    """

    spectral_radius: float
    shape_radius: float
    centre_factor: float
    centre_distortion: float | None = None


@dataclass(frozen=True)
class TdmaVerdict:
    """Stability of the protocol over TDMA links, and how far the slot may grow.

    Attributes
    ----------
    spectral_radius : float
        rho of the round's monodromy at the channel's slot.
    convergence_rate : float
        How fast the formation error decays (1/s; negative when it grows):
        :func:`formation_rate`.
    time_to_hundredth : float or None
        ln(100) / rate (s): how long dividing the formation error by 100 takes; None when
        it never does.
    longest_stable_slot : float or None
        The slot (s) at which stability is first lost as the slot grows (None: not lost up
        to the scan's end, or not scanned).
    scanned : bool
        Whether that scan ran (at most :data:`SCAN_AGENTS` agents).
    every_slot_stable : bool or None
        The scan found stability at every slot of :data:`SCAN_RANGE`; None when not scanned.
    stable : bool
        The verdict (module docstring).
    spectrum : RoundSpectrum or None
        The split spectrum at the channel's slot.
    centre_rate : float
        ln(centre_factor) / round (1/s): the centre's growth (negative: decay) over the slots.
    ideal_centre_rate : float
        The centre's over ideal links: the largest real part of K1's modes (1/s).
    """

    spectral_radius: float
    convergence_rate: float
    time_to_hundredth: float | None
    longest_stable_slot: float | None
    scanned: bool
    every_slot_stable: bool | None = None
    stable: bool = True
    spectrum: RoundSpectrum | None = None
    centre_rate: float = 0.0
    ideal_centre_rate: float = 0.0


def round_spectrum(
    K1: Sequence[float],
    K2: Sequence[float],
    laplacian: np.ndarray,
    slot: float,
    order: Sequence[int],
    information: Information = Information.MESSAGES,
    hold: Hold = Hold.ZERO_ORDER,
    left_vector: np.ndarray | None = None,
    track: bool = False,
) -> RoundSpectrum:
    """The round's monodromy split into the centre pair and the shape (module docstring).

    Parameters
    ----------
    K1, K2 : two numbers each
        The gains.
    laplacian : numpy.ndarray
        L, dense (N, N).
    slot : float
        T_s (s).
    order : sequence of int
        The slots' senders.
    information, hold : Information, Hold
        The channel's information model and hold.
    left_vector : numpy.ndarray, optional
        u1~ (the centre's weights over ideal links): given, the centre pair's distortion is
        computed too (from the eigenvectors).
    track : bool
        Follow the centre pair from a slot of 1 ms up to ``slot`` (5 % steps) instead of
        taking the eigenvalues nearest exp(s_c N T_s): needed when the slots move the pair
        far (it can meet the real axis and split), at about 150 monodromies.
    """
    modes = center_modes(K1)
    targets = np.exp(modes * len(order) * slot)
    if track and slot > TRACK_START:
        targets = _tracked_centre(K1, K2, laplacian, slot, order, information, hold, modes)
    monodromy = round_monodromy(K1, K2, laplacian, slot, order, information, hold)
    if left_vector is not None:
        mu, vectors = np.linalg.eig(monodromy)
    else:
        mu, vectors = np.linalg.eigvals(monodromy), None
    picked = _nearest(mu, targets)
    rest = np.delete(mu, picked)
    spread = None
    if vectors is not None:
        n = laplacian.shape[0]
        xi = np.asarray(left_vector, dtype=float)
        k = max(picked, key=lambda j: abs(mu[j]))  # the slower of the pair: it lasts
        positions = vectors[: 2 * n : 2, k]
        centre = complex(xi @ positions)
        gap = positions - centre
        spread = float(np.sqrt(np.mean(np.abs(gap) ** 2)) / max(abs(centre), 1e-300))
    return RoundSpectrum(
        float(np.abs(mu).max()),
        float(np.abs(rest).max()) if rest.size else 0.0,
        float(np.abs(mu[picked]).max()),
        spread,
    )


def _nearest(mu: np.ndarray, targets: np.ndarray) -> list[int]:
    """Indices of the eigenvalues nearest each target, each used once."""
    picked: list[int] = []
    for z in targets:
        gap = np.abs(mu - z)
        gap[picked] = np.inf
        picked.append(int(np.argmin(gap)))
    return picked


def _tracked_centre(
    K1: Sequence[float],
    K2: Sequence[float],
    laplacian: np.ndarray,
    slot: float,
    order: Sequence[int],
    information: Information,
    hold: Hold,
    modes: np.ndarray,
) -> np.ndarray:
    """The centre pair at ``slot``, followed from :data:`TRACK_START` by 5 % steps.

    Each step predicts the pair's next position by the ideal centre flow over the added
    round length (exact as the slot tends to zero) and takes the nearest eigenvalues.
    """
    n = len(order)
    previous = TRACK_START
    current = np.exp(modes * n * previous)
    while previous < slot:
        step = min(previous * TRACK_FACTOR, slot)
        predicted = current * np.exp(modes * n * (step - previous))
        mu = np.linalg.eigvals(round_monodromy(K1, K2, laplacian, step, order, information, hold))
        current = mu[_nearest(mu, predicted)]
        previous = step
    return current


def formation_rate(spectrum: RoundSpectrum, round_length: float, ideal_centre: float) -> float:
    """How fast the formation error decays over the slots (1/s; negative: it grows).

    With stable centre modes every error decays at -ln(rho) / round. With a moving centre the
    shape's own modes decay at -ln(rho_shape) / round, and the distortion the slots leave
    while the centre moves decays with the centre (when the slots damp it): the error
    against the fleet's own centre decays at the slower of the two.

    Parameters
    ----------
    spectrum : RoundSpectrum
        The round's split spectrum.
    round_length : float
        N T_s (s).
    ideal_centre : float
        The largest real part of K1's modes (1/s).
    """
    if ideal_centre < 0:
        rho = spectrum.spectral_radius
        return -math.log(rho) / round_length if rho > 0 else math.inf
    # (when the centre decays this is -ln(rho) / round of the whole spectrum, whichever
    # eigenvalues were called the centre's; only a pair left on the axis needs telling apart)
    shape = (
        -math.log(spectrum.shape_radius) / round_length if spectrum.shape_radius > 0 else math.inf
    )
    centre_decay = -math.log(max(spectrum.centre_factor, 1e-300)) / round_length
    return min(shape, centre_decay) if centre_decay > 1e-9 else shape


def verdict_of(spectrum: RoundSpectrum, round_length: float, ideal_centre: float) -> bool:
    """Stable: the shape converges and the slots make no centre grow that did not.

    Parameters
    ----------
    spectrum : RoundSpectrum
        The round's split spectrum.
    round_length : float
        N T_s (s).
    ideal_centre : float
        The largest real part of K1's modes (1/s).
    """
    centre_rate = math.log(max(spectrum.centre_factor, 1e-300)) / round_length
    grows = centre_rate > max(ideal_centre, 0.0) + 1e-9
    return spectrum.shape_radius < 1.0 and not grows


def tdma_verdict(
    K1: Sequence[float],
    K2: Sequence[float],
    laplacian: np.ndarray,
    slot: float,
    order: Sequence[int],
    information: Information = Information.MESSAGES,
    hold: Hold = Hold.ZERO_ORDER,
    left_vector: np.ndarray | None = None,
) -> TdmaVerdict:
    """Stability at ``slot``, the convergence it implies, and the first unstable slot.

    Parameters
    ----------
    K1, K2 : two numbers each
        The gains.
    laplacian : numpy.ndarray
        L, dense (N, N).
    slot : float
        The channel's slot (s).
    order : sequence of int
        The slots' senders (0-based).
    information : Information
        ``messages`` or ``relative``.
    hold : Hold
        ``zero-order`` or ``first-order``.
    left_vector : numpy.ndarray, optional
        u1~, for the centre pair's distortion (not computed without it).
    """
    ideal_centre = float(center_modes(K1).real.max())
    n = laplacian.shape[0]
    round_length = n * slot
    spectrum = round_spectrum(
        K1, K2, laplacian, slot, order, information, hold, left_vector, track=n <= SCAN_AGENTS
    )
    rate = formation_rate(spectrum, round_length, ideal_centre)
    hundredth = math.log(100.0) / rate if rate > 0 else None
    longest, every = None, None
    scanned = n <= SCAN_AGENTS

    def stable_at(s: float) -> bool:
        shape = round_spectrum(K1, K2, laplacian, s, order, information, hold)
        return verdict_of(shape, n * s, ideal_centre)

    if scanned:
        longest = _first_unstable_slot(stable_at)
        every = longest is None and stable_at(SCAN_RANGE[0])
    return TdmaVerdict(
        spectrum.spectral_radius,
        rate,
        hundredth,
        longest,
        scanned,
        every,
        verdict_of(spectrum, round_length, ideal_centre),
        spectrum,
        math.log(max(spectrum.centre_factor, 1e-300)) / round_length,
        ideal_centre,
    )


def tdma_monodromies(n_agents: int, slot: float) -> int:
    """Monodromies beyond the verdict's own: the slot scan and the centre pair's tracking.

    Only fleets of at most SCAN_AGENTS scan the slot and follow the centre pair from
    TRACK_START to ``slot``.

    Parameters
    ----------
    n_agents : int
        Agents.
    slot : float
        The channel's slot (s).
    """
    if n_agents > SCAN_AGENTS:
        return 0
    track = max(0.0, math.log(max(slot, TRACK_START) / TRACK_START) / math.log(TRACK_FACTOR))
    return SCAN_MONODROMIES + math.ceil(track)


def _first_unstable_slot(stable_at: Callable[[float], bool]) -> float | None:
    """Scan the slot upward by :data:`SCAN_FACTOR`, then bisect the first loss to 1e-9."""
    low = SCAN_RANGE[0]
    if not stable_at(low):
        return None  # unstable even at the shortest slot: no stable range to report
    high = low * SCAN_FACTOR
    while stable_at(high):
        low, high = high, high * SCAN_FACTOR
        if high > SCAN_RANGE[1]:
            return None
    while high - low > 1e-9 * high:
        mid = 0.5 * (low + high)
        if stable_at(mid):
            low = mid
        else:
            high = mid
    return 0.5 * (low + high)
