"""The sizes and magnitudes shoal accepts, checked before any work starts.

Each bound keeps a legitimate scenario far inside it and refuses, with the reason, input
whose work or memory would be unbounded or whose arithmetic would leave the range of a
double: a product of a gain, an edge weight, an in-degree and a state must stay finite,
and a state must start below the divergence bound of the engine (1e12).
"""

from __future__ import annotations

import math

from shoal.errors import ScenarioError

#: Most agents in one fleet (the 10^5-agent run peaks at about 0.4 GB).
MAX_AGENTS = 2_000_000
#: Most directed edges in one topology (about 0.5 GB of edge arrays and Laplacian).
MAX_EDGES = 20_000_000
#: Largest accepted |gain| (K1, K2) and edge weight.
MAX_GAIN = 1e9
#: Largest accepted |initial position| (m) and |initial velocity| (m/s).
MAX_STATE = 1e9
#: Longest accepted simulated duration (s): about 31 years.
MAX_DURATION = 1e9
#: Most integrator steps in one run (duration / dt).
MAX_STEPS = 100_000_000
#: Most agent-steps in one run (agents x steps): about 3 hours at 10^7 agent-steps/s.
MAX_AGENT_STEPS = 100_000_000_000
#: Largest integer power of a time- or agent-dependent base in a formation expression
#: (its expansion and derivatives grow with the exponent).
MAX_SYMBOLIC_POWER = 64
#: Largest accepted |m_x|, |m_v|, |m_v'| of a formation on the simulated span (a state
#: that follows it would pass the engine's divergence bound of 1e12).
MAX_FORMATION = 1e11
#: A state whose magnitude passes this (or is not finite) is taken as diverged; the engine
#: checks at every output time and stops the run there.
DIVERGENCE_BOUND = 1e12


def divergence_reason(when: float) -> str:
    """The one message for a run whose state diverged by time ``when`` (s).

    Parameters
    ----------
    when : float
        The time (s) at which the state left the bound.
    """
    return f"state diverged (non-finite or above {DIVERGENCE_BOUND:g}) by t = {when:.6g} s"


def check_steps(duration: float, dt: float, output_dt: float, prefix: str = "") -> None:
    """Check a run's duration, step and output step (s); the one rule for files and calls.

    Parameters
    ----------
    duration, dt, output_dt : float
        Seconds: ``0 < dt <= duration``, ``output_dt`` a whole multiple of ``dt`` and at
        most ``duration``, at most :data:`MAX_STEPS` steps.
    prefix : str
        Put before each name in errors (``"simulation."`` for a scenario file).

    Raises
    ------
    ScenarioError
        Naming ``prefix + "duration"``, ``"dt"`` or ``"output_dt"``.
    """
    for name, value in (("duration", duration), ("dt", dt), ("output_dt", output_dt)):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ScenarioError(prefix + name, f"expected a number of seconds, got {value!r}")
        if not math.isfinite(value):
            raise ScenarioError(prefix + name, f"must be finite, got {value}")
        if value <= 0:
            raise ScenarioError(prefix + name, f"must be > 0, got {value}")
    if duration > MAX_DURATION:
        raise ScenarioError(prefix + "duration", f"must be at most {MAX_DURATION:g} s")
    if dt > duration:
        raise ScenarioError(prefix + "dt", f"must not exceed duration ({duration}), got {dt}")
    steps = duration / dt
    if not steps <= MAX_STEPS:
        raise ScenarioError(
            prefix + "dt",
            f"duration / dt = {steps:.3g} steps, more than {MAX_STEPS:.0e}; increase dt",
        )
    if output_dt > duration:
        raise ScenarioError(
            prefix + "output_dt", f"must not exceed duration ({duration}), got {output_dt}"
        )
    ratio = output_dt / dt
    if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio):
        raise ScenarioError(
            prefix + "output_dt", f"must be a whole multiple of dt ({dt}), got {output_dt}"
        )


def check_agent_steps(agents: int, duration: float, dt: float, where: str) -> None:
    """Refuse a run of more than :data:`MAX_AGENT_STEPS` agent-steps, with the reason.

    Parameters
    ----------
    agents : int
        Agents per run.
    duration, dt : float
        Seconds.
    where : str
        Key path or argument name for the error.
    """
    steps = duration / dt
    if agents * steps > MAX_AGENT_STEPS:
        raise ScenarioError(
            where,
            f"{agents} agents x {steps:.3g} steps = {agents * steps:.2g} agent-steps, more than "
            f"{MAX_AGENT_STEPS:.0e} (about 3 hours of compute); shorten the run or increase dt",
        )
