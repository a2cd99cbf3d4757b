"""The controller on the vehicle: what runs outside the simulator (docs/runtime.md).

Owns the frames vehicles send each other over an acoustic modem (:mod:`.frames`: at most
32 bytes for a planar vehicle, quantised by the TDMA channel's codec, a CRC, a fleet key's
truncated HMAC, replays refused). It may import every layer up to :mod:`shoal.mission`;
nothing imports it but the CLI.
"""

from shoal.runtime.frames import Frame, FrameGuard

__all__ = ["Frame", "FrameGuard"]
