"""A library of formation shapes, written in the expression language (one implementation).

Each function returns an :class:`~shoal.formation.core.ExpressionFormation` for N agents in
the plane (axes x, y), the same object a scenario file's expressions would give.
"""

from __future__ import annotations

from shoal.formation.building import formation_from_expressions
from shoal.formation.core import ExpressionFormation

# phi_i = omega t + 2 pi (i - 1)/N: agents evenly spaced in phase (docs/theory.md §6).
_PHASE = "w*t + 2*pi*(i-1)/N"


def regular_polygon(n_agents: int, radius: float) -> ExpressionFormation:
    """A fixed regular N-gon of circumradius ``radius`` (m); agent 1 on the +x axis.

    Parameters
    ----------
    n_agents : int
        Number of agents (vertices).
    radius : float
        Circumradius (m).
    """
    return formation_from_expressions(
        n_agents,
        ["r*cos(2*pi*(i-1)/N)", "r*sin(2*pi*(i-1)/N)"],
        parameters={"r": radius},
    )


def rotating_polygon(n_agents: int, radius: float, omega: float) -> ExpressionFormation:
    """A regular N-gon of circumradius ``radius`` (m) rotating at ``omega`` (rad/s).

    The corrected paper Simulation 3 with N = 5, r = 50, omega = 0.1 (docs/theory.md §6) has
    m_ixX = r sin(phi_i), m_ixY = r cos(phi_i), i.e. this shape in clockwise form.

    Parameters
    ----------
    n_agents : int
        Number of agents (vertices).
    radius : float
        Circumradius (m).
    omega : float
        Rotation rate (rad/s), counter-clockwise when positive.
    """
    return formation_from_expressions(
        n_agents,
        [f"r*sin({_PHASE})", f"r*cos({_PHASE})"],
        parameters={"r": radius, "w": omega},
    )


def figure_eight(
    n_agents: int = 5, radius: float = 7.0, omega: float = 0.214
) -> ExpressionFormation:
    """The paper's Simulation 1: two circles tangent at the origin, stationary centre.

    m_ixX = r (cos phi_i - 1) g_i, m_ixY = r sin phi_i with the right-continuous switch
    g_i = sign(sin(omega t/2 + pi (i-1)/N)); m is C^1 and m_v' jumps where g switches.

    Parameters
    ----------
    n_agents : int
        Number of agents.
    radius : float
        Radius of each circle (m).
    omega : float
        Angular rate along the circles (rad/s).
    """
    g = "sign(sin(w*t/2 + pi*(i-1)/N))"
    return formation_from_expressions(
        n_agents,
        [f"r*(cos({_PHASE}) - 1)*{g}", f"r*sin({_PHASE})"],
        [f"-w*r*sin({_PHASE})*{g}", f"w*r*cos({_PHASE})"],
        parameters={"r": radius, "w": omega},
    )


def carried_polygon(
    n_agents: int = 5, spacing: float = 8.0, amplitude: float = 20.0, omega: float = 0.1
) -> ExpressionFormation:
    """The paper's Simulation 2: a regular N-gon carried along a Lissajous figure-eight.

    The polygon has radius ``spacing``; its centre follows
    (amplitude sin(omega t), amplitude sin(2 omega t)).

    Parameters
    ----------
    n_agents : int
        Number of agents (vertices).
    spacing : float
        Circumradius of the polygon (m).
    amplitude : float
        Amplitude of the Lissajous figure-eight that carries it (m).
    omega : float
        Angular rate of the figure-eight (rad/s).
    """
    return formation_from_expressions(
        n_agents,
        ["r*sin(w*t) + d*cos(2*pi*(i-1)/N)", "r*sin(2*w*t) + d*sin(2*pi*(i-1)/N)"],
        parameters={"r": amplitude, "d": spacing, "w": omega},
    )


#: Shapes by the name a scenario file uses (``formation.shape``).
SHAPES = {
    "regular_polygon": regular_polygon,
    "rotating_polygon": rotating_polygon,
    "figure_eight": figure_eight,
    "carried_polygon": carried_polygon,
}
