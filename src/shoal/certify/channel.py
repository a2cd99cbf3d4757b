"""The certificate over the scenario's channel: whether the design holds over these links.

For ideal links it is Theorem 1's stability, and beside it the delay this design tolerates
on message links (the delay margin of ``messages`` information). For a constant delay it is
the exact delay margin of the scenario's information model (:mod:`shoal.certify.delay_margin`),
whether the scenario's delay is below it (stability switches counted), and what the delay
does to the formation centre.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from shoal.certify.delay_margin import DelayMargin, delay_margin
from shoal.certify.delay_spectrum import center_modes_with_delay
from shoal.certify.links import DelayLinks, Hold, Information
from shoal.certify.theory import center_modes
from shoal.errors import WorkBoundError
from shoal.graph.topology import Topology

#: A centre mode with |Re| below this (1/s) is on the imaginary axis (an oscillating centre).
MARGINAL_MODE = 1e-9


@dataclass(frozen=True, kw_only=True)
class ChannelCertificate:
    """What ``shoal design`` certifies about the scenario's channel.

    Attributes
    ----------
    kind : str
        The channel's kind (``ideal``, ``delay``).
    description : str
        One line, as in summaries.
    information : str or None
        The information model the margin is for (``messages`` for ideal links).
    delay : float
        The channel's delay (s; 0 for ideal links).
    stable : bool or None
        Whether the formation is stable over the channel; None when not certified.
    delay_margin : float or None
        The smallest delay (s) at which a closed-loop root reaches the imaginary axis;
        None when it never does (or when not certified: see ``method``).
    delay_independent : bool or None
        Stable for every delay; None when not certified.
    crossing_frequency : float or None
        |w| (rad/s) of the root at the margin.
    method : str
        ``per-mode``, ``whole-system`` or ``not certified``.
    notes : tuple of str
        What else the certificate found (the centre's motion, why it is not certified).
    extra : dict
        Kind-specific figures (TDMA: the monodromy's spectral radius, the convergence rate,
        the longest stable slot and round), merged into :meth:`to_dict`.
    """

    kind: str
    description: str
    information: Information | None
    delay: float = 0.0
    stable: bool | None = None
    delay_margin: float | None = None
    delay_independent: bool | None = None
    crossing_frequency: float | None = None
    method: str = "not certified"
    notes: tuple[str, ...] = field(default_factory=tuple)
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The ``channel`` section of ``shoal design --json``."""
        return {
            "kind": self.kind,
            "description": self.description,
            "information": self.information,
            "delay": self.delay,
            "stable": self.stable,
            "delay_margin": self.delay_margin,
            "delay_independent": self.delay_independent,
            "crossing_frequency": self.crossing_frequency,
            "method": self.method,
            "notes": list(self.notes),
            **self.extra,
        }


def delay_certificate(
    links: DelayLinks,
    K1: np.ndarray,
    K2: np.ndarray,
    topology: Topology,
    eigenvalues: np.ndarray | None,
    stable_without_delay: bool | None,
) -> ChannelCertificate:
    """Certify the design over ideal or delayed links (module docstring).

    Parameters
    ----------
    links : DelayLinks
        The channel's delay, information model and hold.
    K1, K2 : numpy.ndarray
        The gains.
    topology : Topology
        The communication graph.
    eigenvalues : numpy.ndarray or None
        Every non-zero Laplacian eigenvalue (None above the dense limit: not certified).
    stable_without_delay : bool or None
        Theorem 1's stability over ideal links.

    Returns
    -------
    ChannelCertificate
    """
    delay, information = float(links.delay), links.information
    if links.hold == Hold.FIRST_ORDER and delay > 0:
        return _first_order_delay_certificate(links, K1, K2, topology, stable_without_delay)
    notes: list[str] = []
    margin: DelayMargin | None = None
    if eigenvalues is not None and topology.n_agents >= 2:
        margin = delay_margin(
            K1, K2, topology.laplacian(), eigenvalues, information, links.whole_system
        )
    if margin is None:
        why = (
            f"{topology.n_agents} agents: beyond the dense spectrum"
            if eigenvalues is None
            else "messages on unequal in-degrees: the whole-system analysis needs at most "
            "12 agents and stable centre modes"
        )
        if delay > 0:
            notes.append(f"delay margin not certified ({why})")
        stable = stable_without_delay if delay == 0.0 else None
        return ChannelCertificate(
            kind=links.kind,
            description=links.description,
            information=information,
            delay=delay,
            stable=stable,
            notes=tuple(notes),
        )
    stable = margin.stable_at(delay) if delay > 0 else stable_without_delay
    first = margin.crossings[0] if margin.crossings else None
    if delay > 0:
        notes += _centre_note(K1, K2, topology, information, delay)
    return ChannelCertificate(
        kind=links.kind,
        description=links.description,
        information=information,
        delay=delay,
        stable=stable,
        delay_margin=margin.margin,
        delay_independent=margin.delay_independent,
        crossing_frequency=None if first is None else abs(first.frequency),
        method=margin.method,
        notes=tuple(notes),
    )


def _first_order_delay_certificate(
    links: DelayLinks, K1: np.ndarray, K2: np.ndarray, topology: Topology, stable: bool | None
) -> ChannelCertificate:
    """A constant delay with a first-order hold: its roots, and the proven age bound.

    The closed-form crossing equations assume a delayed term with constant coefficients;
    the extrapolation makes them depend on the delay. So the roots are computed
    themselves (:mod:`shoal.certify.delay_spectrum`: collocation, then Newton's method on the
    exact characteristic equation): the verdict is the rightmost root at the channel's
    delay, the margin the first delay at which it reaches the axis. Beside it, the age
    bound of :mod:`shoal.certify.age_tolerance` (every delay below h* is stable, by small gain).
    """
    from shoal.certify.age_tolerance import bounded_age_tolerance
    from shoal.certify.delay_margin import FULL_SYSTEM_AGENTS
    from shoal.certify.delay_spectrum import SPECTRUM_MODES, delay_systems, spectrum_margin

    delay = float(links.delay)
    laplacian = topology.laplacian().toarray() if topology.n_agents <= SPECTRUM_MODES else None
    tolerance, why = None, ""
    if laplacian is not None:
        tolerance, why = bounded_age_tolerance(
            K1, K2, laplacian, links.information, Hold.FIRST_ORDER
        )
    notes: list[str] = [why] if why else []
    if tolerance is not None:
        notes.append(
            f"proven by small gain: every delay below {tolerance:.4g} s keeps the fleet stable"
        )
    routes = None
    if laplacian is not None and topology.n_agents >= 2 and stable:
        routes = delay_systems(
            K1, K2, laplacian, links.information, Hold.FIRST_ORDER, FULL_SYSTEM_AGENTS
        )
    if routes is None:
        return _age_bound_only(
            links,
            delay,
            stable,
            tolerance,
            notes,
            "roots not computed: they need Theorem 1, at most "
            f"{SPECTRUM_MODES} agents, and for messages on unequal in-degrees at most "
            f"{FULL_SYSTEM_AGENTS} agents and stable centre modes",
        )
    systems, method = routes
    try:
        found = spectrum_margin(systems, delay, start=tolerance or 0.0)
    except WorkBoundError as exc:
        return _age_bound_only(links, delay, stable, tolerance, notes, f"roots not computed: {exc}")
    if found.margin is None:
        notes.append(
            f"no root reaches the imaginary axis for delays up to {found.scanned:.4g} s"
            + (" (the scan's time bound)" if found.bounded else "")
        )
    notes += _centre_note(K1, K2, topology, links.information, delay, Hold.FIRST_ORDER)
    stable_here = found.rightmost < 0.0 and not _centre_pushed_right(
        K1, K2, topology, links.information, delay, Hold.FIRST_ORDER
    )
    return ChannelCertificate(
        kind=links.kind,
        description=links.description,
        information=links.information,
        delay=delay,
        stable=stable_here,
        delay_margin=found.margin,
        delay_independent=False if found.margin is not None else None,
        crossing_frequency=found.crossing_frequency,
        method=f"{method} roots",
        notes=tuple(notes),
        extra={"age_tolerance": tolerance, "rightmost_real_part": found.rightmost},
    )


def _age_bound_only(
    links: DelayLinks,
    delay: float,
    stable: bool | None,
    tolerance: float | None,
    notes: list[str],
    why: str,
) -> ChannelCertificate:
    """The first-order hold's certificate without its roots: the age bound decides."""
    verdict: bool | None = False if stable is False else None
    if verdict is None and tolerance is not None and delay < tolerance:
        verdict = True
    return ChannelCertificate(
        kind=links.kind,
        description=links.description,
        information=links.information,
        delay=delay,
        stable=verdict,
        method="age bound" if tolerance is not None else "not certified",
        notes=(*notes, why),
        extra={"age_tolerance": tolerance, "rightmost_real_part": None},
    )


def _centre_pushed_right(
    K1: np.ndarray,
    K2: np.ndarray,
    topology: Topology,
    information: Information,
    delay: float,
    hold: Hold,
) -> bool:
    """Whether the delay moves more centre modes into the right half-plane than K1 puts there.

    Only ``messages`` on equal in-degrees delays the consensus mode apart from the others;
    when the centre's modes decay the spectrum routes hold that mode already, but an
    oscillating centre (modes on the axis at no delay) is left out of them, and a delay
    that pushes it right makes the centre leave c(t) at a growing rate.
    """
    degree = topology.in_degree
    if information != Information.MESSAGES or np.ptp(degree) > 1e-12 * max(
        1.0, float(degree.max())
    ):
        return False
    before = int(np.sum(center_modes(K1).real > MARGINAL_MODE))
    after = center_modes_with_delay(K1, K2, float(degree[0]), delay, hold)
    return int(np.sum(after.real > MARGINAL_MODE)) > before


def _format_roots(roots: np.ndarray) -> str:
    """Roots as ``a+bj``, a part below 1e-12 of the root's size printed as 0."""
    parts = []
    for z in roots:
        scale = 1e-12 * max(1.0, abs(z))
        re = 0.0 if abs(z.real) < scale else z.real
        im = 0.0 if abs(z.imag) < scale else z.imag
        parts.append(f"{re:.4g}{im:+.4g}j")
    return ", ".join(parts)


def _centre_note(
    K1: np.ndarray,
    K2: np.ndarray,
    topology: Topology,
    information: Information,
    delay: float,
    hold: Hold = Hold.ZERO_ORDER,
) -> list[str]:
    """What the delay does to the formation centre's motion, in words."""
    if information == Information.RELATIVE:
        return ["the centre moves as without the delay (its mode has no delayed term)"]
    degree = topology.in_degree
    if np.ptp(degree) > 1e-12 * max(1.0, float(degree.max())):
        return [
            "the centre's motion changes with the delay (unequal in-degrees: the whole "
            "system was analysed, centre modes included)"
        ]
    before = center_modes(K1)
    after = center_modes_with_delay(K1, K2, float(degree[0]), delay, hold)
    if not np.all(np.isfinite(after)):
        return ["the centre's modes under this delay could not be computed"]
    shift = float(np.max(after.real) - np.max(before.real))
    text = _format_roots(after)
    if np.all(np.abs(before.real) < MARGINAL_MODE):
        trend = "decays" if shift < 0 else "grows"
        return [
            f"the delay moves the centre's rightmost modes off the imaginary axis to {text}: "
            f"the centre's oscillation {trend} at {abs(shift):.3g} 1/s"
        ]
    return [
        f"the delay moves the centre's rightmost modes to {text} (their real part moves "
        f"by {shift:+.3g} 1/s)"
    ]
