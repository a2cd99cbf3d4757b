"""The controller on the vehicle: what runs outside the simulator (docs/runtime.md).

:class:`Agent` is one vehicle's certified controller with no simulator inside: frames in
(:meth:`Agent.receive`), a command out (:meth:`Agent.step`), its own frame to send
(:meth:`Agent.broadcast`). The frames (:mod:`.frames`) fit one WHOI Micro-Modem rate-0
frame for a planar vehicle, are quantised by the TDMA channel's codec, and carry a CRC and
a fleet key's truncated HMAC; replays are refused. :mod:`.sitl` runs a fleet of agents as
processes over UDP against a simulated sea. It may import every layer up to
:mod:`shoal.mission`; nothing imports it but the CLI.
"""

from shoal.runtime.agent import Agent
from shoal.runtime.frames import Frame, FrameGuard

__all__ = ["Agent", "Frame", "FrameGuard"]
