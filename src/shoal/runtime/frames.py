"""Frames for acoustic modems: a vehicle's time-stamped state in at most 32 bytes.

One WHOI Micro-Modem rate-0 frame is 32 bytes, an EvoLogics instant message 64. A planar
frame (docs/runtime.md) is, big-endian:

==========  =====  ==============================================================
field       bytes  content
==========  =====  ==============================================================
head        1      version (high nibble, 1), a signed flag (bit 2), axes (bits 0-1)
vehicle     1      the sender, 1..255
time        4      milliseconds since the mission's start (unsigned: 49.7 days)
state       4 n    position then velocity per axis: 32-bit codes (below)
tag         8      with a fleet key: HMAC-SHA256 of the bytes before it, truncated
crc         2      CRC-16/CCITT-FALSE of the bytes before it
==========  =====  ==============================================================

24 bytes unsigned, 32 signed for n = 2 axes. Each state value is quantised exactly as the
TDMA channel's ``quantize`` does (:class:`shoal.channels.packet_loss.Quantizer`, 31 bits
over +-span: q = 2 span / 2^31, rounded to the nearest quantum and clipped to the span), and
sent as its code k + 2^30 in [0, 2^31]: decoding gives back ``Quantizer.apply`` to the bit.
The default spans, 100 km and 100 m/s, make quanta of 0.09 mm and 0.09 um/s.

A CRC-16 detects every single-bit and every two-bit error in a frame this short; the tag
makes a frame from outside the fleet (another key, or none) fail; :class:`FrameGuard`
refuses a frame no newer than the last accepted from its sender (a replay). Decoding any
bytes raises only :class:`~shoal.errors.FrameError`.
"""

from __future__ import annotations

import binascii
import hashlib
import hmac
import math
import struct
from dataclasses import dataclass, field

import numpy as np

from shoal.channels.packet_loss import Quantizer
from shoal.errors import FrameError

#: Frame format version.
VERSION = 1
#: Bits per state value (its code takes one more: the clip at +span is a code of its own).
FIELD_BITS = 31
#: Default spans of the fields: position (m) and velocity (m/s).
POSITION_SPAN = 1e5
VELOCITY_SPAN = 100.0
#: The largest vehicle number a frame carries (one byte).
MAX_VEHICLE = 255
#: Bytes of the truncated HMAC-SHA256 tag.
TAG_BYTES = 8
#: The frame's codec unless told otherwise: 31 bits over the default spans.
DEFAULT_CODEC = Quantizer(FIELD_BITS, POSITION_SPAN, VELOCITY_SPAN)
#: The largest time a frame carries (s): 2^32 - 1 milliseconds.
MAX_TIME = (2**32 - 1) / 1000.0


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE (polynomial 0x1021, initial 0xFFFF) of ``data``.

    The standard library's ``binascii.crc_hqx`` is this CRC from the initial value given.

    Parameters
    ----------
    data : bytes
    """
    return binascii.crc_hqx(data, 0xFFFF)


@dataclass(frozen=True)
class Frame:
    """One vehicle's state at one time, as it goes over the modem.

    Parameters
    ----------
    vehicle : int
        The sender, numbered from 1 (at most 255).
    time : float
        When the state was measured (s since the mission's start; sent to the millisecond).
    position, velocity : tuple of float
        Earth-frame outer-loop state, one value per axis (1 to 3 axes).
    """

    vehicle: int
    time: float
    position: tuple[float, ...]
    velocity: tuple[float, ...]

    def encode(
        self,
        key: bytes | None = None,
        codec: Quantizer = DEFAULT_CODEC,
    ) -> bytes:
        """The frame's bytes: 24 for a planar vehicle, 32 with a fleet key.

        Parameters
        ----------
        key : bytes, optional
            The fleet's key: the frame is signed with it.
        codec : Quantizer
            The fields' bits (at most 31) and spans (m, m/s): values beyond a span are
            clipped to it. 31 bits over +-100 km and +-100 m/s by default; a TDMA
            channel's own ``quantize`` when the frame stands for its packet.

        Raises
        ------
        FrameError
            A vehicle outside 1..255, a time outside [0, MAX_TIME], 0 or more than 3
            axes, or a value that is not finite.
        """
        n = len(self.position)
        if not 1 <= self.vehicle <= MAX_VEHICLE:
            raise FrameError(f"frame: vehicle {self.vehicle} is outside 1..255")
        if not (math.isfinite(self.time) and 0.0 <= self.time <= MAX_TIME):
            raise FrameError(f"frame: time {self.time} s is outside [0, {MAX_TIME:.0f}] s")
        if not 1 <= n <= 3 or len(self.velocity) != n:
            raise FrameError(f"frame: {n} position and {len(self.velocity)} velocity values")
        values = np.array([*self.position, *self.velocity], dtype=float)
        if not np.isfinite(values).all():
            raise FrameError("frame: a position or velocity that is not finite")
        spans = _spans(n, _checked(codec))
        codes = np.round(codec.apply(values, spans) / _steps(codec, spans)).astype(np.int64)
        head = (VERSION << 4) | ((key is not None) << 2) | n
        body = struct.pack(">BBI", head, self.vehicle, round(self.time * 1000.0))
        body += b"".join(struct.pack(">I", int(c) + 2 ** (FIELD_BITS - 1)) for c in codes)
        if key is not None:
            body += _tag(key, body)
        return body + struct.pack(">H", crc16(body))

    @classmethod
    def decode(
        cls,
        data: bytes,
        key: bytes | None = None,
        codec: Quantizer = DEFAULT_CODEC,
    ) -> Frame:
        """The frame in ``data``, checked: its size, version, CRC, tag and fields.

        Parameters
        ----------
        data : bytes
        key : bytes, optional
            The fleet's key: a frame not signed with it is refused (and a signed frame is
            refused without one).
        codec : Quantizer
            The codec it was encoded with.

        Raises
        ------
        FrameError
            For any bytes that are not a frame of this fleet (the only exception).
        """
        if not isinstance(data, bytes | bytearray):
            raise FrameError(f"frame: expected bytes, got {type(data).__name__}")
        data = bytes(data)
        if len(data) < 8:
            raise FrameError(f"frame: {len(data)} bytes is too short")
        head = data[0]
        n, signed = head & 0b11, bool(head & 0b100)
        if head >> 4 != VERSION or head & 0b1000 or not 1 <= n <= 3:
            raise FrameError(f"frame: unknown head byte 0x{head:02x}")
        size = 6 + 8 * n + (TAG_BYTES if signed else 0) + 2
        if len(data) != size:
            raise FrameError(f"frame: {len(data)} bytes; a {n}-axis frame has {size}")
        body, (crc,) = data[:-2], struct.unpack(">H", data[-2:])
        if crc16(body) != crc:
            raise FrameError("frame: CRC mismatch (corrupted)")
        if signed != (key is not None):
            raise FrameError(
                "frame: signed, and no key to check it" if signed else "frame: not signed"
            )
        if key is not None:
            state_end = len(body) - TAG_BYTES
            if not hmac.compare_digest(_tag(key, body[:state_end]), body[state_end:]):
                raise FrameError("frame: tag mismatch (not from this fleet)")
        _, vehicle, millis = struct.unpack(">BBI", body[:6])
        if vehicle == 0:
            raise FrameError("frame: vehicle 0")
        # in Python floats: code * quantum is the one rounding numpy would make (per value)
        limit = 2 ** (_checked(codec).bits - 1)
        quanta = [codec.step(codec.position_span)] * n + [codec.step(codec.velocity_span)] * n
        values = []
        for raw, quantum in zip(
            struct.unpack(f">{2 * n}I", body[6 : 6 + 8 * n]), quanta, strict=True
        ):
            code = raw - 2 ** (FIELD_BITS - 1)
            if abs(code) > limit:
                raise FrameError("frame: a state code past its span")
            values.append(code * quantum)
        return cls(vehicle, millis / 1000.0, tuple(values[:n]), tuple(values[n:]))


@dataclass
class FrameGuard:
    """A receiver's memory of each sender's newest frame: replays are refused.

    Parameters
    ----------
    key : bytes, optional
        The fleet's key.
    codec : Quantizer
        The fleet's codec (:meth:`Frame.encode`).
    """

    key: bytes | None = None
    codec: Quantizer = DEFAULT_CODEC
    #: Each sender's newest accepted time (s).
    newest: dict[int, float] = field(default_factory=dict, init=False)
    #: How many frames were refused.
    rejected: int = field(default=0, init=False)

    def accept(self, data: bytes) -> Frame:
        """The frame in ``data``, if it is well formed, the fleet's and newer than the last.

        Parameters
        ----------
        data : bytes

        Raises
        ------
        FrameError
            As :meth:`Frame.decode`, or for a frame no newer than its sender's last.
        """
        try:
            frame = Frame.decode(data, self.key, self.codec)
        except FrameError:
            self.rejected += 1
            raise
        return self.admit(frame)

    def admit(self, frame: Frame) -> Frame:
        """``frame`` (decoded already) if it is newer than its sender's last.

        Parameters
        ----------
        frame : Frame

        Raises
        ------
        FrameError
            For a frame no newer than its sender's last (a replay).
        """
        last = self.newest.get(frame.vehicle, -1.0)
        if frame.time <= last:
            self.rejected += 1
            raise FrameError(
                f"frame: vehicle {frame.vehicle} at t = {frame.time:g} s is no newer than "
                f"its last ({last:g} s): a replay"
            )
        self.newest[frame.vehicle] = frame.time
        return frame


def _checked(codec: Quantizer) -> Quantizer:
    """``codec`` if its fields fit a frame's 32-bit codes and its spans are numbers."""
    if not 1 <= codec.bits <= FIELD_BITS:
        raise FrameError(f"frame: {codec.bits}-bit fields; a frame carries 1 to {FIELD_BITS}")
    for name, span in (
        ("position_span", codec.position_span),
        ("velocity_span", codec.velocity_span),
    ):
        if not (math.isfinite(span) and span > 0):
            raise FrameError(f"frame: {name} {span} is not a positive number")
    return codec


def _spans(n: int, codec: Quantizer) -> np.ndarray:
    return np.array([codec.position_span] * n + [codec.velocity_span] * n)


def _steps(codec: Quantizer, spans: np.ndarray) -> np.ndarray:
    return np.array([codec.step(float(s)) for s in spans])


def _tag(key: bytes, body: bytes) -> bytes:
    return hmac.new(key, body, hashlib.sha256).digest()[:TAG_BYTES]
