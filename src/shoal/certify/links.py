"""What a certificate reads of a channel: plain frozen values, never the channel itself.

Each channel kind hands the certificate layer one of these (its ``links(topology)``), so
that no certificate imports a channel class or probes one for members: ideal links and one
constant delay are :class:`DelayLinks`, per-edge and propagation delays
:class:`EdgeDelayLinks`, time-slotted links :class:`TdmaLinks`. The information model and
the hold are enums; each compares equal to its scenario-file spelling (``"messages"``).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from shoal.channels.packet_loss import LossModel, Quantizer


class Information(StrEnum):
    """What a packet carries (docs/theory.md, "information models").

    ``MESSAGES``: the sender's own formation error; the receiver subtracts its current own.
    ``RELATIVE``: the receiver measures the relative error when the packet is formed, so
    both terms of an edge are equally old.
    """

    MESSAGES = "messages"
    RELATIVE = "relative"


class Hold(StrEnum):
    """What a receiver does with a packet between arrivals.

    ``ZERO_ORDER`` holds the last value; ``FIRST_ORDER`` extrapolates the position with the
    velocity the packet carried.
    """

    ZERO_ORDER = "zero-order"
    FIRST_ORDER = "first-order"


@dataclass(frozen=True)
class DelayLinks:
    """Ideal links or one constant delay, as the delay certificate reads them.

    Attributes
    ----------
    kind : str
        The channel's registry name (``ideal`` or ``delay``).
    description : str
        Its one-line description.
    delay : float
        The delay (s); 0 for ideal links.
    information : Information
        What a packet carries.
    hold : Hold
        What a receiver does between packets.
    whole_system : bool
        Allow the whole-system analysis of the delay margin (unequal in-degrees, up to 12
        agents); ideal links skip it.
    """

    kind: str
    description: str
    delay: float = 0.0
    information: Information = Information.MESSAGES
    hold: Hold = Hold.ZERO_ORDER
    whole_system: bool = True


@dataclass(frozen=True)
class EdgeDelayLinks:
    """Delays that differ by edge (or follow the range), as their certificate reads them.

    Attributes
    ----------
    kind, description : str
        The channel's registry name and one-line description.
    information : Information
        What a packet carries.
    longest_delay : float
        The longest constant part of any edge's delay on this graph (s).
    sound_speed : float or None
        The speed of sound for a delay that follows the range (m/s); None for fixed delays.
    """

    kind: str
    description: str
    information: Information
    longest_delay: float
    sound_speed: float | None


@dataclass(frozen=True)
class TdmaLinks:
    """Time-slotted acoustic links, as the monodromy certificate reads them.

    Attributes
    ----------
    kind, description : str
        The channel's registry name and one-line description.
    slot : float
        The slot length (s); a round is ``len(order)`` slots.
    order : tuple of int
        The sender of each slot.
    information : Information
        What a packet carries.
    hold : Hold
        What a receiver does between packets.
    loss : LossModel
        The packet losses (independent, bursty, by range).
    quantizer : Quantizer or None
        The packet's quantisation, if any.
    """

    kind: str
    description: str
    slot: float
    order: tuple[int, ...]
    information: Information
    hold: Hold
    loss: LossModel
    quantizer: Quantizer | None

    @property
    def round(self) -> float:
        """The round's length (s): every slot once."""
        return self.slot * len(self.order)


#: What a channel hands the certificate layer.
Links = DelayLinks | EdgeDelayLinks | TdmaLinks
