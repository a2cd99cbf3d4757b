"""The one exception family of shoal.

Bad input is a :class:`ScenarioError` that names the key path (``formation.position[1]``)
and what was expected. A condition that fails (no spanning tree, infeasible, unstable) is
*not* an exception: it is a result, reported with its evidence.
"""

from __future__ import annotations


class ShoalError(Exception):
    """Base class of every exception shoal raises on purpose."""


class ScenarioError(ShoalError, ValueError):
    """Bad user input, located by a key path.

    Parameters
    ----------
    where : str
        Key path of the offending value, e.g. ``"formation.position[1]"``; empty when the
        whole input is at fault.
    what : str
        What is wrong and what was expected.
    """

    def __init__(self, where: str, what: str) -> None:
        self.where = where
        self.what = what
        super().__init__(f"{where}: {what}" if where else what)

    def within(self, prefix: str) -> ScenarioError:
        """Return the same error located under ``prefix`` (``prefix.where``).

        Parameters
        ----------
        prefix : str
            The key path to put in front, such as ``sweep.vary``.
        """
        if not prefix:
            return self
        if not self.where:
            where = prefix
        elif self.where.startswith("["):
            where = prefix + self.where
        else:
            where = f"{prefix}.{self.where}"
        return ScenarioError(where, self.what)


class ArgumentError(ShoalError, ValueError):
    """A value given to a Python function is invalid.

    It carries no scenario key path: the scenario layer, which knows one, raises
    :class:`ScenarioError` instead.
    """


class WorkBoundError(ShoalError):
    """A computation whose counted cost passes its bound, refused before it starts.

    The message names the size, the figure and the bound.
    """


class FrameError(ShoalError, ValueError):
    """Bytes that are not a frame of this fleet (:mod:`shoal.runtime.frames`).

    Malformed, corrupted, unsigned, forged or replayed: the one exception decoding any bytes
    raises.
    """


class DiskFullError(ShoalError, OSError):
    """A file could not be written for want of space: the input was fine (exit code 1)."""


class InternalConsistencyError(ShoalError, RuntimeError):
    """Two independent routes to the same number disagree: a bug in shoal, never user error."""


class Terminated(BaseException):
    """SIGTERM, raised where the program is, so that every ``finally`` cleans up.

    A signal handler's exception is lost when the signal lands inside a callback whose
    exceptions are ignored (numba's object-cache hook, a ``__del__``), so the request is
    also remembered: :func:`raise_if_terminated` raises it again at the points where a
    command commits its output, and the command line ends with 143 (130 for Ctrl-C)
    whatever happened.
    """


_stop_requested: type[BaseException] | None = None


def request_termination(signum: int = 0, frame: object = None) -> None:
    """Handler for SIGTERM: remember the request, then raise :class:`Terminated`.

    Parameters
    ----------
    signum : int
        The signal number (the handler's signature).
    frame : frame or None
        The interrupted frame (unused).
    """
    global _stop_requested
    _stop_requested = Terminated
    raise Terminated


def request_interrupt(signum: int = 0, frame: object = None) -> None:
    """Handler for SIGINT (Ctrl-C): remember the request, then raise KeyboardInterrupt.

    Parameters
    ----------
    signum : int
        The signal number (the handler's signature).
    frame : frame or None
        The interrupted frame (unused).
    """
    global _stop_requested
    _stop_requested = _stop_requested or KeyboardInterrupt
    raise KeyboardInterrupt


def stop_requested() -> type[BaseException] | None:
    """The stop (Terminated or KeyboardInterrupt) asked for by a signal, even if swallowed."""
    return _stop_requested


def raise_if_terminated() -> None:
    """Raise the stop a signal asked for, if any; called before output is committed."""
    if _stop_requested is not None:
        raise _stop_requested
