"""The engine: integrators, the simulator and result assembly (DESIGN.md, engine layer)."""

from shoal.sim.simulator import ClosedLoop, SimulationResult, run

__all__ = ["ClosedLoop", "SimulationResult", "run"]
