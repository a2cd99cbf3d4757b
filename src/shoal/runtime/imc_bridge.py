"""``shoal agent --imc``: an :class:`Agent` on a vehicle running DUNE, over IMC on UDP.

The bridge speaks LSTS's IMC (through ``imcpy``) to the vehicle's DUNE at HOST:PORT:

- in: ``EstimatedState`` (the navigation: a WGS-84 reference point plus north/east offsets
  and the ground velocity ``vx``, ``vy``), and ``UamRxFrame`` (a frame the acoustic modem
  received: its ``data`` is a :class:`~shoal.runtime.frames.Frame`);
- out: a ``Heartbeat`` a second (DUNE's UDP transport then sends it its messages), a
  ``PlanControl`` starting a ``FollowReference`` manoeuvre that follows this bridge, and at
  every tick a ``Reference`` (a point ahead, a speed and the depth), or with
  ``heading-speed`` a ``DesiredHeading``, ``DesiredSpeed`` and ``DesiredZ``; and its frame
  as a ``UamTxFrame`` broadcast (at every tick over ideal links, in its slot over TDMA), or,
  with ``peers`` / ``frames_port``, as a plain UDP datagram to each peer (frames heard on
  ``frames_port``).

The mission's plane is north (x) and east (y) in metres from ``origin``; its clock is
seconds since ``epoch`` (UNIX time, shared by the fleet); commands carry ``epoch + t`` as
their IMC timestamp. The outer loop's command u becomes the velocity the double integrator
reaches at the next tick, v_ref = v + u P, and the point ``lookahead`` seconds along it.
"""

from __future__ import annotations

import math
import select
import socket
import time
from dataclasses import dataclass, field

import imcpy
import numpy as np
from imcpy.coordinates import WGS84

from shoal.channels.tdma import Tdma
from shoal.errors import ArgumentError
from shoal.runtime.agent import Agent

#: IMC's broadcast address.
IMC_BROADCAST = 0xFFFF
#: Seconds between heartbeats.
HEARTBEAT_PERIOD = 1.0
#: Most datagrams taken before a tick is looked at (a flood cannot starve the controller).
MAX_DATAGRAMS_PER_WAKE = 1000


@dataclass(frozen=True)
class ImcSettings:
    """How the bridge maps the mission onto the vehicle.

    Attributes
    ----------
    origin : tuple of float
        Latitude and longitude (degrees) of the mission's (0, 0).
    epoch : float
        UNIX time (s) of the mission's t = 0.
    depth : float
        The depth held (m).
    output : str
        ``reference`` (a FollowReference manoeuvre) or ``heading-speed``.
    lookahead : float
        Seconds along v_ref to the reference point.
    system : int
        The bridge's IMC address.
    """

    origin: tuple[float, float]
    epoch: float
    depth: float = 0.0
    output: str = "reference"
    lookahead: float = 5.0
    system: int = 0x4001

    def __post_init__(self) -> None:
        lat, lon = self.origin
        if not (abs(lat) <= 90 and abs(lon) <= 180):
            raise ArgumentError(f"--origin {lat:g},{lon:g}: not a latitude and longitude")
        if self.output not in ("reference", "heading-speed"):
            raise ArgumentError(f"--output {self.output!r}: reference or heading-speed")
        if not (math.isfinite(self.lookahead) and self.lookahead > 0):
            raise ArgumentError(f"--lookahead {self.lookahead:g}: expected seconds > 0")
        if not 0 < self.system < IMC_BROADCAST:
            raise ArgumentError(f"--imc-id {self.system}: expected 1 to 65534")


@dataclass(eq=False)
class ImcBridge:
    """The agent and its vehicle's DUNE (module docstring).

    Parameters
    ----------
    agent : Agent
    dune : tuple
        DUNE's (host, port).
    settings : ImcSettings
    peers : tuple of (str, int)
        Frames over plain UDP: the other vehicles' frame ports (through the modem when
        neither ``peers`` nor ``frames_port`` is given).
    frames_port : int, optional
        The UDP port this vehicle hears frames on.
    """

    agent: Agent
    dune: tuple[str, int]
    settings: ImcSettings
    peers: tuple[tuple[str, int], ...] = ()
    frames_port: int | None = None
    #: The newest own state (time s, north/east position, velocity); messages sent.
    own: tuple[float, np.ndarray, np.ndarray] | None = field(default=None, init=False)
    sent: dict[str, int] = field(default_factory=dict, init=False)
    #: Ticks the bridge was too late for (it computes for the tick it is in instead).
    skipped: int = field(default=0, init=False)
    #: Mission time each frame kept was heard at.
    heard: list[float] = field(default_factory=list, init=False)
    _sock: socket.socket = field(init=False, repr=False)
    _frames: socket.socket | None = field(default=None, init=False, repr=False)
    _origin: tuple[float, float] = field(init=False, repr=False)
    _frame_sequence: int = field(default=0, init=False, repr=False)

    def __post_init__(self) -> None:
        if self.agent.scenario.dimension != 2:
            raise ArgumentError("the IMC bridge steers planar fleets (dimension = 2)")
        if self.agent.scenario.controller_period is None:
            raise ArgumentError("the IMC bridge ticks at the scenario's [controller] period")
        self._origin = (
            math.radians(self.settings.origin[0]),
            math.radians(self.settings.origin[1]),
        )
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind(("0.0.0.0", 0))
        if self.peers or self.frames_port is not None:
            self._frames = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            try:
                self._frames.bind(("0.0.0.0", self.frames_port or 0))
            except OSError as exc:
                self.close()
                raise ArgumentError(f"--frames-port {self.frames_port}: {exc.strerror}") from None

    def close(self) -> None:
        """Close the bridge's sockets."""
        self._sock.close()
        if self._frames is not None:
            self._frames.close()

    def now(self) -> float:
        """The mission time (s)."""
        return time.time() - self.settings.epoch

    def run(self, duration: float) -> None:
        """Run until mission time ``duration`` (s).

        Parameters
        ----------
        duration : float
        """
        period = self.agent.scenario.controller_period
        assert period is not None
        tick = max(0, math.ceil(self.now() / period - 1e-9))  # ticks k P, counted
        next_frame, next_beat, started = self._next_frame(self.now()), 0.0, False
        try:
            while tick * period <= duration + 1e-9:
                wake = min(tick * period, next_frame, next_beat)
                self._listen(max(0.0, wake - self.now()))
                t = self.now()
                if t >= next_beat:
                    self._send(imcpy.Heartbeat())
                    next_beat = t + HEARTBEAT_PERIOD
                if t >= next_frame and self.own is not None:
                    self._broadcast(next_frame)
                    next_frame = self._next_frame(next_frame + 1e-6)
                if t >= tick * period:
                    missed = math.floor(t / period + 1e-9) - tick
                    if missed > 0:  # late by whole ticks: compute for now, not the past
                        self.skipped += missed
                        tick += missed
                    if self.own is not None:
                        if not started and self.settings.output == "reference":
                            self._start_follow_reference()
                            started = True
                        self._command(tick * period, period)
                    tick += 1
        finally:
            self.close()

    def _next_frame(self, t: float) -> float:
        """When the vehicle next sends its frame: every tick, or its TDMA slot starts."""
        channel = self.agent.scenario.channel
        if isinstance(channel, Tdma):
            n, k = len(channel.order), channel.order.index(self.agent.index)
            rounds = math.ceil((t - k * channel.slot) / channel.round - 1e-9)
            return (max(rounds, 0) * n + k) * channel.slot
        period = self.agent.scenario.controller_period
        assert period is not None
        return math.ceil(t / period - 1e-9) * period

    def _listen(self, timeout: float) -> None:
        """Take every datagram waiting, and every one that comes within ``timeout`` s."""
        deadline = time.monotonic() + timeout
        for _ in range(MAX_DATAGRAMS_PER_WAKE):
            left = deadline - time.monotonic()
            sockets = [self._sock] if self._frames is None else [self._sock, self._frames]
            ready, _, _ = select.select(sockets, [], [], max(left, 0.0))
            if not ready:
                return
            for sock in ready:
                data, _ = sock.recvfrom(65536)
                if sock is self._sock:
                    self._take(data)
                elif self.agent.receive(data, self.now()) is not None:  # a frame over UDP
                    self.heard.append(self.now())

    def _take(self, data: bytes) -> None:
        """One IMC datagram: a navigation state or a modem frame; anything else is ignored."""
        try:
            message = imcpy.Packet.deserialize(data)
        except RuntimeError:  # imcpy: "invalid CRC", "buffer is too short", ...
            return
        if isinstance(message, imcpy.EstimatedState):
            north, east, _ = WGS84.displacement(*self._origin, 0.0, message.lat, message.lon, 0.0)
            position = np.array([north + message.x, east + message.y])
            self.own = (self.now(), position, np.array([message.vx, message.vy]))
        elif (
            isinstance(message, imcpy.UamRxFrame)
            and self.agent.receive(bytes(message.data), self.now()) is not None
        ):
            self.heard.append(self.now())

    def _command(self, t: float, period: float) -> None:
        """The tick's command, as a Reference or as heading, speed and depth."""
        assert self.own is not None
        _, position, velocity = self.own
        u = self.agent.step(t, (position, velocity))
        v_ref = velocity + u * period
        speed = float(np.hypot(*v_ref))
        z = imcpy.DesiredZ()
        z.value, z.z_units = self.settings.depth, imcpy.ZUnits.DEPTH
        desired_speed = imcpy.DesiredSpeed()
        desired_speed.value, desired_speed.speed_units = speed, imcpy.SpeedUnits.METERS_PS
        if self.settings.output == "reference":
            point = position + v_ref * self.settings.lookahead
            reference = imcpy.Reference()
            reference.lat, reference.lon = WGS84.displace(*self._origin, *point)
            reference.speed, reference.z = desired_speed, z
            bits = imcpy.Reference.FlagsBits
            reference.flags = int(bits.LOCATION) | int(bits.SPEED) | int(bits.Z)
            self._send(reference, t)
            return
        heading = imcpy.DesiredHeading()
        heading.value = math.atan2(v_ref[1], v_ref[0])
        for message in (heading, desired_speed, z):
            self._send(message, t)

    def _broadcast(self, t: float) -> None:
        """The vehicle's frame at ``t`` through the modem, to every vehicle."""
        assert self.own is not None
        _, position, velocity = self.own
        if self._frames is not None:  # plain UDP to every peer, the frame's bytes alone
            data = self.agent.frame_bytes(t, (position, velocity))
            for peer in self.peers:
                self._frames.sendto(data, peer)
            self.sent["UDP frame"] = self.sent.get("UDP frame", 0) + len(self.peers)
            return
        frame = imcpy.UamTxFrame()
        frame.seq, frame.sys_dst = self._frame_sequence % 65536, "broadcast"
        frame.data = self.agent.frame_bytes(t, (position, velocity))
        self._frame_sequence += 1
        self._send(frame, t)

    def _start_follow_reference(self) -> None:
        """A PlanControl that starts a FollowReference manoeuvre following this bridge."""
        follow = imcpy.FollowReference()
        follow.control_src, follow.control_ent = self.settings.system, 0xFF
        follow.timeout = 10.0 * (self.agent.scenario.controller_period or 1.0)
        follow.loiter_radius = 0.0
        plan = imcpy.PlanControl()
        plan.type, plan.op = (
            imcpy.PlanControl.TypeEnum.REQUEST,
            imcpy.PlanControl.OperationEnum.START,
        )
        plan.request_id, plan.plan_id, plan.arg = 1, f"shoal-{self.agent.vehicle}", follow
        self._send(plan)

    def _send(self, message: imcpy.Message, t: float | None = None) -> None:
        message.src, message.dst = self.settings.system, IMC_BROADCAST
        message.timestamp = time.time() if t is None else self.settings.epoch + t
        self._sock.sendto(imcpy.Packet.serialize(message), self.dune)
        self.sent[message.msg_name] = self.sent.get(message.msg_name, 0) + 1
