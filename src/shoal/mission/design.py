"""The design certificate: Theorem 1 and Theorem 2 applied to one scenario (paper §3).

``design(scenario)`` never raises for a failed condition: no spanning tree, an infeasible
formation or an unstable gain is a result, reported with its evidence. It raises
:class:`~shoal.errors.ScenarioError` only for input it cannot judge.
"""

from __future__ import annotations

import warnings

import numpy as np

from shoal.blas import one_blas_thread
from shoal.certify.channel import ChannelCertificate
from shoal.certify.feasibility import feasibility
from shoal.certify.sampled import SampledCertificate, certify_period
from shoal.certify.stability_region import stable_over_region
from shoal.certify.theory import (
    StabilityReport,
    Theorem2Gain,
    UnstableCenterWarning,
    center_modes,
    fastest_mode,
    lyapunov_margins,
    stability,
    theorem2_gain,
    warn_if_unstable,
)
from shoal.channels.ideal import Ideal
from shoal.formation.building import check_formation_values
from shoal.graph.smallest_real_part import SmallestRealPart
from shoal.graph.spectrum import DENSE_SPECTRUM_LIMIT
from shoal.graph.topology import Topology
from shoal.mission.design_capability import _ideal_path
from shoal.mission.design_resilience import design_resilience
from shoal.mission.design_result import Design, _fmt_complex
from shoal.mission.design_safety import design_safety
from shoal.mission.design_switching import design_switching
from shoal.scenario.load import Scenario
from shoal.sim.integrators import integrator_named


def design(
    scenario: Scenario, capability: bool = True, resilience: bool = True, margins: bool = True
) -> Design:
    """Certify a scenario: spanning tree, Theorem 1 (feasibility, stability), Theorem 2.

    For a fleet of hulls it adds the capability check (:mod:`shoal.vehicles.capability`),
    which simulates the ideal fleet from the scenario's initial state.

    Parameters
    ----------
    scenario : Scenario
        The validated scenario.
    capability : bool
        Whether to run the capability check (a sweep, which reuses one design for runs that
        differ in their initial states only, leaves it out).
    resilience : bool
        Whether to judge every single loss (the ``resilience`` block); the scenario's events
        are judged whatever it says (a sweep, which reports no block, leaves the losses out).
    margins : bool
        Whether to certify ideal links too (their delay margin, for the certificate; a
        sweep, which reports none, leaves it out: over ideal links stability is Theorem 1's).

    Returns
    -------
    Design
        Failed conditions are reported in it (``Design.ok``, ``Design.failures``), not raised.

    Raises
    ------
    ScenarioError
        When the formation is not finite (or beyond the engine's range) on the simulated span.

    Examples
    --------
    >>> import shoal
    >>> cert = shoal.design(shoal.load_scenario("paper-sim1"))
    >>> cert.ok, cert.K2.round(4).tolist()
    (True, [0.3416, 0.733])
    """
    with one_blas_thread():
        check_formation_values(scenario.formation, scenario.simulation.duration)
        topology = scenario.topology
        notes: list[str] = []
        tree = topology.spanning_tree()
        n = topology.n_agents
        eigenvalues, part, nonzero = _spectrum(topology, tree.has_spanning_tree)
        re_lambda2 = None if part is None else part.lower_bound
        left = topology.left_null_vector() if tree.has_spanning_tree else None
        K1 = scenario.gains.K1
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", UnstableCenterWarning)
            warn_if_unstable(K1)
        notes += [str(w.message) for w in caught]
        K2, gain2, source = _gain2(scenario.gains.K2, K1, re_lambda2, n, notes)
        if part is not None and part.eigenvalue is None:
            nonzero = _at_the_bound(topology, part, K1, K2, gain2, notes)
        stab, lyap = _stability(K1, K2, nonzero, eigenvalues is not None, part, gain2, n, notes)
        fastest = None
        if K2 is not None and nonzero is not None:
            settings = scenario.simulation
            fastest = fastest_mode(K1, K2, nonzero)
            warning = integrator_named(settings.integrator, settings.dt).stability_warning(fastest)
            if warning is not None:
                notes.append(warning)
        feas = feasibility(scenario.formation, topology, scenario.simulation.duration)
        channel = None
        if margins or not isinstance(scenario.channel, Ideal):
            channel = _channel(scenario, K1, K2, eigenvalues is not None, stab, notes)
        spec = scenario.safety
        # the unfiltered ideal fleet: the capability check's path, or the fleet's speeds
        # for a safety filter's default sensing range (then the check flies the filtered one)
        unfiltered = spec is None or spec.sensing_range is None
        ideal = _ideal_path(scenario, K1, K2, left, stab) if capability and unfiltered else None
        safety = design_safety(scenario, K1, K2, ideal, left)
        if safety is not None and capability:  # the hulls are asked the filter's corrections
            ideal = _ideal_path(scenario, K1, K2, left, stab, safety.safety)
        cap = None if ideal is None else scenario.vehicle.capability(ideal)
        stable = stab is not None and stab.stable
        judged = design_resilience(scenario, np.asarray(K1, float), K2, stable, resilience)
        switching = design_switching(scenario, np.asarray(K1, float), K2, stable)
        notes += [] if switching is None else switching.notes
        controller = _controller(scenario, K1, K2, nonzero, notes)
        if cap is not None:
            notes += cap.warnings()
        return Design(
            name=scenario.name,
            n_agents=n,
            dimension=scenario.dimension,
            tree=tree,
            eigenvalues=eigenvalues,
            re_lambda2=re_lambda2,
            re_lambda2_is_bound=part is not None and part.eigenvalue is None,
            left_vector=left,
            K1=np.asarray(K1, dtype=float),
            K2=None if K2 is None else np.asarray(K2, dtype=float),
            K2_source=source,
            modes=center_modes(K1),
            theorem2=gain2,
            lyapunov=lyap,
            feasibility=feas,
            stability=stab,
            warnings=notes,
            capability=cap,
            channel=channel,
            fastest_rate=fastest,
            ideal_path=ideal,
            safety=safety,
            resilience=judged,
            switching=switching,
            controller=controller,
            reverse_has_tree=not tree.has_spanning_tree
            and topology.reversed().spanning_tree().has_spanning_tree,
        )


def _channel(
    scenario: Scenario,
    K1: np.ndarray,
    K2: np.ndarray | None,
    dense: bool,
    stab: StabilityReport | None,
    notes: list[str],
) -> ChannelCertificate | None:
    """The channel's certificate of the design's gains (None without K2)."""
    if K2 is None:
        return None
    topology = scenario.topology
    channel = scenario.channel.certify(
        np.asarray(K1, float),
        np.asarray(K2, float),
        topology,
        topology.nonzero_eigenvalues() if dense else None,
        None if stab is None else stab.stable,
        formation=scenario.formation,
    )
    notes += [f"channel: {note}" for note in channel.notes]
    return channel


def _controller(
    scenario: Scenario,
    K1: np.ndarray,
    K2: np.ndarray | None,
    nonzero: np.ndarray | None,
    notes: list[str],
) -> SampledCertificate | None:
    """``[controller]``'s certificate: the zero-order-hold modes at its period."""
    period = scenario.controller_period
    if period is None or K2 is None:
        return None
    if nonzero is None:
        notes.append("the controller's period is not certified: no spectrum of the graph")
        return None
    if scenario.topology.n_agents > 1 and nonzero.size < scenario.topology.n_agents - 1:
        notes.append("the controller's period is checked at lambda_2 only")
    return certify_period(np.asarray(K1, float), np.asarray(K2, float), nonzero, period)


def _spectrum(
    topology: Topology, has_tree: bool
) -> tuple[np.ndarray | None, SmallestRealPart | None, np.ndarray | None]:
    """The dense spectrum, Re(lambda_2)'s answer, and where Theorem 1 is checked.

    The dense spectrum is None past its limit; Theorem 1 is then checked at lambda_2 alone,
    else at every non-zero eigenvalue.
    """
    n = topology.n_agents
    eigenvalues = topology.eigenvalues() if n <= DENSE_SPECTRUM_LIMIT else None
    part = None
    nonzero: np.ndarray | None = None
    if n >= 2:
        if has_tree:
            part = topology.lambda2_real_part()
            if eigenvalues is not None:
                nonzero = topology.nonzero_eigenvalues()
            elif part.eigenvalue is not None:
                nonzero = np.array([part.eigenvalue])
        elif eigenvalues is not None:
            nonzero = topology.nonzero_eigenvalues()
    return eigenvalues, part, nonzero


def _gain2(
    given: np.ndarray | None,
    K1: np.ndarray,
    re_lambda2: float | None,
    n: int,
    notes: list[str],
) -> tuple[np.ndarray | None, Theorem2Gain | None, str]:
    """K2: the scenario's, or Theorem 2's from Re(lambda_2); with its source."""
    if given is not None:
        return given, None, "given"
    if re_lambda2 is not None and re_lambda2 > 0:
        gain2 = theorem2_gain(K1, re_lambda2)
        return gain2.K2, gain2, "theorem2"
    if n == 1:
        notes.append("a single agent: K2 has no effect; set to [0, 0]")
        return np.zeros(2), None, "theorem2"
    notes.append("K2 cannot be designed by Theorem 2 without a spanning tree")
    return None, None, "theorem2"


def _stability(
    K1: np.ndarray,
    K2: np.ndarray | None,
    nonzero: np.ndarray | None,
    dense: bool,
    part: SmallestRealPart | None,
    gain2: Theorem2Gain | None,
    n: int,
    notes: list[str],
) -> tuple[StabilityReport | None, np.ndarray | None]:
    """Theorem 1's stability at the eigenvalues, and Theorem 2's Lyapunov margins."""
    if K2 is None:
        return None, None
    if nonzero is None:
        return stability(K1, K2, np.empty(0)), None
    stab = stability(K1, K2, nonzero, complete=dense)
    if not stab.complete and (part is None or part.eigenvalue is not None):
        notes.append(
            f"{n} agents: stability checked at lambda_2 only"
            + (" (Theorem 2 covers every eigenvalue)" if gain2 is not None else "")
        )
    lyap = lyapunov_margins(K1, K2, gain2.P, nonzero) if gain2 is not None else None
    return stab, lyap


def _at_the_bound(
    topology: Topology,
    part: SmallestRealPart,
    K1: np.ndarray,
    K2: np.ndarray | None,
    gain2: Theorem2Gain | None,
    notes: list[str],
) -> np.ndarray | None:
    """The eigenvalues to check stability at when only a bound on Re(lambda_2) is proven.

    Theorem 2's gain from the bound c stabilises every eigenvalue with ``Re(lambda) >= c``,
    all of them: checking at lambda = c stands for them. A given K2 is certified over the
    whole region the bound leaves (:func:`shoal.certify.stability_region.stable_over_region`), or
    else checked at ARPACK's estimate of lambda_2, which the note says is not certified.
    """
    notes.append(
        f"Re(lambda_2) >= {part.lower_bound:.6g} is certified ({part.method}); lambda_2 "
        f"itself is not proven at {topology.n_agents} agents"
    )
    if gain2 is not None:
        notes.append(
            "Theorem 2's K2 uses that bound: it stabilises every eigenvalue, with a margin "
            "(a larger gain than the exact Re(lambda_2) would give)"
        )
        return np.array([complex(part.lower_bound)])
    if K2 is None:
        return None
    if stable_over_region(K1, K2, part.lower_bound, float(topology.in_degree.max())):
        notes.append(
            "the given K2 is stable at every lambda with Re(lambda) >= that bound in the "
            "Gershgorin disk (certified)"
        )
        return np.array([complex(part.lower_bound)])
    estimate = topology.lambda2()
    notes.append(
        f"the given K2 is checked at ARPACK's estimate lambda_2 = {_fmt_complex(estimate)}, "
        "which is not certified (the region the bound leaves meets the stability boundary)"
    )
    return np.array([estimate])
