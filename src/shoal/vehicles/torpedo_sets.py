"""The published torpedoes: each one's hull, rudder coefficients and actuators, with where each number comes from.

``parameters = "remus100"`` in a ``[vehicle] model = "torpedo"`` table names one of
:data:`TORPEDOES`; a table of its own numbers builds a :class:`TorpedoSet` the same way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from shoal.vehicles.hulls import PRESTERO_REMUS100


@dataclass(frozen=True)
class TorpedoSet:
    """A published torpedo: its hull, rudder coefficients and actuators.

    Attributes
    ----------
    hull : str
        The packaged hull (:func:`shoal.vehicles.hulls.hull`).
    rudder_force, rudder_moment : float
        Y_d (N per (m/s)^2 per rad) and N_d (N m per (m/s)^2 per rad).
    thrust_max : float
        Propeller thrust limit (N), either way.
    thrust_lag : float
        The propeller's first-order time constant (s); 0 for none.
    rudder_max, rudder_rate : float
        Rudder angle (rad) and rate (rad/s) limits.
    rudder_lag : float
        The fin servo's time constant (s).
    min_speed : float
        The slowest speed through the water at which the rudder steers (m/s).
    length : float
        Hull length (m), for the closest-approach check.
    sources : tuple of str
        Where each number comes from.
    """

    hull: str
    rudder_force: float
    rudder_moment: float
    thrust_max: float
    thrust_lag: float
    rudder_max: float
    rudder_rate: float
    rudder_lag: float
    min_speed: float
    length: float | None
    sources: tuple[str, ...]


#: Packaged torpedoes by name.
TORPEDOES: dict[str, TorpedoSet] = {
    "remus100": TorpedoSet(
        hull="remus100",
        rudder_force=9.64,
        rudder_moment=-6.15,
        thrust_max=-PRESTERO_REMUS100["X_uu"] * 2.5**2,  # 10.1 N
        thrust_lag=1.0,
        rudder_max=math.radians(15.0),
        rudder_rate=math.radians(30.0),
        rudder_lag=0.1,
        min_speed=0.5,
        length=1.33,
        sources=(
            "Y_uudr = 9.64, N_uudr = -6.15: Prestero (2001), the fin coefficients",
            "thrust 10.1 N: the axial drag -X_u|u| u^2 at the published 2.5 m/s top speed "
            "(Fossen's Python Vehicle Simulator: 2.5 m/s at 1525 rpm in still water)",
            "thrust lag 1.0 s, rudder lag 0.1 s, rudder limit 15 deg: the actuator model of "
            "Fossen's Python Vehicle Simulator (remus100.py)",
            "rudder rate 30 deg/s and minimum speed 0.5 m/s: assumptions (no source found)",
            "length 1.33 m: Prestero (2001)",
        ),
    ),
}
