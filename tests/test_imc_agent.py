"""``shoal agent --imc`` against a fake DUNE written with imcpy.

The fake is this test: it binds a UDP port as DUNE does, sends the bridge EstimatedState
and one modem frame from a neighbour (UamRxFrame, or a plain UDP datagram to the bridge's
frame port), and checks every message the real command, in a subprocess, sends back:
heartbeats, the FollowReference plan, a command at every tick equal to what an Agent here
computes from the same inputs, and the bridge's own frames (through the modem as
UamTxFrame, or over UDP to its peer) in its TDMA slots.
"""

import math
import select
import socket
import subprocess
import sys
import time

import imcpy
import numpy as np
import pytest
from imcpy.coordinates import WGS84

from shoal.runtime import Agent, Frame
from shoal.scenario.load import packaged_text, parse_scenario

KEY = b"the fleet key of the survey"
ORIGIN = (41.185, -8.706)
POSITION, VELOCITY = np.array([3.0, -4.0]), np.array([0.5, 0.25])  # exact in IMC's fp32
TEXT = packaged_text("paper-sim1") + (
    '\n[controller]\nperiod = 0.1\n[channel]\nkind = "tdma"\nslot = 0.2\n'
)


def fake_dune(sock, proc, epoch, sc, frames=None):
    """Serve the bridge until it ends: every message it sent, and the neighbour's frame.

    With ``frames`` (the peer socket, the bridge's frame port) frames go over plain UDP:
    the bridge's own come in on the peer socket and are kept as their bytes.
    """
    origin = tuple(math.radians(x) for x in ORIGIN)
    got, bridge, next_state, neighbour = [], None, 0.0, None
    sockets = [sock] if frames is None else [sock, frames[0]]
    frame = Agent(sc, 1, key=KEY).frame_bytes(0.4, ([1.0, 2.0], [0.1, 0.0]))
    while proc.poll() is None and time.time() < epoch + 20:
        timeout = 0.02
        while ready := select.select(sockets, [], [], timeout)[0]:  # every datagram waiting
            for one in ready:
                data, source = one.recvfrom(65536)
                if one is sock:
                    bridge = source
                    got.append(imcpy.Packet.deserialize(data))
                else:
                    got.append(data)
            timeout = 0.0
        now = time.time()
        if bridge is not None and now >= next_state:
            state = imcpy.EstimatedState()
            state.lat, state.lon = origin
            state.x, state.y, state.depth = POSITION[0], POSITION[1], 2.0
            state.vx, state.vy = VELOCITY
            sock.sendto(imcpy.Packet.serialize(state), bridge)
            next_state = now + 0.05
        if bridge is not None and neighbour is None and now - epoch >= 0.5:
            if frames is None:
                rx = imcpy.UamRxFrame()
                rx.data, rx.sys_src, rx.sys_dst = frame, "shoal-1", "broadcast"
                sock.sendto(imcpy.Packet.serialize(rx), bridge)
            else:
                frames[0].sendto(frame, ("127.0.0.1", frames[1]))
            neighbour = (time.time() - epoch, frame)
    while ready := select.select(sockets, [], [], 0.2)[0]:  # what it sent before it ended
        for one in ready:
            data = one.recvfrom(65536)[0]
            got.append(imcpy.Packet.deserialize(data) if one is sock else data)
    return got, neighbour


def free_port():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@pytest.mark.parametrize(
    ("output", "udp"), [("reference", False), ("heading-speed", False), ("reference", True)]
)
def test_shoal_agent_drives_a_fake_dune(tmp_path, output, udp):
    sc = parse_scenario(TEXT)
    (tmp_path / "fleet.toml").write_text(TEXT)
    (tmp_path / "fleet.key").write_bytes(KEY)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    frames, extra = None, []
    if udp:  # frames over plain UDP: the fake is also the peer the bridge sends to
        peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        peer.bind(("127.0.0.1", 0))
        frames = (peer, free_port())
        extra = ["--peer", f"127.0.0.1:{peer.getsockname()[1]}", "--frames-port", frames[1]]
    epoch = time.time() + 6.0  # the bridge starts (imports, designs) before t = 0
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "shoal.cli",
            "agent",
            tmp_path / "fleet.toml",
            "--vehicle",
            "2",
            "--imc",
            f"127.0.0.1:{sock.getsockname()[1]}",
            "--origin",
            "41.185,-8.706",
            "--depth",
            "2",
            "--epoch",
            repr(epoch),
            "--key-file",
            tmp_path / "fleet.key",
            "--duration",
            "2.5",
            "--output",
            output,
            *map(str, extra),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    got, neighbour = fake_dune(sock, proc, epoch, sc, frames)
    out, err = proc.communicate(timeout=30)
    sock.close()
    assert proc.returncode == 0, err
    if udp:
        frames[0].close()
    names = [m.msg_name for m in got if not isinstance(m, bytes)]
    assert names.count("Heartbeat") >= 2 and neighbour is not None
    # what vehicle 2 must command: with vehicle 1's frame once it arrived, without before
    alone, heard = Agent(sc, 2, key=KEY), Agent(sc, 2, key=KEY)
    assert heard.receive(neighbour[1], neighbour[0]) is not None

    def expected(agent, t):
        v_ref = VELOCITY + agent.step(t, (POSITION, VELOCITY)) * 0.1
        if output == "reference":
            return np.array(WGS84.displace(*map(math.radians, ORIGIN), *(POSITION + 5.0 * v_ref)))
        return np.array([math.atan2(v_ref[1], v_ref[0]), math.hypot(*v_ref)])

    kind = "Reference" if output == "reference" else "DesiredHeading"
    messages = [m for m in got if not isinstance(m, bytes)]
    commands = [m for m in messages if m.msg_name == kind]
    speeds = [m.value for m in messages if m.msg_name == "DesiredSpeed"]
    ticks = [round((m.timestamp - epoch) / 0.1) for m in commands]
    # ticks of 0.1 s to the end (t = 2.5 s), one command each (a late bridge skips a tick)
    assert ticks == sorted(set(ticks)) and ticks[-1] == 25 and len(ticks) >= 10
    late = 0
    for k, message in enumerate(commands):
        t = round((message.timestamp - epoch) / 0.1) * 0.1
        assert abs(message.timestamp - epoch - t) < 1e-5  # on the tick grid (fp64 UNIX time)
        if output == "reference":
            value = np.array([message.lat, message.lon])
            assert message.z.value == 2.0 and message.z.z_units == imcpy.ZUnits.DEPTH
        else:
            value = np.array([message.value, speeds[k]])
        # lat, lon are fp64 in IMC (1e-12 rad is 6 um); heading and speed fp32
        tolerance = 1e-12 if output == "reference" else 1e-6
        options = [expected(alone, t), expected(heard, t)]
        assert min(np.max(np.abs(value - o)) for o in options) < tolerance, (t, value, options)
        if t > neighbour[0] + 0.3:  # the frame was in: only the second can hold
            late += 1
            assert np.max(np.abs(value - options[1])) < tolerance, (t, neighbour[0])
    assert late >= 5
    if output == "reference":
        plans = [m for m in messages if m.msg_name == "PlanControl"]
        assert len(plans) == 1 and plans[0].op == imcpy.PlanControl.OperationEnum.START
        assert plans[0].arg.msg_name == "FollowReference" and plans[0].arg.control_src == 0x4002
    # its own frames through the modem, in its slot (the second of each 1 s round)
    sent = [m for m in got if isinstance(m, bytes)]  # over UDP, the frame's bytes alone
    if not udp:  # through the modem
        assert not sent
        sent = [bytes(m.data) for m in messages if m.msg_name == "UamTxFrame"]
    decoded = [Frame.decode(data, KEY, heard.codec) for data in sent]
    times = [f.time for f in decoded]
    assert times[-2:] == [1.2, 2.2] and set(times) <= {0.2, 1.2, 2.2}
    assert all(f.vehicle == 2 and np.allclose(f.position, POSITION, atol=1e-4) for f in decoded)
    assert "ran to t = 2.5 s" in out
