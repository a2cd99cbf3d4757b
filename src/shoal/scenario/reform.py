"""Re-forming after a loss: the formation for one vehicle fewer, from the loss on.

A ``lose`` event with ``reform = "close-gaps"`` gives the vehicles still in the fleet the
``[formation]`` built again for their number (the same shape, respaced: ``N`` and ``i`` of
the expressions, or the shape's count, are those of the fleet left, its vehicles numbered in
their order); ``keep-slots`` (the default) keeps every offset. Per-agent parameter lists
cannot be respaced (whose entry leaves?) and are refused with ``close-gaps``.
"""

from __future__ import annotations

from shoal.errors import ScenarioError
from shoal.formation import Formation
from shoal.formation.reformed import ReformedFormation
from shoal.graph.events import FleetEvents
from shoal.scenario.build import build_formation
from shoal.scenario.schema import FormationSpec


def reformed_formation(
    formation: Formation, events: FleetEvents, spec: FormationSpec, dim: int
) -> Formation:
    """``formation``, re-formed at every ``close-gaps`` loss (itself when there is none).

    Parameters
    ----------
    formation : Formation
        The ``[formation]`` built for the whole fleet.
    events : FleetEvents
        The scenario's events.
    spec : FormationSpec
        The ``[formation]`` table, built again for each fleet left.
    dim : int
        The axes.

    Raises
    ------
    ScenarioError
        ``events[k].reform`` for a formation with per-agent parameter lists.
    """
    closing = [e for e in events.events if e.kind == "lose" and e.reform == "close-gaps"]
    if not closing:
        return formation
    lists = [k for k, v in spec.parameters.items() if isinstance(v, list)]
    if lists:
        raise ScenarioError(
            "events.reform",
            f"close-gaps respaces the formation, which has per-agent parameters "
            f"({', '.join(lists)}): there is no saying whose entry leaves; use keep-slots",
        )
    lost: set[int] = set()
    pieces = []
    for event in events.events:
        if event.kind != "lose":
            continue
        lost.add(event.vehicle)
        if event.reform != "close-gaps":
            continue
        remaining = tuple(k for k in range(formation.n_agents) if k not in lost)
        pieces.append((event.time, build_formation(spec, len(remaining), dim), remaining))
    return ReformedFormation(formation, tuple(pieces))
