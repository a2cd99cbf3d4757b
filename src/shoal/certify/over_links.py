"""The certificate over a channel's links, chosen by the kind of plain value it hands over.

:meth:`shoal.channels.base.Channel.certify` calls :func:`certificate_over` with its
:meth:`~shoal.channels.base.Channel.links`: one constant delay (or none) goes to the delay
margin, per-edge delays to the age bound, TDMA slots to the round's monodromy.
"""

from __future__ import annotations

import numpy as np

from shoal.certify.channel import ChannelCertificate, delay_certificate
from shoal.certify.edge_delay_channel import edge_delay_certificate
from shoal.certify.links import DelayLinks, EdgeDelayLinks, Links, TdmaLinks
from shoal.certify.tdma_channel import tdma_certificate
from shoal.formation.base import Formation
from shoal.graph.topology import Topology


def certificate_over(
    links: Links,
    K1: np.ndarray,
    K2: np.ndarray,
    topology: Topology,
    eigenvalues: np.ndarray | None,
    stable: bool | None,
    formation: Formation | None = None,
) -> ChannelCertificate:
    """The channel section of a certificate (:class:`~shoal.certify.channel.ChannelCertificate`).

    Parameters
    ----------
    links : DelayLinks, EdgeDelayLinks or TdmaLinks
        What the channel hands over (:mod:`shoal.certify.links`).
    K1, K2 : numpy.ndarray
        The gains.
    topology : Topology
        The communication graph.
    eigenvalues : numpy.ndarray or None
        The non-zero Laplacian eigenvalues (None above the dense limit).
    stable : bool or None
        Theorem 1's stability over ideal links.
    formation : Formation, optional
        The formation: its nominal spacing gives the TDMA loss estimate its range losses.
    """
    if isinstance(links, DelayLinks):
        return delay_certificate(links, K1, K2, topology, eigenvalues, stable)
    if isinstance(links, EdgeDelayLinks):
        return edge_delay_certificate(links, K1, K2, topology, stable)
    if isinstance(links, TdmaLinks):
        return tdma_certificate(links, K1, K2, topology, eigenvalues, stable, formation)
    raise TypeError(f"no certificate over {type(links).__name__}")
