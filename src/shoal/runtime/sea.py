"""The sea of ``shoal sitl``: hulls integrated by the engine, frames carried between vehicles.

:class:`SeaFleet` is the engine's remote fleet (:class:`shoal.sim.remote.RemoteFleet`): the
engine integrates every hull and, at each controller tick, asks the vehicles for their
commands through a :class:`Transport` (one process per vehicle over UDP,
:mod:`shoal.runtime.udp`, or the agents in this process, :class:`LocalTransport`). What the
water does with the frames is the scenario's channel:

- ideal links: at each tick every vehicle sends its frame of that instant, every receiver
  gets it before it computes;
- TDMA: in its slot a vehicle sends its frame, and it reaches exactly the receivers whose
  packet the channel's history took at that slot (its losses, range and quantiser: the
  frame's codec is the channel's); at t = 0 every receiver gets every sender's first frame,
  as the simulated receivers start holding every initial state. With a safety filter
  (lossless TDMA, ``sensing = "messages"``) every frame reaches every vehicle, as every
  packet reaches every simulated filter: the water is a broadcast medium.

A vehicle killed at T (``--kill``) is asked nothing from T on; the others stop hearing it.
"""

from __future__ import annotations

import time as wall
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from shoal.channels.tdma import Tdma
from shoal.channels.tdma_history import TdmaHistory
from shoal.runtime.agent import Agent
from shoal.runtime.wire import WANT_COMMAND, WANT_FRAME, Answer, Request
from shoal.scenario.load import Scenario
from shoal.sim.protocol import EdgeList
from shoal.sim.remote import FleetCommands

#: Two times closer than this (s) are one.
TIME_TOLERANCE = 1e-9


class Transport(Protocol):
    """How the sea reaches its vehicles (0-based)."""

    def ask(self, requests: dict[int, Request]) -> dict[int, Answer]:
        """Send each vehicle its request and collect every answer.

        Parameters
        ----------
        requests : dict
            Vehicle (0-based) -> its request.
        """
        ...

    def kill(self, vehicle: int) -> None:
        """End vehicle ``vehicle``'s controller (0-based).

        Parameters
        ----------
        vehicle : int
        """
        ...


def answer(agent: Agent, request: Request) -> Answer:
    """What an agent answers to a request: the frames taken, then its frame and command.

    Parameters
    ----------
    agent : Agent
    request : Request
    """
    for arrival, frame in request.frames:
        agent.receive(frame, arrival)
    state = (request.position, request.velocity)
    frame = agent.frame_bytes(request.time, state) if request.flags & WANT_FRAME else b""
    if not request.flags & WANT_COMMAND:
        return Answer(frame, np.empty(0), agent.guard.rejected + agent.ignored)
    command = agent.step(request.time, state)
    nominal = command if agent.nominal is None else agent.nominal
    return Answer(frame, command, agent.guard.rejected + agent.ignored, nominal, agent.status)


@dataclass(eq=False)
class LocalTransport:
    """The agents in this process, asked in turn (for tests and benchmarks).

    Parameters
    ----------
    agents : list of Agent
        One per vehicle, in order.
    """

    agents: list[Agent | None]

    def ask(self, requests: dict[int, Request]) -> dict[int, Answer]:
        """:meth:`Transport.ask`, by calling each agent.

        Parameters
        ----------
        requests : dict
            Vehicle (0-based) -> its request.
        """
        out = {}
        for i, request in requests.items():
            agent = self.agents[i]
            assert agent is not None, f"vehicle {i + 1} was killed"
            out[i] = answer(agent, request)
        return out

    def kill(self, vehicle: int) -> None:
        """:meth:`Transport.kill`: the agent is dropped.

        Parameters
        ----------
        vehicle : int
            0-based.
        """
        self.agents[vehicle] = None


@dataclass(eq=False)
class SeaFleet:
    """The remote fleet of a SITL run (module docstring).

    Parameters
    ----------
    scenario : Scenario
    transport : Transport
    kills : dict
        Vehicle (0-based) -> the time (s) its controller ends.
    realtime : float, optional
        Run against the wall clock, ``realtime`` simulated seconds per second (lockstep,
        as fast as the vehicles answer, when None).
    """

    scenario: Scenario
    transport: Transport
    kills: dict[int, float] = field(default_factory=dict)
    realtime: float | None = None
    #: Vehicles still running, frames carried and delivered, the worst lateness (s).
    alive: list[bool] = field(init=False)
    frames_sent: int = field(default=0, init=False)
    frames_delivered: int = field(default=0, init=False)
    refused: dict[int, int] = field(default_factory=dict, init=False)
    late: float = field(default=0.0, init=False)
    _edges: EdgeList = field(init=False, repr=False)
    _pending: list[list[tuple[float, bytes]]] = field(init=False, repr=False)
    _tdma: TdmaHistory | None = field(default=None, init=False, repr=False)
    _received: np.ndarray | None = field(default=None, init=False, repr=False)
    _wall_start: float = field(default=0.0, init=False, repr=False)

    def __post_init__(self) -> None:
        n = self.scenario.n_agents
        self.alive = [True] * n
        self._edges = EdgeList.from_topology(self.scenario.topology)
        self._pending = [[] for _ in range(n)]

    def start(self, position: np.ndarray, velocity: np.ndarray, history: Any) -> None:
        """:meth:`RemoteFleet.start`: over TDMA every receiver gets every first frame.

        Parameters
        ----------
        position, velocity : numpy.ndarray
            The fleet's state at t = 0, (agent, axis) each.
        history : object
            The channel's history (a :class:`TdmaHistory` over TDMA, else None).
        """
        self._wall_start = wall.perf_counter()
        if isinstance(history, TdmaHistory):
            self._tdma = history
            self._received = history.received.copy()
            frames = self._frames(0.0, range(self.scenario.n_agents), position, velocity)
            self._deliver(0.0, frames, np.ones(self._edges.senders.size, dtype=bool))

    def record(self, t: float, position: np.ndarray, velocity: np.ndarray, history: Any) -> None:
        """:meth:`RemoteFleet.record`: a TDMA slot's frame, to whom the channel took it.

        Parameters
        ----------
        t : float
            The step end (s).
        position, velocity : numpy.ndarray
            The fleet's state there, (agent, axis) each.
        history : object
            The channel's history, the packets of ``t`` taken.
        """
        if self._tdma is None or self._received is None:
            return
        channel = self.scenario.channel
        assert isinstance(channel, Tdma)
        self._kill_due(t)
        sender = channel.sender_at(t)
        got = self._tdma.received != self._received
        self._received = self._tdma.received.copy()
        if sender is None or not self.alive[sender]:
            return
        frames = self._frames(t, [sender], position, velocity)
        self._deliver(t, frames, got.reshape(-1))

    def commands(self, t: float, position: np.ndarray, velocity: np.ndarray) -> FleetCommands:
        """:meth:`RemoteFleet.commands`: every live vehicle's answer at tick ``t``.

        Parameters
        ----------
        t : float
            The tick (s).
        position, velocity : numpy.ndarray
            The fleet's state there, (agent, axis) each.
        """
        self._kill_due(t)
        self._pace(t)
        live = [i for i, up in enumerate(self.alive) if up]
        if self._tdma is None:  # ideal links: this instant's frames, before the commands
            frames = self._frames(t, live, position, velocity)
            self._deliver(t, frames, np.ones(self._edges.senders.size, dtype=bool))
        requests = {
            i: Request(t, WANT_COMMAND, position[i], velocity[i], tuple(self._pending[i]))
            for i in live
        }
        answers = self.transport.ask(requests)
        u, nominal = np.zeros_like(position), np.zeros_like(position)
        status = np.zeros(position.shape[0], dtype=np.int64)
        for i in live:
            self._pending[i] = []
            u[i], nominal[i], status[i] = answers[i].command, answers[i].nominal, answers[i].status
            self.refused[i] = answers[i].refused
        return FleetCommands(nominal, u, None if self.scenario.safety is None else status)

    def _frames(
        self, t: float, senders: Any, position: np.ndarray, velocity: np.ndarray
    ) -> dict[int, bytes]:
        """The frames of ``senders`` at ``t``, asked of them."""
        requests = {
            j: Request(t, WANT_FRAME, position[j], velocity[j], tuple(self._pending[j]))
            for j in senders
        }
        answers = self.transport.ask(requests)
        for j in senders:
            self._pending[j] = []
            self.refused[j] = answers[j].refused
        self.frames_sent += len(answers)
        return {j: a.frame for j, a in answers.items()}

    def _deliver(self, t: float, frames: dict[int, bytes], arrived: np.ndarray) -> None:
        """Each frame to the receivers of its sender's edges that ``arrived`` marks.

        With a safety filter, every frame to every live vehicle (module docstring).
        """
        if self.scenario.safety is not None:
            for sender, frame in frames.items():
                for receiver in range(self.scenario.n_agents):
                    if receiver != sender and self.alive[receiver]:
                        self._pending[receiver].append((t, frame))
                        self.frames_delivered += 1
            return
        for e, (receiver, sender) in enumerate(
            zip(self._edges.receivers, self._edges.senders, strict=True)
        ):
            if int(sender) in frames and arrived[e] and self.alive[int(receiver)]:
                self._pending[int(receiver)].append((t, frames[int(sender)]))
                self.frames_delivered += 1

    def _kill_due(self, t: float) -> None:
        for vehicle, when in self.kills.items():
            if self.alive[vehicle] and t >= when - TIME_TOLERANCE:
                self.transport.kill(vehicle)
                self.alive[vehicle] = False
                self._pending[vehicle] = []

    def _pace(self, t: float) -> None:
        if self.realtime is None:
            return
        ahead = self._wall_start + t / self.realtime - wall.perf_counter()
        if ahead > 0:
            wall.sleep(ahead)
        else:
            self.late = max(self.late, -ahead)
