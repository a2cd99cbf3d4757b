"""Vehicle models: what the outer loop's command does to each vehicle (DESIGN.md)."""

from shoal.vehicles.base import VehicleModel
from shoal.vehicles.double_integrator import DoubleIntegrator

__all__ = ["DoubleIntegrator", "VehicleModel"]
