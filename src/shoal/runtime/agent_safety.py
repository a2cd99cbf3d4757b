"""One vehicle's safety filter over what its frames told it (docs/safety.md, docs/runtime.md).

The engine's filter with ``sensing = "messages"`` is, per vehicle, a function of its own
state and of every other vehicle's last packet: the packet's position moved on with its
velocity to now, and its age. :class:`FrameFilter` keeps each vehicle's newest frame and
calls that very function, :func:`shoal.sim.safety_agent.filter_agent` (compiled once, one
implementation), for its own vehicle: the same robust rows, the same exact QP, the same
fallback. As in the engine there is no second pass (taking over a squeezed neighbour's
pairs needs its command, a message the frames do not carry): an infeasible QP is counted
as uncovered. A vehicle not heard from yet is not in the filter (the engine's vehicles all
know each other's starts, which a fleet gets from the first round of frames).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from shoal.channels.ideal import Ideal
from shoal.channels.packet_loss import Quantizer
from shoal.errors import ScenarioError
from shoal.runtime.fleet_rules import fleet_codec
from shoal.scenario.load import Scenario
from shoal.sim.safety import Safety
from shoal.sim.safety_agent import INFEASIBLE, MAX_ROWS, UNCOVERED, filter_agent
from shoal.sim.safety_packets import messages_refusal, packet_errors


@dataclass(eq=False)
class FrameFilter:
    """Vehicle ``index``'s filter over the frames of a fleet of ``agents`` (module docstring).

    Parameters
    ----------
    safety : Safety
        The filter the design resolved (``sensing = "messages"``).
    index : int
        The vehicle, 0-based.
    agents : int
        The fleet's size.
    """

    safety: Safety
    index: int
    agents: int
    #: Each vehicle's newest frame: position, velocity (1, N, 2) and its time (N,) (NaN: none).
    position: np.ndarray = field(init=False)
    velocity: np.ndarray = field(init=False)
    sent: np.ndarray = field(init=False)
    _settings: np.ndarray = field(init=False, repr=False)
    _rows: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not self.safety.messages:
            raise ScenarioError(
                f"{self.safety.where}.sensing",
                'a vehicle\'s own filter knows the others from their frames: sensing = "messages"'
                " (by range the filter has a fleet-wide second pass no vehicle computes alone)",
            )
        self.position = np.zeros((1, self.agents, 2))
        self.velocity = np.zeros((1, self.agents, 2))
        self.sent = np.full(self.agents, np.nan)
        self._settings = self.safety.settings()
        self._rows = np.empty((MAX_ROWS + 4, 3))

    def take(self, sender: int, time: float, position: np.ndarray, velocity: np.ndarray) -> None:
        """Keep vehicle ``sender``'s frame measured at ``time`` (s) if it is its newest.

        Parameters
        ----------
        sender : int
            0-based.
        time : float
        position, velocity : numpy.ndarray
            (2,) each.
        """
        if sender != self.index and not self.sent[sender] >= time:
            self.position[0, sender], self.velocity[0, sender] = position, velocity
            self.sent[sender] = time

    def filtered(
        self,
        t: float,
        position: np.ndarray,
        velocity: np.ndarray,
        nominal: np.ndarray,
        accelerations: np.ndarray,
    ) -> tuple[np.ndarray, int]:
        """The filtered command at ``t`` (s) and the filter's status bits.

        Parameters
        ----------
        t : float
        position, velocity : numpy.ndarray
            The vehicle's own state, (2,) each.
        nominal : numpy.ndarray
            The protocol's command (2,).
        accelerations : numpy.ndarray
            Every vehicle's formation acceleration m_j' at ``t`` (N, 2).
        """
        i, n = self.index, self.agents
        known = np.flatnonzero(np.isfinite(self.sent))
        age = np.zeros((1, n))
        age[0, known] = np.maximum(t - self.sent[known], 0.0)
        seen_p = self.position + age[:, :, None] * self.velocity
        own_p, own_v, u = (np.zeros((1, n, 2)) for _ in range(3))
        own_p[0, i], own_v[0, i], u[0, i] = position, velocity, nominal
        start = np.zeros((1, n + 1), dtype=np.int64)
        start[0, i + 1 :] = known.size
        status = filter_agent(
            0,
            i,
            own_p,
            own_v,
            (seen_p, self.velocity, age),
            np.ascontiguousarray(accelerations, dtype=float).reshape(1, n, 2),
            u,
            self._settings,
            start,
            known.astype(np.int64),
            self._rows,
            np.zeros((1, n), dtype=np.int64),
            u,
        )
        if status & INFEASIBLE:  # no second pass: the squeezed vehicle's pairs are nobody's
            status |= UNCOVERED
        return u[0, i].copy(), int(status)


def runtime_filter(
    scenario: Scenario, safety: Safety, index: int, codec: Quantizer | None = None
) -> FrameFilter:
    """Vehicle ``index``'s filter, where its frames bound what it knows: lossless TDMA.

    Its rows also cover the frames' rounding
    (:func:`shoal.sim.safety_packets.packet_errors`: about 4e-8 m and 7e-8 m/s with 31-bit
    fields over 64 m and 100 m/s), as the engine's do over quantised TDMA.

    Parameters
    ----------
    scenario : Scenario
    safety : Safety
        The design's filter.
    index : int
        0-based.
    codec : Quantizer, optional
        The frames' fields (:func:`shoal.runtime.fleet_rules.fleet_codec` by default).
    """
    why = (
        "over ideal links the engine's filter senses by range, with a fleet-wide second pass"
        if isinstance(scenario.channel, Ideal)
        else messages_refusal(safety, scenario.channel, bool(scenario.events.events))
    )
    if why is not None:
        raise ScenarioError(f"{safety.where}.sensing", why)
    position_error, velocity_error = packet_errors(
        fleet_codec(scenario) if codec is None else codec
    )
    own = dataclasses.replace(
        safety, packet_position_error=position_error, packet_velocity_error=velocity_error
    )
    return FrameFilter(own, index, scenario.n_agents)


__all__ = ["FrameFilter", "runtime_filter"]
