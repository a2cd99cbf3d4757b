"""The vehicles of ``shoal sitl`` as processes, reached over UDP on 127.0.0.1.

:class:`UdpFleet` is a :class:`shoal.runtime.sea.Transport`: it starts one
:mod:`shoal.runtime.vehicle_process` per vehicle, waits for each one's hello, and then, for
each round of requests, sends them all before it collects the answers (the vehicles compute
at once, as a fleet does). A datagram the sea cannot place (not from a vehicle's port, not
of this run, not the answer awaited) is refused and counted. With ``fuzz`` it sends, before
each round, garbage to every port at that many datagrams per simulated second: random
bytes, frame-sized strings whose CRC is right, messages of another run, and replays of
frames a vehicle already took.
"""

from __future__ import annotations

import os
import secrets
import shutil
import socket
import struct
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from shoal.errors import FrameError, ShoalError
from shoal.runtime.frames import crc16
from shoal.runtime.vehicle_process import KEY_VARIABLE, SESSION_VARIABLE, SILENCE_VARIABLE
from shoal.runtime.wire import (
    ANSWER,
    BYE,
    FAREWELL,
    HELLO,
    REQUEST,
    Answer,
    Request,
    pack,
    parse_answer,
    request_payload,
    unpack,
)

#: Seconds the vehicles' processes may take to start (import, load, design).
START_TIMEOUT = 180.0
#: Seconds a vehicle may take to answer one request.
ANSWER_TIMEOUT = 60.0


class SitlError(ShoalError):
    """A vehicle's process failed, or did not answer in time."""


@dataclass(eq=False)
class UdpFleet:
    """One process per vehicle over UDP (module docstring); a context manager.

    Parameters
    ----------
    scenario : str
        The scenario file (absolute) or packaged name each process loads.
    n_agents : int
    key : bytes
        The fleet's key (frames are signed with it).
    silence : float, optional
        The agents' silence (their default when None).
    fuzz : float
        Garbage datagrams per simulated second to every port (0: none).
    """

    scenario: str
    n_agents: int
    key: bytes
    silence: float | None = None
    fuzz: float = 0.0
    #: Datagrams the sea refused, fuzz datagrams sent, each vehicle's refusals at the end.
    refused: int = field(default=0, init=False)
    fuzz_sent: int = field(default=0, init=False)
    farewell: dict[int, int] = field(default_factory=dict, init=False)
    _session: bytes = field(default_factory=lambda: secrets.token_bytes(8), init=False)
    _sock: socket.socket | None = field(default=None, init=False, repr=False)
    _fuzz_sock: socket.socket | None = field(default=None, init=False, repr=False)
    _procs: dict[int, subprocess.Popen] = field(default_factory=dict, init=False, repr=False)
    _address: dict[int, tuple[str, int]] = field(default_factory=dict, init=False, repr=False)
    _logs: Path | None = field(default=None, init=False, repr=False)
    _sequence: int = field(default=0, init=False, repr=False)
    _fuzz_rounds: int = field(default=0, init=False, repr=False)
    _taken: dict[int, bytes] = field(default_factory=dict, init=False, repr=False)
    _rng: np.random.Generator = field(
        default_factory=lambda: np.random.default_rng(), init=False, repr=False
    )

    def __enter__(self) -> UdpFleet:
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind(("127.0.0.1", 0))
        self._fuzz_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._logs = Path(tempfile.mkdtemp(prefix="shoal-sitl-"))
        env = dict(os.environ)
        env[KEY_VARIABLE], env[SESSION_VARIABLE] = self.key.hex(), self._session.hex()
        if self.silence is not None:
            env[SILENCE_VARIABLE] = repr(self.silence)
        port = str(self._sock.getsockname()[1])
        try:
            self._start(env, port)
        except BaseException:
            self.close(graceful=False)
            raise
        return self

    def _start(self, env: dict[str, str], port: str) -> None:
        """Start every vehicle's process and wait for its hello."""
        assert self._logs is not None
        for i in range(self.n_agents):
            with open(self._logs / f"vehicle-{i + 1}.log", "wb") as log:
                self._procs[i] = subprocess.Popen(
                    [
                        sys.executable,
                        "-m",
                        "shoal.runtime.vehicle_process",
                        self.scenario,
                        str(i + 1),
                        port,
                    ],
                    env=env,
                    stdin=subprocess.DEVNULL,
                    stdout=log,
                    stderr=log,
                )
        self._hellos()

    def __exit__(self, kind: type[BaseException] | None, *exc: object) -> None:
        self.close(graceful=kind is None)  # after an error or Ctrl-C: no goodbyes

    def _hellos(self) -> None:
        assert self._sock is not None
        deadline = time.monotonic() + START_TIMEOUT
        while len(self._address) < self.n_agents:
            self._check_alive(deadline, "starting")
            message = self._receive(0.5)
            if message is None:
                continue
            kind, vehicle, _, source = message
            if kind == HELLO and 1 <= vehicle <= self.n_agents:
                self._address[vehicle - 1] = source
            else:
                self.refused += 1

    def _receive(self, timeout: float) -> tuple[int, int, bytes, tuple[str, int]] | None:
        """The next message of this run within ``timeout`` s: (kind, number, payload, source).

        None when nothing came; a datagram that is not of this run is refused and counted.
        """
        assert self._sock is not None
        self._sock.settimeout(timeout)
        while True:
            try:
                data, source = self._sock.recvfrom(65536)
            except TimeoutError:
                return None
            try:
                return (*unpack(data, self._session), source)
            except FrameError:
                self.refused += 1

    def _check_alive(self, deadline: float, doing: str) -> None:
        for i, proc in self._procs.items():
            if proc.poll() is not None:
                raise SitlError(f"vehicle {i + 1}'s process ended while {doing}: {self._tail(i)}")
        if time.monotonic() > deadline:
            raise SitlError(f"the vehicles did not answer in time while {doing}")

    def _tail(self, i: int) -> str:
        assert self._logs is not None
        lines = (self._logs / f"vehicle-{i + 1}.log").read_text(errors="replace").splitlines()
        return lines[-1] if lines else "no output"

    def ask(self, requests: dict[int, Request]) -> dict[int, Answer]:
        """:meth:`Transport.ask`: all sent, then all answers collected.

        Parameters
        ----------
        requests : dict
            Vehicle (0-based) -> its request.
        """
        assert self._sock is not None
        self._sequence = (self._sequence + 1) % 2**32
        if requests and self.fuzz > 0:
            self._send_fuzz(next(iter(requests.values())).time)
        for i, request in requests.items():
            self._sock.sendto(
                pack(self._session, REQUEST, self._sequence, request_payload(request)),
                self._address[i],
            )
            if request.frames:
                self._taken[i] = request.frames[-1][1]
        vehicle_of = {address: i for i, address in self._address.items()}
        answers: dict[int, Answer] = {}
        deadline = time.monotonic() + ANSWER_TIMEOUT
        while len(answers) < len(requests):
            message = self._receive(1.0)
            if message is None:
                self._check_alive(deadline, f"answering at t = {requests[min(requests)].time:g} s")
                continue
            kind, sequence, payload, source = message
            i = vehicle_of.get(source)
            try:
                if i is None or kind != ANSWER or sequence != self._sequence:
                    raise FrameError("message: not an answer awaited")
                answers[i] = parse_answer(payload)
            except FrameError:
                self.refused += 1
        return answers

    def kill(self, vehicle: int) -> None:
        """:meth:`Transport.kill`: the process is killed (SIGKILL) and reaped.

        Parameters
        ----------
        vehicle : int
            0-based.
        """
        proc = self._procs.pop(vehicle)
        proc.kill()
        proc.wait()
        self._address.pop(vehicle)

    def close(self, graceful: bool = True) -> None:
        """Say goodbye to every vehicle, take its last count, end every process.

        Parameters
        ----------
        graceful : bool
            Whether to say goodbye and wait for each count (False: kill them at once).
        """
        if not graceful:
            self._address.clear()  # nobody is waited for: every process is killed below
        if self._sock is not None:
            for i, address in self._address.items():
                if self._procs[i].poll() is None:
                    self._sock.sendto(pack(self._session, BYE, 0), address)
            self._farewells()
            self._sock.close()
            self._sock = None
        if self._fuzz_sock is not None:
            self._fuzz_sock.close()
            self._fuzz_sock = None
        for i, proc in self._procs.items():
            try:  # one that never said hello is not waited for
                proc.wait(timeout=10.0 if i in self._address else 0.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        if self._logs is not None:
            shutil.rmtree(self._logs, ignore_errors=True)
            self._logs = None

    def _farewells(self) -> None:
        assert self._sock is not None
        vehicle_of = {address: i for i, address in self._address.items()}
        deadline = time.monotonic() + 10.0
        while len(self.farewell) < len(self._address) and time.monotonic() < deadline:
            message = self._receive(0.5)
            if message is None:
                continue
            kind, count, _, source = message
            if kind == FAREWELL and source in vehicle_of:
                self.farewell[vehicle_of[source]] = count
            else:
                self.refused += 1

    def _send_fuzz(self, t: float) -> None:
        """The garbage due by simulated time ``t``, to every vehicle's port and the sea's."""
        assert self._sock is not None and self._fuzz_sock is not None
        due = int(self.fuzz * t + 1e-9) - self._fuzz_rounds
        targets = [*self._address.items(), (-1, self._sock.getsockname())]
        self._fuzz_rounds += max(due, 0)
        for _ in range(max(due, 0)):
            for i, address in targets:
                self._fuzz_sock.sendto(self._garbage(i), address)
                self.fuzz_sent += 1

    def _garbage(self, vehicle: int) -> bytes:
        rng = self._rng
        kind = int(rng.integers(4))
        if kind == 3 and vehicle in self._taken:  # a frame it took already: a replay
            return self._taken[vehicle]
        if kind == 2:  # a message of another run
            return pack(secrets.token_bytes(8), ANSWER, 0, secrets.token_bytes(16))
        if kind == 1:  # frame-sized, its CRC right: the head or the tag must refuse it
            body = secrets.token_bytes(int(rng.choice([22, 30])))
            return body + struct.pack(">H", crc16(body))
        return secrets.token_bytes(int(rng.integers(1, 81)))
