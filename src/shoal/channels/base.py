"""The channel contract: what each receiver holds of each sender when the protocol runs.

A channel value (a :class:`Channel`) has a numpy side, :meth:`Channel.heard` (for the general
integrators), and may have a compiled twin, :meth:`Channel.fast_path` (for the compiled RK4
loop, which is generated from it). The protocol (:func:`shoal.sim.protocol.protocol_agent`)
reads the held formation errors of each edge's sender: per agent (``hx[b, j]``, the same for every receiver of j) or per
edge (``hx[b, e]``, what this receiver holds). A channel that delays, samples or drops
packets holds something other than the sender's current errors, and carries its own
state (buffers, last-received values, random generators) through the loop.

Each kind is one module of :mod:`shoal.channels` (ideal links in :mod:`.ideal`) whose class
derives from :class:`Channel` and fills in what it must; the defaults here are a memoryless
channel's.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from numba import njit

from shoal.errors import ScenarioError

if TYPE_CHECKING:
    from shoal.certify.channel import ChannelCertificate
    from shoal.certify.links import Links
    from shoal.formation.base import Formation
    from shoal.graph.topology import Topology


@njit(cache=True, nogil=True, inline="always")
def no_record(t, ex, ev, channel_state):
    """A channel that keeps nothing at the step ends.

    Parameters
    ----------
    t : float
        The step end (s).
    ex, ev : (B, N, A)
        The errors there.
    channel_state : tuple
        The channel's state arrays.
    """
    return None


def check_channel_step(channel: Channel, dt: float, where: str) -> None:
    """Refuse a step longer than the channel allows (its ``max_step()``), naming ``where``.

    Parameters
    ----------
    channel : channel value
        The channel of the run.
    dt : float
        The integrator's step (s).
    where : str
        The key named in the error (``simulation.dt`` in a scenario, ``dt`` in the API).
    """
    longest = channel.max_step()
    if longest is not None and dt > longest * (1.0 + 1e-12):
        raise ScenarioError(
            where,
            f"{dt:g} s is too long for the channel ({channel.describe()}): at most {longest:g} s",
        )


@dataclass(frozen=True)
class ChannelFastPath:
    """A channel's compiled twin.

    A channel without memory gives its ``state`` directly. A channel with memory (its
    ``history`` is not None) gives ``bind``: the loop starts the run's history in numpy
    (:meth:`~shoal.sim.closed_loop.ClosedLoop.start_history`) and ``bind`` turns it into
    the arrays the compiled functions read and write, views of the history itself, so
    that the history after the run is the one the numpy path would have kept. Two ways
    for the history to take the fleet's state at step ends: ``record``, compiled and
    called after every step (a delay's buffer), or ``stops``: the compiled blocks end at
    the channel's :meth:`knots`, where the history's own numpy ``add`` runs (TDMA packets,
    with their losses and quantisation, once per slot).

    Attributes
    ----------
    kind : str
        A short identifier, part of the generated loop's name.
    heard : numba function
        ``heard(ex, ev, state, t) -> (hx, hv)``: the errors each receiver holds of each
        sender at stage time t, each (batch, agent, axis), or (batch, edge, axis) when
        ``per_edge``.
    state : object
        The channel's state (an array or a tuple of arrays), carried through the loop;
        ignored when ``bind`` is given.
    per_edge : bool
        Whether ``heard`` gives one value per edge (batch, edge, axis) rather than one per
        sender (batch, agent, axis).
    holds_own : bool
        Whether every receiver holds the senders' own current errors (``heard`` returns
        its arguments): the loop then passes them to the protocol directly.
    record : numba function or None
        ``record(t, ex, ev, state)`` after every step, with the errors at its end.
    bind : callable or None
        ``bind(history, steps, edges) -> state`` for a run of ``steps`` steps over the
        graph's :class:`~shoal.sim.protocol.EdgeList`.
    stops : bool
        Whether the blocks end at the channel's knots for the history's ``add``.
    """

    kind: str
    heard: Any
    state: Any
    per_edge: bool = False
    holds_own: bool = False
    record: Any = None
    bind: Callable[[Any, int, Any], Any] | None = None
    stops: bool = False


class Channel(ABC):
    """What the engine, the certificates, the memory count and the CLI need of a channel.

    A kind is a frozen dataclass deriving from this, with a ``kind`` (its registry name), a
    ``from_scenario`` builder, :meth:`heard`, :meth:`links` and :meth:`describe`; a kind with
    memory also overrides :meth:`history`, :meth:`memoryless`, :meth:`max_step`,
    :meth:`knots` and :meth:`memory_parts`, and a kind with a compiled twin
    :meth:`fast_path`. The parameters are documented here once; implementations refer here.
    """

    #: The registry name (the scenario file's ``[channel] kind``).
    kind: ClassVar[str]

    @classmethod
    @abstractmethod
    def from_scenario(cls, options: dict, context: Any) -> Channel:
        """Build from a ``[channel]`` table.

        Parameters
        ----------
        options : dict
            The ``[channel]`` table without its ``kind`` key.
        context : BuildContext
            Fleet size, axes, duration and environment.
        """

    @abstractmethod
    def heard(
        self,
        ex: np.ndarray,
        ev: np.ndarray,
        edges: Any,
        t: float | np.ndarray = 0.0,
        history: Any = None,
    ) -> tuple[np.ndarray | None, np.ndarray | None]:
        """What each edge's receiver holds of its sender, (..., edge, axis) each.

        ``None, None`` means the senders' own current values (read without a copy).

        Parameters
        ----------
        ex, ev : numpy.ndarray
            The senders' formation errors, (..., agent, axis).
        edges : EdgeList
            The graph's edges (:class:`~shoal.sim.protocol.EdgeList`).
        t : float or numpy.ndarray
            The time (s).
        history : object, optional
            The run's history (:meth:`history`).
        """

    @abstractmethod
    def links(self, topology: Topology) -> Links | None:
        """The plain values its certificate reads (:mod:`shoal.certify.links`).

        None for a kind no certificate reads: it then overrides :meth:`certify`.

        Parameters
        ----------
        topology : Topology
            The communication graph.
        """

    @abstractmethod
    def describe(self) -> str:
        """One line for summaries."""

    def certify(
        self,
        K1: np.ndarray,
        K2: np.ndarray,
        topology: Topology,
        eigenvalues: np.ndarray | None,
        stable: bool | None,
        formation: Formation | None = None,
    ) -> ChannelCertificate:
        """The certificate over these links (:func:`shoal.certify.over_links.certificate_over`).

        Parameters
        ----------
        K1, K2 : numpy.ndarray
            The gains.
        topology : Topology
            The communication graph.
        eigenvalues : numpy.ndarray or None
            The non-zero Laplacian eigenvalues (None above the dense limit).
        stable : bool or None
            Theorem 1's stability over ideal links.
        formation : Formation, optional
            The scenario's formation (its nominal spacing sets range losses).
        """
        from shoal.certify.over_links import certificate_over

        return certificate_over(
            self.links(topology), K1, K2, topology, eigenvalues, stable, formation
        )

    def history(
        self,
        ex: np.ndarray,
        ev: np.ndarray,
        edges: Any,
        position: np.ndarray | None = None,
        velocity: np.ndarray | None = None,
    ) -> Any:
        """The run's history of past errors, started at t = 0 (none by default).

        Parameters
        ----------
        ex, ev : numpy.ndarray
            The errors at t = 0.
        edges : EdgeList
            The graph's edges.
        position, velocity : numpy.ndarray, optional
            The vehicles' states at t = 0.
        """
        return None

    def memoryless(self) -> bool:
        """Whether what is heard depends only on the present (True by default)."""
        return True

    def max_step(self) -> float | None:
        """The longest integrator step the channel allows (s); None: any."""
        return None

    def knots(self, duration: float) -> np.ndarray:
        """Times the channel adds to the step grid (none by default).

        Parameters
        ----------
        duration : float
            The run's duration (s).
        """
        return np.empty(0)

    def fast_path(self) -> ChannelFastPath | None:
        """The compiled twin, or None: the numpy path runs (the default)."""
        return None

    def memory_parts(
        self, steps: int, duration: float, agents: int, axes: int, edges: int, outputs: int
    ) -> dict[str, int]:
        """The bytes a run keeps for the channel, by part (none by default).

        Parameters
        ----------
        steps, outputs : int
            The run's integrator steps and output samples.
        duration : float
            The run's duration (s).
        agents, axes, edges : int
            The fleet's size, its axes and the graph's edges.
        """
        return {}

    def outputs(self, history: Any, times: np.ndarray, position: np.ndarray) -> dict[str, Any]:
        """Dataset variables of the run's links: name -> (dims, values, attributes); none here.

        Parameters
        ----------
        history : object
            The run's history after it (:meth:`history`).
        times : numpy.ndarray
            The output times (s).
        position : numpy.ndarray
            The vehicles' positions at them, (time, ..., agent, axis).
        """
        return {}
