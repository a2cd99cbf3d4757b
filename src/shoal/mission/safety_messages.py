"""The design's age bound for a filter that knows the others from packets (``messages``).

Over lossless TDMA every vehicle's packet is at most one round old (its slot comes once a
round); a neighbour's acceleration stays within the corner of its command's box,
sqrt(2) a, so since its packet it has strayed at most P = a_max tau^2 / 2 from the
packet's position moved on with its velocity, and its velocity at most V = a_max tau: the
filter's rows hold for every state within (P, V) of what it knows (docs/safety.md), and
quantised packets add their rounding (and its velocity's over the age). Where
the links bound no age (losses that can run on, a range limit inside the sensing range)
the guarantee is not given, and the design says why.
"""

from __future__ import annotations

from dataclasses import dataclass

from shoal.channels.base import Channel
from shoal.channels.tdma import Tdma
from shoal.sim.safety import Safety
from shoal.sim.safety_packets import messages_refusal, packet_errors


@dataclass(frozen=True)
class PacketAge:
    """How old, at most, a filter's knowledge of its neighbours is, and what that costs.

    Attributes
    ----------
    age : float or None
        The largest age of a packet (s); None where the links bound none.
    position : float or None
        P (m): how far a neighbour can be from its extrapolated packet.
    velocity : float or None
        V (m/s): how far its velocity can be from the packet's.
    refusal : str or None
        Why no bound holds (None: it does).
    """

    age: float | None
    position: float | None
    velocity: float | None
    refusal: str | None = None

    def assumption(self, safety: Safety) -> str:
        """The guarantee's assumption on what each vehicle knows, in words.

        Parameters
        ----------
        safety : Safety
            The filter.
        """
        if not safety.messages:
            return "each vehicle senses the current position and velocity of every vehicle within range"
        if self.age is None:
            return "each vehicle knows the others from their packets (no bound on their age)"
        return (
            f"each vehicle hears every packet of every vehicle within range, at most "
            f"{self.age:.4g} s old (a TDMA round, no losses), and every neighbour's "
            f"acceleration stays within {safety.acceleration_bound:.4g} m/s^2 (its box's "
            f"corner): the truth is within {self.position:.4g} m and {self.velocity:.4g} m/s "
            "of its packet moved on with its velocity"
        )


def packet_age(safety: Safety, channel: Channel) -> PacketAge:
    """The age bound of ``messages`` sensing over ``channel`` (zero for a range filter).

    Parameters
    ----------
    safety : Safety
        The filter.
    channel : Channel
        The scenario's links.
    """
    if not safety.messages:
        return PacketAge(0.0, 0.0, 0.0)
    why = messages_refusal(safety, channel)
    if why is not None:
        return PacketAge(None, None, None, f'no guarantee with sensing = "messages": {why}')
    age = channel.round if isinstance(channel, Tdma) else 0.0
    bound = safety.acceleration_bound
    p_error, v_error = packet_errors(channel.quantizer if isinstance(channel, Tdma) else None)
    return PacketAge(age, p_error + v_error * age + 0.5 * bound * age * age, v_error + bound * age)


__all__ = ["PacketAge", "packet_age"]
