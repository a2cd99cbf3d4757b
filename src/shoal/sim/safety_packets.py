"""What the safety filter knows of the others when it knows them from packets (``messages``).

Over TDMA links every vehicle broadcasts its position and velocity at the start of its slot,
and every vehicle hears every packet (the water is a broadcast medium; the graph decides
only whose packets the protocol uses). At t = 0 every vehicle knows every other's start.
The filter sees vehicle j at its last packet's position moved on with its velocity, and
counts the packet's age: :class:`SafetyPackets` keeps the packets the compiled loop reads
and, for the outputs, every packet of the run.

Only links that bound the age are accepted: lossless TDMA with no range limit inside the
sensing range. Quantised packets carry their fields rounded, as the channel's receivers
read them, and the filter's rows grow by the rounding (:func:`packet_errors`). Over ideal
links the packets are the current states, which is sensing by range.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from shoal.channels.base import Channel
from shoal.channels.ideal import Ideal
from shoal.channels.packet_loss import LossKind, Quantizer, RangeCurve
from shoal.channels.tdma import Tdma
from shoal.errors import ScenarioError
from shoal.sim.safety import SETTINGS_SIZE, Safety

#: Why a fleet that changes (``[[events]]``, ``[switching]``) is not filtered from packets.
EVENTS_REFUSAL = (
    'sensing = "messages" with [[events]] is not supported yet: a lost vehicle\'s last packet '
    "would be kept as if it were still there"
)
#: Most packets a run's log keeps, times runs (each is 4 floats per run): 2 GB at 8 bytes.
MAX_LOGGED_VALUES = 250_000_000


def messages_refusal(safety: Safety, channel: Channel, changes: bool = False) -> str | None:
    """Why ``sensing = "messages"`` cannot be run over ``channel`` (None: it can).

    No bound on a packet's age, or (``changes``) a fleet that changes during the run.

    Parameters
    ----------
    safety : Safety
        The filter (its sensing range is compared with the channel's range limit).
    channel : Channel
        The links.
    changes : bool
        Whether the fleet changes during the run (``[[events]]``).
    """
    if changes:
        return EVENTS_REFUSAL
    if isinstance(channel, Ideal):
        return None
    if not isinstance(channel, Tdma):
        return (
            f'sensing = "messages" is for TDMA links (or ideal ones), not {channel.kind}: '
            "the filter's age bound is the TDMA round"
        )
    if channel.loss.kind is not LossKind.NONE:
        return (
            f"with {channel.loss.kind.value} losses any number of packets in a row can be "
            "lost, so no bound holds on the age of what a vehicle knows of its neighbours"
        )
    reach = channel.loss.range_model
    if reach is not None and (
        reach.model is not RangeCurve.CUTOFF or reach.max_range < safety.sensing_range
    ):
        return (
            f"the links' range model ({reach.model.value}, max_range {reach.max_range:g} m) "
            f"loses packets inside the sensing range {safety.sensing_range:g} m"
        )
    return None


def frame_error(codec: Quantizer, span: float) -> float:
    """How far a planar field read from a packet can be from the value sent (m or m/s).

    Each axis is rounded to the quantum q (at most q / 2 off) and decoded as a float (a few
    units in the last place of the span on top): the two axes' errors, in quadrature. A
    value past the span is clipped and its error is not bounded: spans are sized to the
    mission.

    Parameters
    ----------
    codec : Quantizer
        The packets' fields.
    span : float
        The field's span.
    """
    axis = 0.5 * codec.step(span) + 4.0 * np.finfo(float).eps * span
    return math.hypot(axis, axis)


def packet_errors(codec: Quantizer | None) -> tuple[float, float]:
    """A packet's position and velocity errors (m, m/s) with ``codec`` (zero: exact packets).

    Parameters
    ----------
    codec : Quantizer or None
        The packets' fields (None: the states themselves).
    """
    if codec is None:
        return 0.0, 0.0
    return frame_error(codec, codec.position_span), frame_error(codec, codec.velocity_span)


def packets_for(
    safety: Safety | None,
    channel: Channel,
    runs: int,
    agents: int,
    duration: float,
    changes: bool = False,
) -> tuple[Safety | None, SafetyPackets | None]:
    """The filter as the engine runs it, and its packets (None: it senses by range).

    Over ideal links a filter that knows the others from packets senses them by range (the
    packets are the current states).

    Parameters
    ----------
    safety : Safety or None
        The filter asked for.
    channel : Channel
        The links.
    runs, agents : int
        The batch's runs and vehicles.
    duration : float
        The run's length (s): the log's size.
    changes : bool
        Whether the fleet changes during the run (``[[events]]``).

    Raises
    ------
    ScenarioError
        ``safety.sensing`` over links without an age bound, with a fleet that changes, or
        with a log too large.
    """
    if safety is None or not safety.messages:
        return safety, None
    why = messages_refusal(safety, channel, changes)
    if why is not None:
        raise ScenarioError(f"{safety.where}.sensing", why)
    if isinstance(channel, Ideal):
        return dataclasses.replace(safety, sensing="range"), None
    assert isinstance(channel, Tdma)
    if channel.quantizer is not None:  # the rows grow by the packets' rounding
        p_error, v_error = packet_errors(channel.quantizer)
        safety = dataclasses.replace(
            safety, packet_position_error=p_error, packet_velocity_error=v_error
        )
    slots = int(duration / channel.slot) + 1
    if 4 * slots * runs > MAX_LOGGED_VALUES:
        raise ScenarioError(
            f"{safety.where}.sensing",
            f"the packets' log needs {4 * slots * runs:.3g} floats ({slots} slots x {runs} "
            f"runs), above {MAX_LOGGED_VALUES:.3g}: fewer runs at once",
        )
    return safety, SafetyPackets(channel, runs, agents)


def compiled_safety(
    safety: Safety | None,
    counts: np.ndarray | None,
    packets: SafetyPackets | None,
    runs: int,
    agents: int,
) -> tuple:
    """What the compiled loop reads of the filter: settings, counts and the packets' arrays.

    Placeholders without a filter (the loop generated without one never reads them), and
    placeholder packets for a filter that senses by range.

    Parameters
    ----------
    safety : Safety or None
        The filter.
    counts : numpy.ndarray or None
        The log's counts (runs, 3), written by the loop.
    packets : SafetyPackets or None
        The packets, with ``messages``.
    runs, agents : int
        The batch's runs and vehicles.
    """
    if packets is not None:
        arrays = packets.arrays()
    else:
        arrays = (np.zeros((runs, agents, 2)), np.zeros((runs, agents, 2)), np.zeros(agents))
    if safety is None or counts is None:
        return np.zeros(SETTINGS_SIZE), np.zeros((runs, 3), dtype=np.int64), arrays
    return safety.settings(), counts, arrays


class SafetyPackets:
    """Every vehicle's last packet over TDMA slots, and the run's log of them.

    Parameters
    ----------
    channel : Tdma
        The slots and their order.
    runs, agents : int
        The batch's runs and vehicles.
    """

    def __init__(self, channel: Tdma, runs: int, agents: int) -> None:
        self.channel = channel
        self.codec = channel.quantizer
        self.position = np.zeros((runs, agents, 2))
        self.velocity = np.zeros((runs, agents, 2))
        self.sent = np.zeros(agents)
        self._times: list[float] = []
        self._senders: list[int] = []
        self._values: list[np.ndarray] = []

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(position, velocity, sent): what the compiled loop reads, changed in place."""
        return self.position, self.velocity, self.sent

    def start(self, position: np.ndarray, velocity: np.ndarray) -> None:
        """Every vehicle's start, known to all at t = 0.

        Parameters
        ----------
        position, velocity : numpy.ndarray
            (..., agent, 2): the outer-loop states at t = 0.
        """
        self.position[:] = self._read(position)
        self.velocity[:] = self._read(velocity, velocities=True)
        self.sent[:] = 0.0
        self._start = (self.position.copy(), self.velocity.copy())
        self._times.clear()
        self._senders.clear()
        self._values.clear()

    def add(self, t: float, position: np.ndarray, velocity: np.ndarray) -> None:
        """At a step's end: the packet of the vehicle whose slot starts at ``t``, if any.

        Parameters
        ----------
        t : float
            The step end (s).
        position, velocity : numpy.ndarray
            (..., agent, 2): the outer-loop states there.
        """
        j = self.channel.sender_at(t)
        if j is None:
            return
        p = self._read(position)[:, j]
        v = self._read(velocity, velocities=True)[:, j]
        self.position[:, j] = p
        self.velocity[:, j] = v
        self.sent[j] = t
        self._times.append(t)
        self._senders.append(j)
        self._values.append(np.stack([p, v]))

    def _read(self, values: np.ndarray, velocities: bool = False) -> np.ndarray:
        """Positions (or velocities) as a packet carries them: rounded, or exact."""
        out = np.reshape(values, self.position.shape)
        if self.codec is None:
            return out
        q = self.codec
        return q.apply(out, q.velocity_span if velocities else q.position_span)

    def seen(
        self, times: float | np.ndarray, shape: tuple[int, ...]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What every vehicle knows of every other at ``times``: estimates and ages.

        Parameters
        ----------
        times : float or numpy.ndarray
            A time or the output times (s) (the packets up to and at each count).
        shape : tuple of int
            The states' shape (..., agent, 2): (runs, agent, 2) or (time, runs, agent, 2).

        Returns
        -------
        position, velocity : numpy.ndarray
            ``shape``: each vehicle's last packet moved on with its velocity.
        age : numpy.ndarray
            ``shape[:-1]``: the packets' ages (s).
        """
        t = np.atleast_1d(np.asarray(times, dtype=float))
        runs, agents = self.position.shape[:2]
        p = np.broadcast_to(self._start[0], (t.size, runs, agents, 2)).copy()
        v = np.broadcast_to(self._start[1], (t.size, runs, agents, 2)).copy()
        sent = np.zeros((t.size, agents))
        log_times = np.asarray(self._times)
        senders = np.asarray(self._senders, dtype=np.int64)
        for j in range(agents):
            mine = np.flatnonzero(senders == j)
            if mine.size == 0:
                continue
            last = np.searchsorted(log_times[mine], t, side="right") - 1
            has = last >= 0
            values = np.stack([self._values[k] for k in mine[last[has]]]) if has.any() else None
            if values is not None:
                p[has, :, j], v[has, :, j] = values[:, 0], values[:, 1]
                sent[has, j] = log_times[mine[last[has]]]
        age = np.maximum(t[:, None] - sent, 0.0)
        p += age[:, None, :, None] * v
        age = np.broadcast_to(age[:, None, :], (t.size, runs, agents))
        if np.ndim(times) == 0:
            p, v, age = p[0], v[0], age[0]
        return p.reshape(shape), v.reshape(shape), np.reshape(age, shape[:-1])


__all__ = [
    "EVENTS_REFUSAL",
    "MAX_LOGGED_VALUES",
    "SafetyPackets",
    "compiled_safety",
    "frame_error",
    "messages_refusal",
    "packet_errors",
    "packets_for",
]
