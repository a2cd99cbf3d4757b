"""The integrators by name: a new kind is one class in one file and one line here.

An integrator is a value with ``name``, ``integrate(closed_loop, formation, initial, grid)
-> Trajectory`` and ``stability_warning(fastest_rate) -> str | None`` (what ``design``
asks of it).
"""

from __future__ import annotations

from typing import Any

from shoal.errors import ScenarioError
from shoal.sim.adaptive import Adaptive
from shoal.sim.rk4 import RK4

#: Integrator kinds by name, each built from the step dt.
INTEGRATORS: dict[str, Any] = {
    "rk4": lambda dt: RK4(dt),
    "adaptive": lambda dt: Adaptive(),
}


def check_integrator_name(name: str, where: str = "integrator") -> None:
    """Refuse a name the registry does not know, located at ``where``.

    Parameters
    ----------
    name : str
        The name given.
    where : str
        The key named in an error.
    """
    if not isinstance(name, str) or name not in INTEGRATORS:
        raise ScenarioError(where, f"unknown integrator {name!r} (known: {', '.join(INTEGRATORS)})")


def integrator_named(name: str, dt: float, where: str = "integrator") -> RK4 | Adaptive:
    """The integrator called ``name`` for step ``dt``.

    Parameters
    ----------
    name : str
        A name of :data:`INTEGRATORS`.
    dt : float
        The step (s).
    where : str
        The key named in an error.

    Raises
    ------
    ScenarioError
        For an unknown name, located at ``where``.
    """
    check_integrator_name(name, where)
    return INTEGRATORS[name](dt)
