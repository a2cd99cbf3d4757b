"""The engine: integrators, the simulator and result assembly (DESIGN.md, engine layer)."""

from shoal.sim.closed_loop import ClosedLoop
from shoal.sim.simulator import SimulationResult, run

__all__ = ["ClosedLoop", "SimulationResult", "run"]
