"""The engine: integrators, the simulator and result assembly (docs/architecture.md, the engine layer).

``run``, ``Fleet``, ``ClosedLoop`` and ``SimulationResult`` load on first use, so that importing one
engine module (``shoal.design`` asks :mod:`shoal.sim.integrators` for a stability bound)
does not load the simulator and its dependencies.
"""

from typing import Any

__all__ = ["ClosedLoop", "Fleet", "SimulationResult", "run"]


def __getattr__(name: str) -> Any:
    if name == "Fleet":
        from shoal.sim.fleet import Fleet

        return Fleet
    if name == "ClosedLoop":
        from shoal.sim.closed_loop import ClosedLoop

        return ClosedLoop
    if name in ("SimulationResult", "run"):
        from shoal.sim import engine

        return getattr(engine, name)
    raise AttributeError(f"module 'shoal.sim' has no attribute {name!r}")
