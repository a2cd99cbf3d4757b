"""Time-varying formations: expressions, callables and a shape library (docs/theory.md §2)."""

from shoal.formation.base import Formation, FormationState
from shoal.formation.building import formation_from_expressions
from shoal.formation.callable_formation import CallableFormation
from shoal.formation.core import ExpressionFormation, position_derivative
from shoal.formation.shapes import (
    SHAPES,
    carried_polygon,
    figure_eight,
    regular_polygon,
    rotating_polygon,
)

__all__ = [
    "SHAPES",
    "CallableFormation",
    "ExpressionFormation",
    "Formation",
    "FormationState",
    "carried_polygon",
    "figure_eight",
    "formation_from_expressions",
    "position_derivative",
    "regular_polygon",
    "rotating_polygon",
]
