"""The certificate over per-edge and propagation delays: the proven age bound against the longest delay.

Every delay below the age bound h* keeps the fleet stable (small gain,
:mod:`shoal.certify.age_tolerance`): per-edge delays are proven when the longest is below h*, and
propagation delays for every spacing below sound_speed (h* - the longest constant part).
The bound is sufficient, not necessary: past it the verdict is "not certified".
"""

from __future__ import annotations

from typing import Any

import numpy as np

from shoal.certify.channel import ChannelCertificate
from shoal.certify.links import EdgeDelayLinks
from shoal.graph.topology import Topology


def edge_delay_certificate(
    links: EdgeDelayLinks, K1: np.ndarray, K2: np.ndarray, topology: Topology, stable: bool | None
) -> ChannelCertificate:
    """Per-edge and propagation delays against the proven age bound.

    Parameters
    ----------
    links : EdgeDelayLinks
        The channel's longest constant delay, information and speed of sound.
    K1, K2 : numpy.ndarray
        The gains.
    topology : Topology
        The communication graph (a listed edge that is not one is refused).
    stable : bool or None
        Theorem 1's stability over ideal links.

    Returns
    -------
    ChannelCertificate
        ``stable`` is True when every delay is proven below the bound, False when the
        design is unstable without delays, None otherwise (not certified: the bound is
        sufficient, not necessary).
    """
    from shoal.certify.age_tolerance import AGE_AGENTS, bounded_age_tolerance

    longest = links.longest_delay
    notes: list[str] = []
    tolerance, why = None, f"more than {AGE_AGENTS} agents"
    if topology.n_agents <= AGE_AGENTS:
        tolerance, why = bounded_age_tolerance(
            K1, K2, topology.laplacian().toarray(), links.information
        )
    verdict: bool | None = False if stable is False else None
    extra: dict[str, Any] = {"age_tolerance": tolerance, "longest_constant_delay": longest}
    if tolerance is None:
        notes.append(
            "not certified: the age bound needs stable centre modes, Theorem 1, at most "
            f"{AGE_AGENTS} agents and its norm within its time bound" + (f" ({why})" if why else "")
        )
    elif links.sound_speed is None:
        if longest < tolerance and stable:
            verdict = True
        notes.append(
            f"proven: every delay below {tolerance:.4g} s keeps the fleet stable (small gain); "
            f"the longest here is {longest:.4g} s"
        )
    else:
        spacing = links.sound_speed * (tolerance - longest)
        extra["largest_proven_spacing"] = max(spacing, 0.0)
        notes.append(
            f"proven: every delay below {tolerance:.4g} s keeps the fleet stable (small gain): "
            + (
                f"vehicles up to {spacing:.4g} m apart at {links.sound_speed:g} m/s"
                if spacing > 0
                else "the constant part alone exceeds it"
            )
        )
    return ChannelCertificate(
        kind=links.kind,
        description=links.description,
        information=links.information,
        delay=longest,
        stable=verdict,
        method="age bound",
        notes=tuple(notes),
        extra=extra,
    )
