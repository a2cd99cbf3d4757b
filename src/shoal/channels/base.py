"""The channel: what each receiver holds of each sender when the protocol runs.

A channel value has a numpy side, :meth:`Ideal.heard` (for the general integrators), and a
compiled twin, :meth:`Ideal.fast_path` (for the compiled RK4 loop, which is generated from
it). The protocol (:func:`shoal.sim.protocol.protocol_agent`) reads the held formation errors
of each edge's sender: per agent (``hx[b, j]``, the same for every receiver of j) or per
edge (``hx[b, e]``, what this receiver holds). A channel that delays, samples or drops
packets holds something other than the sender's current errors, and carries its own
state (buffers, last-received values, random generators) through the loop.

``Ideal`` is the paper's assumption: every receiver holds every sender's current errors.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit
from pydantic import BaseModel

from shoal.errors import ScenarioError
from shoal.options import STRICT, validated


@njit(cache=True, nogil=True, inline="always")
def ideal_heard(ex, ev, channel_state, t):
    """Every receiver holds the senders' current errors.

    Parameters
    ----------
    ex, ev : (B, N, A)
        The senders' current errors.
    channel_state : tuple
        The channel's state arrays (none for ideal links).
    t : float
        The stage time (s); unused.
    """
    return ex, ev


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


def check_channel_step(channel: Any, dt: float, where: str) -> None:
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


class IdealOptions(BaseModel):
    """``[channel]`` with ``kind = "ideal"``: no options."""

    model_config = STRICT


@dataclass(frozen=True)
class Ideal:
    """Instant, lossless, continuous links (the paper's assumption)."""

    #: The registry name.
    kind = "ideal"

    @classmethod
    def from_scenario(cls, options: dict, context: Any) -> Ideal:
        """Build from a ``[channel]`` table (without its ``kind`` key).

        Parameters
        ----------
        options : dict
            The ``[channel]`` table without its ``kind`` key.
        context : BuildContext
            Fleet size, axes, duration and environment.
        """
        validated(IdealOptions, options, "channel")
        return IDEAL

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
            The senders' errors, (..., agent, axis).
        edges : EdgeList
            The graph's edges.
        t : float or numpy.ndarray
            The time (s); unused by ideal links.
        history : object, optional
            The run's history (:meth:`history`); ideal links keep none.
        """
        return None, None

    def history(
        self,
        ex: np.ndarray,
        ev: np.ndarray,
        edges: Any,
        position: np.ndarray | None = None,
        velocity: np.ndarray | None = None,
    ) -> None:
        """The run's history of past errors: none, ideal links hold only the present.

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
        """Whether what is heard depends only on the present (always, for ideal links)."""
        return True

    def max_step(self) -> float | None:
        """The longest integrator step the channel allows: any (None)."""
        return None

    def certify(
        self,
        K1: np.ndarray,
        K2: np.ndarray,
        topology: Any,
        eigenvalues: Any,
        stable: Any,
        formation: Any = None,
    ) -> Any:
        """Theorem 1's verdict, and the delay this design tolerates on message links.

        Parameters
        ----------
        K1, K2 : numpy.ndarray
            The gains.
        topology : Topology
            The communication graph.
        eigenvalues : numpy.ndarray or None
            The non-zero Laplacian eigenvalues (None above the dense limit).
        stable : bool or None
            Theorem 1's stability.
        formation : Formation, optional
            The scenario's formation (unused).
        """
        from shoal.certify.channel import DelayLinks, delay_certificate

        links = DelayLinks(self.kind, self.describe())
        return delay_certificate(links, K1, K2, topology, eigenvalues, stable, whole_system=False)

    def knots(self, duration: float) -> np.ndarray:
        """Times the channel adds to the step grid (none).

        Parameters
        ----------
        duration : float
            The run's duration (s).
        """
        return np.empty(0)

    def fast_path(self) -> ChannelFastPath:
        """The compiled twin: holds nothing of its own."""
        return ChannelFastPath("ideal", ideal_heard, np.empty(0), holds_own=True)

    def describe(self) -> str:
        """One line for summaries."""
        return "ideal (instant, lossless, continuous)"


#: The default channel.
IDEAL = Ideal()
