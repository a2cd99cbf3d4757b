"""The closed loop: vehicles driven by the formation protocol over a channel."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from shoal.channels.base import Channel
from shoal.channels.ideal import IDEAL
from shoal.sim.command_hold import CommandHold
from shoal.sim.edge_schedule import EdgeSchedule
from shoal.sim.protocol import EdgeList, formation_control
from shoal.sim.remote import RemoteFleet
from shoal.sim.safety import Safety
from shoal.sim.safety_filter import count_step, filter_commands
from shoal.sim.safety_packets import SafetyPackets
from shoal.vehicles import Vehicle
from shoal.vehicles.base import State


@dataclass(frozen=True, eq=False)
class SafetyLog:
    """What the safety filter did over a run, per run of a batch.

    Attributes
    ----------
    step_bits : numpy.ndarray
        (runs, agent) each vehicle's status bits over the step under way (any stage).
    counts : numpy.ndarray
        (runs, 3) int: the steps with an infeasible QP somewhere, with more pair rows than a
        vehicle keeps (:data:`shoal.sim.safety_agent.MAX_ROWS`), and with a pair of two
        infeasible vehicles (uncovered: the guarantee does not hold there).
    """

    step_bits: np.ndarray
    counts: np.ndarray

    @classmethod
    def for_runs(cls, runs: int, agents: int) -> SafetyLog:
        """An empty log of ``runs`` runs of ``agents`` vehicles.

        Parameters
        ----------
        runs : int
            The batch's runs (1 for a single run).
        agents : int
            The vehicles of a run.
        """
        return cls(np.zeros((runs, agents), dtype=np.int64), np.zeros((runs, 3), dtype=np.int64))

    def end_step(self) -> None:
        """Count the step just taken, and start the next (as the compiled loop counts)."""
        count_step(self.step_bits, self.counts)


@dataclass(frozen=True, eq=False)
class ClosedLoop:
    """Vehicles plus protocol: ``(t, state, m) -> (d state / dt, commanded acceleration)``.

    Attributes
    ----------
    vehicle : Vehicle
    edges : EdgeList
        Receiver-row edges of the topology.
    K1, K2 : numpy.ndarray
        (2,) shared by every run, or (batch, 2).
    weights : numpy.ndarray or None
        Per-run edge weights (batch, edge); the topology's own when None.
    channel : channel value
        What each receiver holds of each sender (:mod:`shoal.channels.base`: ideal, delay,
        tdma).
    safety : Safety or None
        The safety filter between the protocol and the vehicles (None: no filter).
    safety_log : SafetyLog or None
        Where the filter's infeasible steps are counted (with ``safety``).
    schedule : EdgeSchedule or None
        A graph that changes at event times; ``weights`` is then its live array, which
        :meth:`at_knot` changes in place at a step's end (None: one fixed graph).
    hold : CommandHold or None
        A sampled-data controller: the command computed at its ticks and held between them
        (None: the command at every stage, continuous time).
    remote : RemoteFleet or None
        Controllers run outside the engine (one process per vehicle): at each tick the
        commands are theirs, not the protocol's here (None: the engine's own protocol).
    packets : SafetyPackets or None
        What a filter that knows the others from packets knows (None: by range).
    """

    vehicle: Vehicle
    edges: EdgeList
    K1: np.ndarray
    K2: np.ndarray
    weights: np.ndarray | None = None
    channel: Channel = IDEAL
    safety: Safety | None = None
    safety_log: SafetyLog | None = None
    schedule: EdgeSchedule | None = None
    hold: CommandHold | None = None
    remote: RemoteFleet | None = None
    packets: SafetyPackets | None = None

    def at_knot(self, t: float, state: State) -> None:
        """A step (or a compiled block) ended at ``t`` (s): the graph in force after it.

        Parameters
        ----------
        t : float
        state : State
            The fleet's state there.
        """
        schedule = self.schedule
        if schedule is None:
            return
        piece = schedule.piece_at(t)
        if piece != schedule.current[0]:  # the state is read only where the graph changes
            schedule.change(piece, t, *self.vehicle.outer_state(state))

    def errors(
        self, state: State, m: tuple[np.ndarray, np.ndarray, np.ndarray]
    ) -> tuple[np.ndarray, np.ndarray]:
        """The formation errors x_i - m_ix and v_i - m_iv, (..., agent, axis) each.

        Parameters
        ----------
        state : State
            The fleet's state tuple.
        m : tuple of numpy.ndarray
            m_x, m_v and m_v' at that time, (..., agent, axis) each.
        """
        position, velocity = self.vehicle.outer_state(state)
        return position - m[0], velocity - m[1]

    def start_history(self, state: State, m: tuple[np.ndarray, np.ndarray, np.ndarray]) -> Any:
        """The channel's history of the run, started from theta(0) (None if it keeps none).

        Parameters
        ----------
        state : State
            The fleet's state at t = 0.
        m : tuple of numpy.ndarray
            The formation at t = 0.
        """
        position, velocity = self.vehicle.outer_state(state)
        history = self.channel.history(
            position - m[0], velocity - m[1], self.edges, position, velocity
        )
        if self.remote is not None:
            self.remote.start(position, velocity, history)
        if self.packets is not None:
            self.packets.start(position, velocity)
        return history

    def record(
        self, history: Any, t: float, state: State, m: tuple[np.ndarray, np.ndarray, np.ndarray]
    ) -> None:
        """Give the channel's history the fleet at a step end (packets sent there).

        Parameters
        ----------
        history : object
            The channel's history of the run (:meth:`start_history`).
        t : float
            The step end (s).
        state : State
            The fleet's state there.
        m : tuple of numpy.ndarray
            The formation there.
        """
        position, velocity = self.vehicle.outer_state(state)
        history.add(t, position - m[0], velocity - m[1], position, velocity)
        if self.remote is not None:
            self.remote.record(t, position, velocity, history)
        if self.packets is not None:
            self.packets.add(t, position, velocity)

    def command(
        self,
        state: State,
        m: tuple[np.ndarray, np.ndarray, np.ndarray],
        t: float | np.ndarray = 0.0,
        history: Any = None,
    ) -> np.ndarray:
        """The protocol's u for every agent (paper Eq. 14) over the channel.

        Parameters
        ----------
        state : State
            The fleet's state tuple.
        m : tuple of numpy.ndarray
            m_x, m_v and m_v' at that time, (..., agent, axis) each.
        t : float or numpy.ndarray
            The time (s), or the output times of a time-stacked state.
        history : object, optional
            The channel's history of the run (:meth:`start_history`), for channels that
            hold the past.
        """
        return self.filtered_command(state, m, t, history)[1]

    def filtered_command(
        self,
        state: State,
        m: tuple[np.ndarray, np.ndarray, np.ndarray],
        t: float | np.ndarray = 0.0,
        history: Any = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """The protocol's u, the command after the safety filter, and the filter's status bits.

        Without a filter the command is the protocol's u itself and the status None.

        Parameters
        ----------
        state, m, t, history
            As :meth:`command`.
        """
        if self.remote is not None:  # the vehicles' own controllers, at a tick
            remote = self.remote.commands(float(t), *self.vehicle.outer_state(state))
            return remote.nominal, remote.command, remote.status
        nominal = self.nominal_command(state, m, t, history)
        if self.safety is None:
            return nominal, nominal, None
        position, velocity = self.vehicle.outer_state(state)
        seen = None if self.packets is None else self.packets.seen(t, np.shape(nominal))
        filtered, status = filter_commands(
            position, velocity, m[2], nominal, self.safety.settings(), seen
        )
        return nominal, filtered, status

    def nominal_command(
        self,
        state: State,
        m: tuple[np.ndarray, np.ndarray, np.ndarray],
        t: float | np.ndarray = 0.0,
        history: Any = None,
    ) -> np.ndarray:
        """The protocol's own u (paper Eq. 14), before any safety filter.

        Parameters
        ----------
        state, m, t, history
            As :meth:`command`.
        """
        ex, ev = self.errors(state, m)
        held_x, held_v = self.channel.heard(ex, ev, self.edges, t, history)
        return formation_control(
            ex,
            ev,
            held_x,
            held_v,
            self.edges,
            _per_run(self.K1, ex),
            _per_run(self.K2, ex),
            m[2],
            weights=_per_run(self.weights, ex),
        )

    def __call__(
        self,
        t: float,
        state: State,
        m: tuple[np.ndarray, np.ndarray, np.ndarray],
        history: Any = None,
    ) -> tuple[State, np.ndarray]:
        """Return the state derivative and the command u at time t, given formation values m.

        Parameters
        ----------
        t : float
            The time (s).
        state : State
            The fleet's state tuple.
        m : tuple of numpy.ndarray
            m_x, m_v and m_v' at ``t``.
        history : object, optional
            The channel's history of the run.
        """
        hold = self.hold
        if hold is not None and not hold.due(t):  # between two ticks: the command held
            assert hold.held is not None
            held = hold.held[1]
            return self.vehicle.derivative(t, state, held), held
        nominal, u, status = self.filtered_command(state, m, t, history)
        if hold is not None:
            hold.take(t, nominal, u, status)
        if status is not None and self.safety_log is not None:
            self.safety_log.step_bits[:] |= status.reshape(self.safety_log.step_bits.shape)
        return self.vehicle.derivative(t, state, u), u

    def end_step(self) -> None:
        """Close a step of the integrator: the safety filter's counts, the hold's stage."""
        if self.safety_log is not None:
            self.safety_log.end_step()
        if self.hold is not None:
            self.hold.end_step()


def _per_run(rows: np.ndarray | None, like: np.ndarray) -> np.ndarray | None:
    """Per-run rows (batch, k) repeated over any axis in front of the batch (e.g. time).

    Rows of length 1 (or a 1-D value) are shared and pass through.
    """
    if rows is None or rows.ndim == 1 or rows.shape[0] == 1:
        return rows
    runs = rows.shape[0]
    leading = like.size // (like.shape[-1] * like.shape[-2] * runs)
    return np.tile(rows, (leading, 1)) if leading > 1 else rows
