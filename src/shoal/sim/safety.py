"""What a run's safety filter keeps, and the engine's view of it (docs/safety.md).

A :class:`Safety` value given to :func:`shoal.sim.run` puts the filter of
:mod:`shoal.sim.safety_filter` between the protocol and each vehicle: every vehicle senses
the others within ``sensing_range`` and changes its command as little as keeps every
pair's barrier (:mod:`shoal.certify.barrier`) and ``|u_x|, |u_y| <= acceleration_limit``.
Without one the engine runs as it always has, bit for bit. With ``sensing = "messages"``
a vehicle knows the others only from their last TDMA packets, extrapolated with the sent
velocity, and keeps rows robust to what they can have done since (docs/safety.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shoal.errors import ScenarioError

#: The default class-K gain of the barrier (s/m^2): dh/dt >= -gain h^3.
DEFAULT_GAIN = 1.0
#: The lists' skin as a fraction of the sensing range.
SKIN_FRACTION = 0.25
#: What a vehicle knows of the others: their current states, or their last packets.
SENSING = ("range", "messages")
#: Entries of :meth:`Safety.settings` (:mod:`shoal.sim.safety_agent` names them).
SETTINGS_SIZE = 12


@dataclass(frozen=True)
class Safety:
    """The filter's settings: what separation, with what braking, seen how far.

    Parameters
    ----------
    distance : float
        D (m): the smallest centre-to-centre separation of any two vehicles (of the
        references, for hulls: the design adds the trackers' margin to it).
    acceleration_limit : float
        a (m/s^2): the braking each vehicle may count on along any line (a pair brakes at
        2 a); the barrier asks no more of it.
    sensing_range : float
        Vehicles farther apart than this (m) do not see each other.
    gain : float
        The barrier's class-K gain (s/m^2).
    limit_command : bool
        Also keep every command within |u_x|, |u_y| <= a (the QP's box): the protocol is then
        saturated wherever it asks more, which Theorem 1 does not cover (docs/safety.md).
    sensing : str
        ``range`` (each vehicle senses the others' current states) or ``messages`` (it knows
        them from their last packets; needs ``limit_command``, the bound on how far a
        neighbour can have strayed from its packet).
    where : str
        The prefix of the keys named in errors (``safety`` in a scenario file).
    packet_position_error, packet_velocity_error : float
        With ``messages``: how far a packet's position (m) and velocity (m/s) can be from
        the sender's state when it was sent (a frame's rounding), on top of what the sender
        can have done since. Zero in the engine, whose packets are the states themselves.
    """

    distance: float
    acceleration_limit: float
    sensing_range: float
    gain: float = DEFAULT_GAIN
    limit_command: bool = False
    sensing: str = "range"
    where: str = "safety"
    packet_position_error: float = 0.0
    packet_velocity_error: float = 0.0

    def __post_init__(self) -> None:
        for name, value in (
            ("packet_position_error", self.packet_position_error),
            ("packet_velocity_error", self.packet_velocity_error),
        ):
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise ScenarioError(
                    f"{self.where}.{name}", f"expected m or m/s >= 0, got {value!r}"
                )
        for name, value in (
            ("distance", self.distance),
            ("acceleration_limit", self.acceleration_limit),
            ("sensing_range", self.sensing_range),
            ("gain", self.gain),
        ):
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ScenarioError(f"{self.where}.{name}", f"expected a number, got {value!r}")
            if not math.isfinite(value) or value <= 0:
                raise ScenarioError(
                    f"{self.where}.{name}", f"must be positive and finite, got {value!r}"
                )
        if self.sensing not in SENSING:
            raise ScenarioError(
                f"{self.where}.sensing",
                f"expected one of {', '.join(SENSING)}, got {self.sensing!r}",
            )
        if self.sensing == "messages" and not self.limit_command:
            raise ScenarioError(
                f"{self.where}.sensing",
                '"messages" needs limit_command = true: how far a neighbour can have gone '
                "since its last packet is bounded only by a bound on its acceleration",
            )
        if self.sensing_range <= self.distance:
            raise ScenarioError(
                f"{self.where}.sensing_range",
                f"{self.sensing_range:g} m does not reach past the distance {self.distance:g} m",
            )

    @property
    def messages(self) -> bool:
        """Whether the vehicles know each other from packets (``sensing = "messages"``)."""
        return self.sensing == "messages"

    @property
    def acceleration_bound(self) -> float:
        """|u| <= sqrt(2) a: the box's corner, what a neighbour can do between packets (m/s^2)."""
        return math.sqrt(2.0) * self.acceleration_limit

    @property
    def braking(self) -> float:
        """A pair's braking along its line (m/s^2): both vehicles' limits."""
        return 2.0 * self.acceleration_limit

    def settings(self) -> np.ndarray:
        """The array the compiled filter reads (:mod:`shoal.sim.safety_filter`'s indices)."""
        return np.array(
            [
                self.distance,
                self.braking,
                self.gain,
                0.5,  # equal limits: each vehicle takes half of every pair's constraint
                self.acceleration_limit,
                self.sensing_range,
                SKIN_FRACTION * self.sensing_range,
                float(self.limit_command),
                float(self.messages),
                self.acceleration_bound,
                self.packet_position_error,
                self.packet_velocity_error,
            ]
        )

    def describe(self) -> str:
        """One line for a dataset's attributes."""
        return (
            f"safety filter: distance {self.distance:g} m, acceleration limit "
            f"{self.acceleration_limit:g} m/s^2, sensing range {self.sensing_range:g} m, "
            f"gain {self.gain:g} s/m^2"
            + (", commands limited" if self.limit_command else "")
            + (", neighbours known from packets" if self.messages else "")
        )


__all__ = ["DEFAULT_GAIN", "SENSING", "SETTINGS_SIZE", "SKIN_FRACTION", "Safety"]
