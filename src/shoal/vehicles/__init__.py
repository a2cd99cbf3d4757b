"""Vehicle models: what the outer loop's command does to each vehicle.

Each kind is one class in one file, declaring its compiled twin
(:class:`~shoal.vehicles.base.FastPath`), its dataset variables and its scenario options;
:mod:`shoal.scenario.registry` holds the registry of kinds by name.
"""

from shoal.vehicles.base import FastPath, Vehicle
from shoal.vehicles.double_integrator import DoubleIntegrator

#: The paper's vehicle (the outer loop's own model): the default everywhere.
IDEAL_VEHICLE = DoubleIntegrator()

__all__ = ["IDEAL_VEHICLE", "DoubleIntegrator", "FastPath", "Vehicle"]
