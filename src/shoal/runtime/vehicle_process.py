"""One vehicle of ``shoal sitl`` as a process: an :class:`Agent` answering the sea over UDP.

Started by :class:`shoal.runtime.udp.UdpFleet` as ``python -m
shoal.runtime.vehicle_process SCENARIO VEHICLE SEA_PORT``, with the fleet's key, the run's
session and the silence in the environment (never on the command line). It binds a port on
127.0.0.1, says hello to the sea and answers its requests until told goodbye. A datagram
from anywhere else is taken as a frame heard from the water (and refused unless it is one
of the fleet's, newer than its sender's last); one from the sea that does not parse is
refused; both are counted and reported to the sea with every answer.
"""

from __future__ import annotations

import dataclasses
import os
import socket
import sys

from shoal.errors import FrameError
from shoal.runtime.agent import Agent
from shoal.runtime.sea import answer
from shoal.runtime.wire import (
    ANSWER,
    BYE,
    FAREWELL,
    HELLO,
    REQUEST,
    answer_payload,
    pack,
    parse_request,
    unpack,
)
from shoal.scenario.load import load_scenario

#: Seconds without a word from the sea after which the vehicle gives up.
IDLE_TIMEOUT = 300.0
#: The environment variables the sea passes its secrets in.
KEY_VARIABLE, SESSION_VARIABLE, SILENCE_VARIABLE = (
    "SHOAL_SITL_KEY",
    "SHOAL_SITL_SESSION",
    "SHOAL_SITL_SILENCE",
)


def serve(agent: Agent, sock: socket.socket, sea: tuple[str, int], session: bytes) -> int:
    """Answer the sea until it says goodbye (0) or falls silent (3).

    Parameters
    ----------
    agent : Agent
    sock : socket.socket
        Bound on 127.0.0.1.
    sea : tuple
        The sea's address.
    session : bytes
        The run's session.
    """
    refused, now = 0, 0.0
    sock.settimeout(IDLE_TIMEOUT)
    sock.sendto(pack(session, HELLO, agent.vehicle), sea)
    while True:
        try:
            data, source = sock.recvfrom(65536)
        except TimeoutError:
            return 3
        if source != sea:  # heard from the water, not from the sea's own channel
            agent.receive(data, now)
            continue
        try:
            kind, sequence, payload = unpack(data, session)
            if kind == BYE:
                counts = agent.guard.rejected + agent.ignored + refused
                sock.sendto(pack(session, FAREWELL, counts), sea)
                return 0
            if kind != REQUEST:
                raise FrameError("message: not a request")
            request = parse_request(payload)
        except FrameError:
            refused += 1
            continue
        now = request.time
        reply = answer(agent, request)
        reply = dataclasses.replace(reply, refused=reply.refused + refused)
        sock.sendto(pack(session, ANSWER, sequence, answer_payload(reply)), sea)


def main(argv: list[str] | None = None) -> int:
    """The process's entry (module docstring).

    Parameters
    ----------
    argv : list of str, optional
        SCENARIO VEHICLE SEA_PORT (``sys.argv[1:]`` by default).
    """
    source, vehicle, port = sys.argv[1:] if argv is None else argv
    key = bytes.fromhex(os.environ[KEY_VARIABLE])
    session = bytes.fromhex(os.environ[SESSION_VARIABLE])
    silence = os.environ.get(SILENCE_VARIABLE)
    agent = Agent(
        load_scenario(source),
        int(vehicle),
        key=key,
        silence=None if silence is None else float(silence),
    )
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return serve(agent, sock, ("127.0.0.1", int(port)), session)


if __name__ == "__main__":
    sys.exit(main())
