"""The certificate over TDMA links: the round's monodromy verdict, the proven age bound and, over losses, the Monte Carlo estimate.

Lossless slots are decided exactly by the round's monodromy (:mod:`shoal.certify.tdma`);
the age bound (:mod:`shoal.certify.age_tolerance`) proves how old the information may be; losses
are estimated (:mod:`shoal.certify.loss_estimate`), each figure's work counted before it runs.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from shoal.certify.channel import MARGINAL_MODE, ChannelCertificate
from shoal.certify.delay_margin import dense_edges
from shoal.certify.links import Information, TdmaLinks
from shoal.graph.topology import Topology


def tdma_certificate(
    links: TdmaLinks,
    K1: np.ndarray,
    K2: np.ndarray,
    topology: Topology,
    eigenvalues: np.ndarray | None,
    stable_without_delay: bool | None,
    formation: Any = None,
) -> ChannelCertificate:
    """Certify the design over TDMA links by the monodromy over one round.

    Parameters
    ----------
    links : TdmaLinks
        The channel's slots, order, information, hold, losses and quantisation.
    K1, K2 : numpy.ndarray
        The gains.
    topology : Topology
        The communication graph.
    eigenvalues : numpy.ndarray or None
        Every non-zero Laplacian eigenvalue (unused: the monodromy needs none).
    stable_without_delay : bool or None
        Theorem 1's stability over ideal links (unused: the round decides).
    formation : Formation, optional
        The formation: its nominal spacing gives the Monte Carlo estimate its range losses.

    Returns
    -------
    ChannelCertificate
    """
    from shoal.certify.cost import ROUND_SECONDS, monodromy_size, round_seconds
    from shoal.certify.tdma import tdma_monodromies, tdma_verdict

    def uncertified(why: str) -> ChannelCertificate:
        return ChannelCertificate(
            kind=links.kind,
            description=links.description,
            information=links.information,
            notes=(f"not certified ({why})",),
        )

    info, hold = links.information, links.hold
    n, edges = topology.n_agents, len(topology.edges[0])
    rounds = 1 + tdma_monodromies(n, links.slot)
    needed = rounds * round_seconds(n, edges, info)
    if needed > ROUND_SECONDS:
        size = monodromy_size(n, edges, info)
        return uncertified(
            f"{n} agents and {edges} edges make the round's monodromy {size} x {size}: "
            f"{rounds} of them need about {needed:.3g} s, more than {ROUND_SECONDS:g} s"
            + ("; messages need 4N x 4N only" if info == Information.RELATIVE else "")
        )
    laplacian = topology.laplacian().toarray()
    tree = topology.spanning_tree().has_spanning_tree
    left = topology.left_null_vector() if tree else None
    verdict = tdma_verdict(K1, K2, laplacian, links.slot, links.order, info, hold, left)
    lossless = links.loss.lossless
    notes = _verdict_notes(verdict, lossless, n)
    extra = _verdict_figures(verdict, links, n)
    stable: bool | None = verdict.stable
    extra.update(_age_figures(K1, K2, laplacian, links, notes))
    if not lossless:
        stable = _loss_verdict(K1, K2, laplacian, links, notes, extra, verdict, formation)
    if links.quantizer is not None:
        q = links.quantizer
        notes.append(
            f"quantised to {q.bits} bits a value ({q.step(q.position_span):.3g} m, "
            f"{q.step(q.velocity_span):.3g} m/s): a bounded error the certificate does not cover"
        )
    return ChannelCertificate(
        kind=links.kind,
        description=links.description,
        information=info,
        stable=stable,
        method="monodromy",
        notes=tuple(notes),
        extra=extra,
    )


def _verdict_notes(verdict: Any, lossless: bool, n: int) -> list[str]:
    """What the round's verdict says in words.

    The time to divide the error by 100, where stability is first lost, and the centre.
    """
    from shoal.certify.tdma import SCAN_RANGE

    notes: list[str] = []
    if verdict.time_to_hundredth is not None:
        what = (
            "the formation error"
            if verdict.ideal_centre_rate < 0
            else "the shape error against the fleet's own centre"
        )
        notes.append(
            f"{'' if lossless else 'without losses, '}{what} divides by 100 every "
            f"{verdict.time_to_hundredth:.4g} s at worst"
        )
    if verdict.scanned and verdict.longest_stable_slot is not None:
        notes.append(
            f"stability is first lost at a slot of {verdict.longest_stable_slot:.6g} s "
            f"(a round of {n * verdict.longest_stable_slot:.6g} s)"
        )
    if verdict.every_slot_stable:
        low, high = SCAN_RANGE
        notes.append(f"stable at every slot scanned, {low:g} s to {high:g} s")
    notes += _tdma_centre_notes(verdict)
    return notes


def _verdict_figures(verdict: Any, links: TdmaLinks, n: int) -> dict[str, Any]:
    """The round's verdict as the certificate's figures (``shoal design --json``)."""
    longest = verdict.longest_stable_slot
    extra: dict[str, Any] = {
        "slot": links.slot,
        "round": links.round,
        "hold": links.hold,
        "spectral_radius": verdict.spectral_radius,
        "convergence_rate": verdict.convergence_rate,
        "time_to_hundredth": verdict.time_to_hundredth,
        "longest_stable_slot": longest,
        "longest_stable_round": None if longest is None else n * longest,
        "every_slot_stable": verdict.every_slot_stable,
        "shape_spectral_radius": verdict.spectrum.shape_radius,
        "centre_factor": verdict.spectrum.centre_factor,
        "centre_rate": verdict.centre_rate,
        "ideal_centre_rate": verdict.ideal_centre_rate,
        "centre_distortion": verdict.spectrum.centre_distortion,
        "stable_lossless": verdict.stable,
    }
    return extra


def _tdma_centre_notes(verdict: Any) -> list[str]:
    """What the slots do to a moving centre (centre modes on the imaginary axis), in words.

    With stable centre modes every error decays and the centre pair is not told apart from
    the shape's modes in the verdict's rate; nothing is said.
    """
    if abs(verdict.ideal_centre_rate) >= MARGINAL_MODE:
        return []
    rate = verdict.centre_rate
    if abs(rate) < 1e-9:
        return ["the slots leave the centre's motion as it is (its modes stay on the axis)"]
    trend = "decays" if rate < 0 else "grows"
    text = (
        f"the slots move the centre modes off the imaginary axis: the centre's motion "
        f"{trend} at {abs(rate):.3g} 1/s"
    )
    distortion = verdict.spectrum.centre_distortion
    if distortion is not None:
        text += (
            f"; while it moves, the formation is distorted by {100 * distortion:.3g} % of the "
            f"centre's excursion (RMS over agents), a distortion that decays with it"
        )
    text += "; the fleet's centre leaves Lemma 5's prediction (made for ideal links)"
    return [text]


def _age_figures(
    K1: np.ndarray, K2: np.ndarray, laplacian: np.ndarray, links: TdmaLinks, notes: list[str]
) -> dict[str, Any]:
    """The proven age tolerance and the losses in a row it covers (:mod:`shoal.certify.age_tolerance`)."""
    from shoal.certify.age_tolerance import bounded_age_tolerance, losses_tolerated

    tolerance, why = bounded_age_tolerance(K1, K2, laplacian, links.information, links.hold)
    if why:
        notes.append(why)
        return {"age_tolerance": None, "losses_in_a_row_tolerated": None}
    tolerated = losses_tolerated(tolerance, links.round)
    if tolerance is not None:
        text = (
            f"proven: any information up to {tolerance:.4g} s old keeps the fleet stable "
            f"(small gain, any delays and losses)"
        )
        if tolerated is not None:
            text += f"; so {tolerated} packet(s) lost in a row on every link"
        else:
            text += f"; a round of {links.round:g} s is longer, so no loss run is proven"
        notes.append(text)
    return {"age_tolerance": tolerance, "losses_in_a_row_tolerated": tolerated}


def _loss_verdict(
    K1: np.ndarray,
    K2: np.ndarray,
    laplacian: np.ndarray,
    links: TdmaLinks,
    notes: list[str],
    extra: dict[str, Any],
    lossless: Any,
    formation: Any = None,
) -> bool | None:
    """The Monte Carlo estimate over the loss model (:mod:`shoal.certify.loss_estimate`).

    The estimate is the slowest mode's rate: every error's with stable centre modes (stable
    when its whole 95 % interval is positive), the moving centre's otherwise (stable when
    the lossless shape converges and the interval does not show the centre growing).
    """
    from shoal.certify.cost import LOSS_SECONDS, loss_estimate_seconds
    from shoal.certify.loss_estimate import ROUNDS, RUNS, estimate_loss

    extra["stable_is_estimate"] = True
    if links.loss.mean_loss >= 1.0:
        notes.append("the links carry nothing: the loss model loses every packet")
        extra.update(loss_estimate=None, failure="the links carry nothing (every packet lost)")
        return False
    n_agents = laplacian.shape[0]
    n_edges = dense_edges(laplacian)[0].size
    slots = len(links.order)
    needed = loss_estimate_seconds(n_agents, n_edges, slots, RUNS, ROUNDS)
    if needed > LOSS_SECONDS:  # counted with the edges: 2 N + 2 E states per realisation
        notes.append(
            f"losses not estimated: the Monte Carlo estimate ({RUNS} runs of {ROUNDS} rounds "
            f"of {slots} slots, {2 * n_agents + 2 * n_edges} states: {n_agents} agents, "
            f"{n_edges} edges) needs about {needed:.3g} s, over its {LOSS_SECONDS:g} s "
            "budget; simulate the scenario to see the losses"
        )
        extra["loss_estimate"] = None
        return None
    estimate = estimate_loss(
        K1,
        K2,
        laplacian,
        links.slot,
        links.order,
        links.information,
        links.hold,
        links.loss,
        formation=formation,
    )
    extra["loss_estimate"] = estimate.to_dict()
    low, high = estimate.rate_interval
    notes.append(
        f"estimated over the losses ({estimate.runs} Monte Carlo runs of {estimate.rounds} "
        f"rounds): convergence rate {estimate.rate:.4g} 1/s (95 % interval {low:.4g} to "
        f"{high:.4g}), {100 * estimate.converging:.0f} % of the runs converge"
    )
    if estimate.delivered == 0.0:
        notes.append(
            "the links carry nothing: no packet arrived in the estimate (every link out of "
            "range at the formation's nominal spacing)"
        )
        extra["failure"] = "the links carry nothing (every link out of range)"
        return False
    if links.loss.range_model is not None:
        notes.append(
            "range-dependent losses are in the estimate at the formation's nominal spacing"
            if formation is not None
            else "range-dependent losses are not in the estimate: they are simulated"
        )
    if lossless.ideal_centre_rate < 0:
        return True if low > 0 else (False if high < 0 else None)
    notes.append("with a moving centre the estimate is the centre's rate (its decay when positive)")
    if not lossless.stable or high < -1e-6:
        return False
    return True if low > -1e-6 else None
