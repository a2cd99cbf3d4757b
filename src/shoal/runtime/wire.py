"""The messages between the sea and its vehicles' processes in ``shoal sitl`` (docs/runtime.md).

The sea process asks each vehicle, at a time t, for its frame, its command, or both, giving
it its own state (the navigation a vehicle reads from its sensors) and the frames the
water delivered to it since; the vehicle answers. Every message is, big-endian:

=========  =====  ==============================================================
field      bytes  content
=========  =====  ==============================================================
magic      4      ``SHL1``
session    8      the run's random session (a message of another run is refused)
kind       1      1 hello, 2 request, 3 answer, 4 bye, 5 farewell
sequence   4      a request's number, echoed by its answer
payload    ...    per kind (below)
crc        4      CRC-32 of the bytes before it
=========  =====  ==============================================================

A message that does not parse raises :class:`~shoal.errors.FrameError` and is counted by
whoever got it; nothing in one is executed.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, field

import numpy as np

from shoal.errors import FrameError

MAGIC = b"SHL1"
HELLO, REQUEST, ANSWER, BYE, FAREWELL = 1, 2, 3, 4, 5
#: Flags of a request: the vehicle's frame wanted; its command wanted.
WANT_FRAME, WANT_COMMAND = 1, 2
_HEAD = struct.Struct(">4s8sBI")


@dataclass(frozen=True)
class Request:
    """The sea to a vehicle: its state at ``time``, frames delivered, what is wanted.

    Attributes
    ----------
    time : float
        The simulated time (s).
    flags : int
        :data:`WANT_FRAME` and/or :data:`WANT_COMMAND`.
    position, velocity : numpy.ndarray
        The vehicle's own state, (axis,) each.
    frames : tuple of (float, bytes)
        Frames the water delivered since the last request, each with its arrival time.
    """

    time: float
    flags: int
    position: np.ndarray
    velocity: np.ndarray
    frames: tuple[tuple[float, bytes], ...] = ()


@dataclass(frozen=True)
class Answer:
    """A vehicle to the sea.

    Attributes
    ----------
    frame : bytes
        Its frame (empty when not wanted).
    command : numpy.ndarray
        Its commanded acceleration (axis,) (empty when not wanted).
    refused : int
        Datagrams and frames it refused so far.
    nominal : numpy.ndarray
        The protocol's command before its safety filter (``command`` itself without one).
    status : int
        Its filter's status bits at this tick (0 without one).
    """

    frame: bytes
    command: np.ndarray
    refused: int
    nominal: np.ndarray = field(default_factory=lambda: np.empty(0))
    status: int = 0


def pack(session: bytes, kind: int, sequence: int, payload: bytes = b"") -> bytes:
    """A whole message: head, payload, CRC-32.

    Parameters
    ----------
    session : bytes
        8 bytes.
    kind, sequence : int
    payload : bytes
    """
    body = _HEAD.pack(MAGIC, session, kind, sequence) + payload
    return body + struct.pack(">I", zlib.crc32(body))


def unpack(data: bytes, session: bytes) -> tuple[int, int, bytes]:
    """(kind, sequence, payload) of a message of this session.

    Parameters
    ----------
    data : bytes
    session : bytes

    Raises
    ------
    FrameError
        For anything else.
    """
    if len(data) < _HEAD.size + 4:
        raise FrameError(f"message: {len(data)} bytes is too short")
    body, (crc,) = data[:-4], struct.unpack(">I", data[-4:])
    if zlib.crc32(body) != crc:
        raise FrameError("message: CRC mismatch")
    magic, got, kind, sequence = _HEAD.unpack(body[: _HEAD.size])
    if magic != MAGIC or got != session or not HELLO <= kind <= FAREWELL:
        raise FrameError("message: not of this run")
    return kind, sequence, body[_HEAD.size :]


def request_payload(request: Request) -> bytes:
    """A request's payload.

    Parameters
    ----------
    request : Request
    """
    n = request.position.size
    out = struct.pack(
        f">dBB{n}d{n}dH",
        request.time,
        request.flags,
        n,
        *request.position,
        *request.velocity,
        len(request.frames),
    )
    for arrival, frame in request.frames:
        out += struct.pack(">dB", arrival, len(frame)) + frame
    return out


def parse_request(payload: bytes) -> Request:
    """The request in a payload.

    Parameters
    ----------
    payload : bytes

    Raises
    ------
    FrameError
        For a payload that is not one.
    """
    try:
        time, flags, n = struct.unpack_from(">dBB", payload)
        state = struct.unpack_from(f">{2 * n}dH", payload, 10)
        offset, frames = 10 + 16 * n + 2, []
        for _ in range(state[-1]):
            arrival, size = struct.unpack_from(">dB", payload, offset)
            frames.append((arrival, payload[offset + 9 : offset + 9 + size]))
            offset += 9 + size
    except struct.error as exc:
        raise FrameError(f"request: {exc}") from None
    if offset != len(payload) or not 1 <= n <= 3:
        raise FrameError("request: malformed")
    values = np.array(state[:-1], dtype=float)
    return Request(time, flags, values[:n], values[n:], tuple(frames))


def answer_payload(answer: Answer) -> bytes:
    """An answer's payload.

    Parameters
    ----------
    answer : Answer
    """
    n, k = answer.command.size, answer.nominal.size
    return (
        struct.pack(">BI", len(answer.frame), answer.refused)
        + answer.frame
        + struct.pack(f">B{n}dB{k}dB", n, *answer.command, k, *answer.nominal, answer.status)
    )


def parse_answer(payload: bytes) -> Answer:
    """The answer in a payload.

    Parameters
    ----------
    payload : bytes

    Raises
    ------
    FrameError
        For a payload that is not one.
    """
    try:
        size, refused = struct.unpack_from(">BI", payload)
        frame = payload[5 : 5 + size]
        (n,) = struct.unpack_from(">B", payload, 5 + size)
        command = struct.unpack_from(f">{n}d", payload, 6 + size)
        (k,) = struct.unpack_from(">B", payload, 6 + size + 8 * n)
        *nominal, status = struct.unpack_from(f">{k}dB", payload, 7 + size + 8 * n)
    except struct.error as exc:
        raise FrameError(f"answer: {exc}") from None
    if len(payload) != 8 + size + 8 * (n + k) or n > 3 or k > 3:
        raise FrameError("answer: malformed")
    return Answer(
        frame, np.array(command, dtype=float), refused, np.array(nominal, dtype=float), status
    )
