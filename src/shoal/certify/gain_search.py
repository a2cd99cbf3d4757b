"""Gains for a channel: the K2 that keeps Theorem 1 and converges fastest over the links.

Theorem 2's K2 is designed for ideal links. Over TDMA slots the certified convergence rate
is -ln(rho) / round, rho the spectral radius of the round's exact monodromy
(:mod:`shoal.certify.tdma`), and it depends on K2. ``search_gains`` maximises it over
K2 = (k21, k22) > 0 among the gains that keep Theorem 1's stability over ideal links (every
A - lambda_i B2 K2 Hurwitz): a log-spaced grid of factors 10^-2..10^1 around a starting K2
(the scenario's, or Theorem 2's), then Nelder-Mead in log coordinates from the best grid
point, within the same factors (a gain ten times the design's already asks ten times the
control effort). K1 (the centre's modes) is the user's and is kept. Losses do not enter the search:
the lossless monodromy is the certified figure; the chosen gain's loss estimate comes from
``shoal design`` like any other.

If no gain converges at the channel's slot, the search bisects the slot for the longest
round at which some gain on the grid still converges.

If asked (``center_decay = (slowest, fastest)``), K1 is searched too, within the user's
constraint on the centre's modes: they keep their imaginary parts (the centre's oscillation,
part of the mission) and take the real part -sigma, for sigma on
:data:`CENTER_DECAY_STEPS` evenly spaced values of [slowest, fastest] (1/s); the K2 search
runs for each, and the best rate wins.

Over a constant delay (either hold) the certified rate is -max Re of the characteristic
roots at the channel's delay (:mod:`shoal.certify.delay_spectrum`: the formation's shape modes, or
the whole system for messages on unequal in-degrees), searched the same way; if no gain
converges, the search bisects the delay for the longest some grid gain tolerates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from shoal.certify.cost import (
    SEARCH_SECONDS,
    describe_cost,
    evaluation_seconds,
    monodromy_size,
    round_seconds,
)
from shoal.certify.delay_margin import dense_edges
from shoal.certify.gain_search_steps import (
    LONGEST_EVALUATIONS,
    SEARCH_EVALUATIONS,
    grid_best,
    longest_converging,
    longest_round,
    polish,
    refuse_past,
)
from shoal.certify.links import DelayLinks, Links, TdmaLinks
from shoal.certify.tdma import formation_rate, round_spectrum, tdma_verdict, verdict_of
from shoal.certify.theory import center_modes, k1_from_modes, stability
from shoal.errors import ScenarioError

#: Most agents the search accepts (about 200 monodromies).
SEARCH_AGENTS = 30
#: Values of the centre's decay rate sigma tried when K1 is searched too.
CENTER_DECAY_STEPS = 7
#: The fastest centre decay (1/s) a K1 search accepts.
MAX_CENTER_DECAY = 100.0
#: Most agents of a delay search on the whole system (messages on unequal in-degrees:
#: each rate is an eigenproblem of 50 N unknowns, about 50 ms at 8 agents).
WHOLE_SYSTEM_SEARCH_AGENTS = 8


@dataclass(frozen=True)
class GainSearch:
    """The result of :func:`search_gains`.

    Attributes
    ----------
    K2 : numpy.ndarray or None
        The gain found (None: none converges at the channel's slot).
    rate : float or None
        Its certified convergence rate over the channel (1/s).
    start_K2 : numpy.ndarray
        The starting gain (the scenario's K2).
    start_rate : float
        The starting gain's rate (1/s; negative when it diverges over the channel).
    evaluated : int
        Monodromies computed.
    longest_stable_round : float or None
        When no gain converges over TDMA slots: the longest round (s) at which some gain
        still does.
    longest_stable_delay : float or None
        When no gain converges over a delay: the longest delay (s) some gain tolerates.
    objective : str
        What was maximised.
    K1 : numpy.ndarray or None
        The centre gain found when K1 was searched too (None: the scenario's K1 kept).
    center_decay : float or None
        sigma, the found centre modes' decay rate (1/s), when K1 was searched.
    """

    K2: np.ndarray | None
    rate: float | None
    start_K2: np.ndarray  # noqa: N815 (the paper's name)
    start_rate: float
    evaluated: int
    longest_stable_round: float | None = None
    longest_stable_delay: float | None = None
    objective: str = "certified convergence rate over the lossless round (monodromy)"
    K1: np.ndarray | None = None
    center_decay: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """The ``gain_search`` object of ``shoal design --json``."""
        return {
            "K2": None if self.K2 is None else [float(k) for k in self.K2],
            "convergence_rate": self.rate,
            "time_to_hundredth": (
                math.log(100.0) / self.rate if self.rate is not None and self.rate > 0 else None
            ),
            "start_K2": [float(k) for k in self.start_K2],
            "start_convergence_rate": self.start_rate,
            "evaluated": self.evaluated,
            "longest_stable_round": self.longest_stable_round,
            "longest_stable_delay": self.longest_stable_delay,
            "objective": self.objective,
            "K1": None if self.K1 is None else [float(k) for k in self.K1],
            "center_decay": self.center_decay,
        }


def search_gains(
    K1: np.ndarray,
    start_K2: np.ndarray,
    laplacian: np.ndarray,
    nonzero: np.ndarray,
    links: Links,
    seconds: float = SEARCH_SECONDS,
) -> GainSearch:
    """Search K2 for a TDMA channel or a constant delay (module docstring).

    Parameters
    ----------
    K1 : numpy.ndarray
        The centre gain (kept).
    start_K2 : numpy.ndarray
        The starting K2 (components > 0).
    laplacian : numpy.ndarray
        L, dense (N, N).
    nonzero : numpy.ndarray
        The non-zero Laplacian eigenvalues (Theorem 1's condition).
    links : TdmaLinks or DelayLinks
        The channel's slots, order, information and hold; or its delay, information and
        hold (:meth:`shoal.channels.base.Channel.links`).
    seconds : float
        The search's time bound: its evaluations are counted first
        (:mod:`shoal.certify.cost`), and a search that would pass it is refused.

    Raises
    ------
    ScenarioError
        For a channel other than TDMA or one constant delay, unstable centre modes, more
        than :data:`SEARCH_AGENTS` agents, or a search past ``seconds`` (naming
        ``channel.kind``, ``gains.K1``, ``agents`` or ``--search-gains``).
    """
    uniform_delay = isinstance(links, DelayLinks) and links.delay > 0
    if not (uniform_delay or isinstance(links, TdmaLinks)):
        raise ScenarioError(
            "channel.kind",
            'the gain search is for TDMA links (kind = "tdma") or one constant delay '
            '(kind = "delay")',
        )
    if isinstance(links, DelayLinks):
        return _search_delay_gains(K1, start_K2, laplacian, nonzero, links, seconds)
    ideal_centre = float(center_modes(K1).real.max())
    if ideal_centre > 1e-9:
        raise ScenarioError("gains.K1", "the gain search needs centre modes that do not grow")
    n = laplacian.shape[0]
    if n > SEARCH_AGENTS:
        raise ScenarioError("agents", f"the gain search takes at most {SEARCH_AGENTS} agents")
    edges = dense_edges(laplacian)[0].size
    each = round_seconds(n, edges, links.information)
    size = monodromy_size(n, edges, links.information)
    refuse_past(seconds, SEARCH_EVALUATIONS * each, f"monodromies of {size} x {size}")
    start = np.abs(np.asarray(start_K2, dtype=float))
    start = np.where(start > 0, start, 1.0)
    count = [0]
    # The objective needs no centre pair followed: when the slots damp a moving centre the
    # rate is the slower of the shape's and the centre's, -ln(rho) / round of the whole
    # spectrum, whichever eigenvalues are called the centre's; when they leave it on the
    # unit circle the pair sits exactly at exp(s_c N T_s), where the nearest ones are it.
    track = False

    def rate(k2: np.ndarray, slot: float, follow: bool = track) -> float:
        """The certified rate at ``k2``, or -inf where Theorem 1 fails over ideal links."""
        if not stability(K1, k2, nonzero).stable:
            return -math.inf
        count[0] += 1
        spectrum = round_spectrum(
            K1, k2, laplacian, slot, links.order, links.information, links.hold, track=follow
        )
        value = formation_rate(spectrum, n * slot, ideal_centre)
        if not verdict_of(spectrum, n * slot, ideal_centre):
            value = min(value, 0.0) - 1e-9  # a growing centre counts as diverging
        return value

    start_rate = rate(np.asarray(start_K2, float), links.slot)
    best_k2, best = grid_best(rate, start, links.slot)
    if best <= 0:
        refuse_past(seconds, LONGEST_EVALUATIONS * each, "monodromies for the longest round")
        return GainSearch(
            None,
            None,
            np.asarray(start_K2, float),
            start_rate,
            count[0],
            # stability alone does not need the pair followed (only unit-modulus
            # eigenvalues depend on which are called the centre's, and those sit exactly
            # where the ideal centre modes put them)
            longest_round(lambda k2, slot: rate(k2, slot, False), start, links.slot, n),
        )
    k2 = polish(rate, start, best_k2, best, links.slot)
    # the reported rate is the verdict's (the centre pair followed, not guessed)
    final = tdma_verdict(
        K1, k2, laplacian, links.slot, links.order, links.information, links.hold
    ).convergence_rate
    return GainSearch(k2, final, np.asarray(start_K2, float), start_rate, count[0])


def _search_delay_gains(
    K1: np.ndarray,
    start_K2: np.ndarray,
    laplacian: np.ndarray,
    nonzero: np.ndarray,
    links: Links,
    seconds: float,
) -> GainSearch:
    """The search over one constant delay: the rate is -max Re of the roots there."""
    from shoal.certify.delay_roots import COLLOCATION_POINTS
    from shoal.certify.delay_spectrum import delay_systems, rightmost_real_part

    n = laplacian.shape[0]
    if n > SEARCH_AGENTS:
        raise ScenarioError("agents", f"the gain search takes at most {SEARCH_AGENTS} agents")
    whole = WHOLE_SYSTEM_SEARCH_AGENTS
    routes = delay_systems(K1, start_K2, laplacian, links.information, links.hold, whole)
    if routes is None:
        raise ScenarioError(
            "agents",
            "the gain search over a delay on unequal in-degrees (messages) takes at most "
            f"{WHOLE_SYSTEM_SEARCH_AGENTS} agents and stable centre modes",
        )
    each = evaluation_seconds(routes[0], COLLOCATION_POINTS)
    size = describe_cost(routes[0], COLLOCATION_POINTS)
    refuse_past(seconds, SEARCH_EVALUATIONS * each, f"root evaluations of {size}")
    count = [0]

    def rate(k2: np.ndarray, delay: float) -> float:
        """-max Re of the roots at ``delay``, or -inf where Theorem 1 fails."""
        if not stability(K1, k2, nonzero).stable:
            return -math.inf
        count[0] += 1
        systems, _ = delay_systems(K1, k2, laplacian, links.information, links.hold, whole)  # type: ignore[misc]
        return -rightmost_real_part(systems, delay)

    start = np.abs(np.asarray(start_K2, dtype=float))
    start = np.where(start > 0, start, 1.0)
    start_rate = rate(np.asarray(start_K2, float), links.delay)
    objective = f"certified convergence rate over the {links.hold} hold's delay (roots)"
    best_k2, best = grid_best(rate, start, links.delay)
    if best <= 0:
        refuse_past(seconds, LONGEST_EVALUATIONS * each, "root evaluations for the longest delay")
        longest = longest_converging(rate, start, links.delay)
        return GainSearch(
            None,
            None,
            np.asarray(start_K2, float),
            start_rate,
            count[0],
            longest_stable_delay=longest,
            objective=objective,
        )
    k2 = polish(rate, start, best_k2, best, links.delay)
    return GainSearch(
        k2,
        rate(k2, links.delay),
        np.asarray(start_K2, float),
        start_rate,
        count[0],
        objective=objective,
    )


def search_center_and_gains(
    K1: np.ndarray,
    start_K2: np.ndarray,
    laplacian: np.ndarray,
    nonzero: np.ndarray,
    links: Links,
    center_decay: tuple[float, float],
) -> GainSearch:
    """Search K1 within a range of centre decay rates, and K2 for each (module docstring).

    Parameters
    ----------
    K1 : numpy.ndarray
        The scenario's centre gain: its modes' imaginary parts are kept.
    start_K2 : numpy.ndarray
        The starting K2.
    laplacian : numpy.ndarray
        L, dense (N, N).
    nonzero : numpy.ndarray
        The non-zero Laplacian eigenvalues.
    links : TdmaLinks or DelayLinks
        The channel's plain values (:func:`search_gains`).
    center_decay : (float, float)
        The slowest and the fastest decay rate sigma the centre's modes may have (1/s).

    Raises
    ------
    ScenarioError
        For a range outside [0, :data:`MAX_CENTER_DECAY`] or reversed (naming
        ``--center-decay``), or as :func:`search_gains`.
    """
    slowest, fastest = (float(x) for x in center_decay)
    if not (0.0 <= slowest <= fastest <= MAX_CENTER_DECAY):
        raise ScenarioError(
            "--center-decay",
            f"expected 0 <= slowest <= fastest <= {MAX_CENTER_DECAY:g} (1/s), "
            f"got {slowest:g} and {fastest:g}",
        )
    modes = center_modes(K1)
    decays = np.unique(np.linspace(slowest, fastest, CENTER_DECAY_STEPS))
    share = SEARCH_SECONDS / (1 + decays.size)  # one search per decay, and the scenario's
    # the scenario's own K1 gives the starting rate, and competes when it is in the range
    kept = search_gains(K1, start_K2, laplacian, nonzero, links, share)
    evaluated = kept.evaluated
    own_decay = float(-modes.real.max())
    best = kept if slowest <= own_decay <= fastest else None
    if best is not None:
        best = replace(best, K1=np.asarray(K1, dtype=float), center_decay=own_decay)
    for sigma in decays:
        k1 = k1_from_modes(-sigma + 1j * modes.imag)
        found = search_gains(k1, start_K2, laplacian, nonzero, links, share)
        evaluated += found.evaluated
        if best is None or _better(found, best):
            best = replace(found, K1=k1, center_decay=float(sigma))
    assert best is not None  # at least one sigma
    return replace(best, start_rate=kept.start_rate, evaluated=evaluated)


def _better(found: GainSearch, best: GainSearch) -> bool:
    """Whether ``found`` beats ``best``.

    A faster rate wins; where neither converges, a longer tolerated round or delay.
    """
    if found.rate is not None or best.rate is not None:
        return found.rate is not None and (best.rate is None or found.rate > best.rate)
    longest = found.longest_stable_round or found.longest_stable_delay or 0.0
    return longest > (best.longest_stable_round or best.longest_stable_delay or 0.0)


def search_scenario_gains(
    scenario: Any, cert: Any, center_decay: tuple[float, float] | None = None
) -> GainSearch:
    """The search over a scenario's channel, from its certificate's gains.

    Parameters
    ----------
    scenario : Scenario
        A scenario over TDMA links or one constant delay.
    cert : Design
        Its certificate (K1, the designed K2, the dense spectrum).
    center_decay : (float, float), optional
        Search K1 too, with centre decay rates in this range (1/s).

    Raises
    ------
    ScenarioError
        Without a designed K2 or the dense spectrum, or as :func:`search_gains`.
    """
    if cert.K2 is None or cert.eigenvalues is None:
        raise ScenarioError("--search-gains", "needs a designed K2 and the dense spectrum")
    args = (
        cert.K1,
        cert.K2,
        scenario.topology.laplacian().toarray(),
        scenario.topology.nonzero_eigenvalues(),
        scenario.channel.links(scenario.topology),
    )
    if center_decay is None:
        return search_gains(*args)
    return search_center_and_gains(*args, center_decay)
