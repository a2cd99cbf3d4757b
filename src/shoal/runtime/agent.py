"""One vehicle's controller, outside the simulator: frames in, a command out (docs/runtime.md).

An :class:`Agent` is vehicle i of a scenario. It keeps the newest frame of each vehicle it
hears (its in-neighbours of the scenario's graph: a zero-order hold, as the TDMA channel's
receivers do), and at each tick computes paper Eq. 14 with the very function the engine
compiles, :func:`shoal.sim.protocol.protocol_kernel`, over the neighbours it holds:

    u_i = K1 (theta_i - m_i) + K2 sum_j w_ij ((theta_j(s_j) - m_j(s_j)) - (theta_i - m_i)) + m_iv'

where s_j is the time sender j's frame was measured. A neighbour silent for longer than
``silence`` seconds is left out of the sum, as a lost vehicle's links are in a ``lose``
event. The scenario's own ``[[events]]`` and ``[switching]`` schedule are followed: at each
tick the weights of its links are those of the graph in force then (the engine's
:class:`shoal.sim.edge_schedule.EdgeSchedule`). With a ``[safety]`` table (``sensing =
"messages"`` over TDMA) the command then goes through the vehicle's own safety filter,
over the newest frame of every vehicle it hears
(:class:`shoal.runtime.agent_safety.FrameFilter`: the engine's function). The formation,
the graph, the gains and the filter are the scenario's and its design's; nothing else is
shared with the fleet but frames.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from shoal.channels.packet_loss import Quantizer
from shoal.errors import ArgumentError, FrameError, ScenarioError
from shoal.formation.base import FormationState
from shoal.mission.design import design
from shoal.runtime.agent_safety import FrameFilter, runtime_filter
from shoal.runtime.fleet_rules import check_runtime_scenario, default_silence, fleet_codec
from shoal.runtime.frames import MAX_VEHICLE, Frame, FrameGuard
from shoal.scenario.load import Scenario
from shoal.sim.edge_schedule import EdgeSchedule
from shoal.sim.protocol import EdgeList, protocol_kernel
from shoal.sim.safety import Safety


@dataclass(frozen=True)
class Held:
    """What a vehicle holds of one neighbour: its newest frame's errors.

    Attributes
    ----------
    time : float
        When the frame was measured (s).
    position_error, velocity_error : numpy.ndarray
        theta_j - m_j at that time, (axis,) each.
    """

    time: float
    position_error: np.ndarray
    velocity_error: np.ndarray


@dataclass(eq=False)
class Agent:
    """Vehicle ``vehicle`` (from 1) of ``scenario``, as its own controller (module docstring).

    Parameters
    ----------
    scenario : Scenario
        The fleet's scenario: its graph, formation, gains and channel.
    vehicle : int
        This vehicle's number, from 1.
    key : bytes, optional
        The fleet's key: frames are signed, and unsigned or foreign ones refused.
    gains : tuple of numpy.ndarray, optional
        (K1, K2), when the design is at hand; designed from the scenario otherwise.
    silence : float, optional
        Seconds after its newest frame that a neighbour is left out of the sum
        (:func:`shoal.runtime.fleet_rules.default_silence` by default; ``math.inf``: never).
    safety : Safety, optional
        The filter the design resolved, for a scenario with ``[safety]`` (designed from the
        scenario otherwise).
    """

    scenario: Scenario
    vehicle: int
    key: bytes | None = None
    gains: tuple[np.ndarray, np.ndarray] | None = None
    silence: float | None = None
    safety: Safety | None = None
    #: Its safety filter (None without ``[safety]``); the last tick's protocol command and
    #: the filter's status bits there.
    filter: FrameFilter | None = field(default=None, init=False)
    nominal: np.ndarray | None = field(default=None, init=False)
    status: int = field(default=0, init=False)
    #: The frames' codec (:func:`shoal.runtime.fleet_rules.fleet_codec`), the guard that
    #: checks them.
    codec: Quantizer = field(init=False)
    guard: FrameGuard = field(init=False)
    #: Each neighbour's newest frame (0-based sender -> Held), and frames from others.
    held: dict[int, Held] = field(default_factory=dict, init=False)
    ignored: int = field(default=0, init=False)
    #: The last own state given (time, position, velocity).
    own: tuple[float, np.ndarray, np.ndarray] | None = field(default=None, init=False)
    _senders: np.ndarray = field(init=False, repr=False)
    _weights: np.ndarray = field(init=False, repr=False)
    _schedule: EdgeSchedule | None = field(default=None, init=False, repr=False)
    _own_edges: slice = field(default_factory=lambda: slice(0), init=False, repr=False)
    _heard_from: frozenset[int] = field(init=False, repr=False)
    _k1: np.ndarray = field(init=False, repr=False)
    _k2: np.ndarray = field(init=False, repr=False)
    _last_formation: tuple[float, FormationState] | None = field(
        default=None, init=False, repr=False
    )

    def __post_init__(self) -> None:
        check_runtime_scenario(self.scenario)
        n = self.scenario.n_agents
        if not (isinstance(self.vehicle, int) and 1 <= self.vehicle <= n):
            raise ArgumentError(f"vehicle {self.vehicle!r} is not one of the fleet's 1..{n}")
        if n > MAX_VEHICLE:
            raise ScenarioError(
                "topology", f"{n} vehicles: a frame names its sender in one byte (at most 255)"
            )
        if self.silence is not None and not self.silence >= 0:
            raise ArgumentError(f"silence {self.silence!r}: expected seconds >= 0")
        wants_filter = self.scenario.safety is not None and self.safety is None
        if self.gains is None or wants_filter:
            cert = design(self.scenario, capability=False, resilience=False)
            if cert.K2 is None:
                raise ScenarioError("gains.K2", "cannot be designed without a spanning tree")
            self.gains = (cert.K1, cert.K2) if self.gains is None else self.gains
            self.safety = cert.safety.safety if cert.safety is not None else self.safety
        self.codec = fleet_codec(self.scenario)
        if self.scenario.safety is not None:
            assert self.safety is not None
            self.filter = runtime_filter(self.scenario, self.safety, self.index, self.codec)
        self._k1 = np.ascontiguousarray(np.asarray(self.gains[0], float).reshape(1, 2))
        self._k2 = np.ascontiguousarray(np.asarray(self.gains[1], float).reshape(1, 2))
        edges = EdgeList.from_topology(self.scenario.topology)
        lo, hi = edges.indptr[self.index], edges.indptr[self.index + 1]
        self._senders = edges.senders[lo:hi].copy()  # in the engine's summation order
        self._weights = edges.weights[lo:hi].copy()
        self._heard_from = frozenset(int(j) for j in self._senders)
        events = self.scenario.events
        if events.events or events.start_cut:
            self._schedule = EdgeSchedule.build(events, edges, None)
            self._own_edges = slice(int(lo), int(hi))
        if self.silence is None:
            self.silence = default_silence(self.scenario)
        self.guard = FrameGuard(self.key, self.codec)
        self._protocol(
            np.zeros(self.scenario.dimension),
            np.zeros(self.scenario.dimension),
            [],
            np.zeros(self.scenario.dimension),
        )  # compiled (or loaded) now, not at t = 0

    @property
    def index(self) -> int:
        """The vehicle, 0-based."""
        return self.vehicle - 1

    @property
    def neighbours(self) -> tuple[int, ...]:
        """The vehicles it hears, numbered from 1."""
        return tuple(int(j) + 1 for j in self._senders)

    def receive(self, frame: bytes | Frame, t: float) -> Frame | None:
        """Take a frame heard at ``t`` (s): the frame if it was kept, None if refused.

        A frame that is not well formed, not the fleet's or no newer than its sender's last
        is refused (counted in ``guard.rejected``); one from a vehicle not heard in the
        graph is ignored (counted in ``ignored``).

        Parameters
        ----------
        frame : bytes or Frame
            What the modem delivered (bytes), or a decoded frame.
        t : float
            When it arrived (s).
        """
        try:
            got = self.guard.admit(frame) if isinstance(frame, Frame) else self.guard.accept(frame)
        except FrameError:
            return None
        sender = got.vehicle - 1
        n = self.scenario.n_agents
        if len(got.position) != self.scenario.dimension:
            self.ignored += 1
            return None
        sensed = self.filter is not None and sender != self.index and sender < n
        if sensed:  # every vehicle's newest frame, for the filter
            assert self.filter is not None
            self.filter.take(sender, got.time, np.asarray(got.position), np.asarray(got.velocity))
        if sender not in self._heard_from:
            self.ignored += 0 if sensed else 1
            return got if sensed else None
        m = self._formation(got.time)
        self.held[sender] = Held(
            got.time,
            np.asarray(got.position) - m.position[sender],
            np.asarray(got.velocity) - m.velocity[sender],
        )
        return got

    def heard(self, t: float) -> list[int]:
        """The neighbours (0-based, in the graph's order) in the sum at ``t`` (s).

        Parameters
        ----------
        t : float
        """
        assert self.silence is not None
        limit = t - self.silence - 1e-9
        return [
            k
            for k, j in enumerate(self._senders)
            if int(j) in self.held and self.held[int(j)].time >= limit
        ]

    def step(self, t: float, own_state: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
        """The commanded acceleration at tick ``t`` (s): paper Eq. 14, then the filter, (axis,).

        Parameters
        ----------
        t : float
            The tick.
        own_state : tuple of numpy.ndarray
            This vehicle's position and velocity (axis,) each, in the earth frame.
        """
        position, velocity = self._own(t, own_state)
        n_axes, i = self.scenario.dimension, self.index
        m = self._formation(t)
        live = self.heard(t)
        hx = np.empty((1, len(live), n_axes))
        hv = np.empty((1, len(live), n_axes))
        for row, k in enumerate(live):
            held = self.held[int(self._senders[k])]
            hx[0, row], hv[0, row] = held.position_error, held.velocity_error
        self.nominal = self._protocol(
            position - m.position[i],
            velocity - m.velocity[i],
            live,
            m.acceleration[i],
            hx,
            hv,
            self.weights_at(t),
        )
        if self.filter is None:
            return self.nominal
        command, self.status = self.filter.filtered(
            t, position, velocity, self.nominal, m.acceleration
        )
        return command

    def _protocol(
        self,
        ex: np.ndarray,
        ev: np.ndarray,
        live: list[int],
        acceleration: np.ndarray,
        hx: np.ndarray | None = None,
        hv: np.ndarray | None = None,
        weights: np.ndarray | None = None,
    ) -> np.ndarray:
        """Eq. 14 by the engine's compiled kernel, over the ``live`` neighbours held."""
        n_axes = ex.size
        weights = self._weights if weights is None else weights
        out = np.empty((1, 1, n_axes))
        protocol_kernel(
            ex.reshape(1, 1, n_axes),
            ev.reshape(1, 1, n_axes),
            np.empty((1, 0, n_axes)) if hx is None else hx,
            np.empty((1, 0, n_axes)) if hv is None else hv,
            np.arange(len(live), dtype=np.int64),
            np.array([0, len(live)], dtype=np.int64),
            np.ascontiguousarray(weights[live].reshape(1, len(live))),
            self._k1,
            self._k2,
            np.ascontiguousarray(acceleration.reshape(1, 1, n_axes)),
            out,
        )
        return out[0, 0].copy()

    def weights_at(self, t: float) -> np.ndarray:
        """The weights of the links it hears, in the graph in force at ``t`` (s).

        Parameters
        ----------
        t : float
        """
        if self._schedule is None:
            return self._weights
        return self._schedule.pieces[self._schedule.piece_at(t), 0, self._own_edges]

    def broadcast(self, t: float, own_state: tuple[np.ndarray, np.ndarray] | None = None) -> Frame:
        """The vehicle's frame at ``t`` (s): its state then (or the last one given).

        Parameters
        ----------
        t : float
        own_state : tuple of numpy.ndarray, optional
            Position and velocity at ``t``; the last given to :meth:`step` by default.
        """
        if own_state is not None:
            position, velocity = self._own(t, own_state)
        elif self.own is None:
            raise ArgumentError(f"vehicle {self.vehicle} has no state to broadcast yet")
        else:
            _, position, velocity = self.own
        return Frame(self.vehicle, t, tuple(position.tolist()), tuple(velocity.tolist()))

    def frame_bytes(
        self, t: float, own_state: tuple[np.ndarray, np.ndarray] | None = None
    ) -> bytes:
        """:meth:`broadcast` encoded with the fleet's key and codec.

        Parameters
        ----------
        t, own_state
            As :meth:`broadcast`.
        """
        return self.broadcast(t, own_state).encode(self.key, self.codec)

    def _formation(self, t: float) -> FormationState:
        """The formation at ``t``, evaluated once per distinct time (a tick's frames share theirs)."""
        if self._last_formation is None or self._last_formation[0] != t:
            self._last_formation = (t, self.scenario.formation.evaluate(t))
        return self._last_formation[1]

    def _own(
        self, t: float, own_state: tuple[np.ndarray, np.ndarray]
    ) -> tuple[np.ndarray, np.ndarray]:
        n_axes = self.scenario.dimension
        position, velocity = (np.asarray(v, dtype=float).reshape(n_axes) for v in own_state)
        self.own = (float(t), position, velocity)
        return position, velocity
