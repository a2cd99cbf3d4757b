"""Published parameter sets of the 3-DOF horizontal-plane model (docs/vehicles.md).

    M nu' + C(nu) nu + D(nu) nu = tau,  nu = [u, v, r] (surge, sway, yaw rate)

M = M_RB + M_A is symmetric with entries m11, m22, m33, m23 = m32. C(nu) = C_RB + C_A is the
Coriolis matrix built from the total m11, m22, m23 (rigid body and added mass). Each
damping entry d11, d22, d23, d32, d33 is ``c0 + cu |u| + cv |v| + cr |r| + cuu u^2 +
cu_signed u`` (linear, quadratic and lift terms; a lift force grows with the signed surge
speed, so it turns round when the vehicle backs), acting as
D(nu) = [[d11, 0, 0], [0, d22, d23], [0, d32, d33]].

Hydrodynamic tables that give *combined* coefficients (Prestero's Y_ur, N_uv, N_ur, which
already hold the added-mass Coriolis and Munk terms) enter D with those parts taken out,
since C_A adds them: only the lift parts stay in D (see :func:`_remus100`).

All three sets describe a vehicle that is fully actuated in the plane (surge force, sway force,
yaw moment): that is the paper's idealisation. A real torpedo AUV such as the REMUS 100 has
no sway actuator.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from shoal.errors import ScenarioError

DAMPING_ENTRIES = ("d11", "d22", "d23", "d32", "d33")
DAMPING_TERMS = ("c0", "cu", "cv", "cr", "cuu", "cu_signed")


@dataclass(frozen=True)
class Hull:
    """Mass, added mass, damping and limits of one vehicle type (SI units).

    Attributes
    ----------
    name : str
    rigid_mass : tuple (m11, m22, m33, m23)
        M_RB entries: m, m, Iz, m x_g.
    added_mass : tuple (m11, m22, m33, m23)
        M_A entries: -X_udot, -Y_vdot, -N_rdot, -Y_rdot.
    damping : dict
        ``{entry: {term: coefficient}}`` for entries d11..d33 and terms c0, cu, cv, cr, cuu,
        cu_signed.
    limits : tuple (surge N, sway N, yaw N m)
        Actuator limits used by the capability check and, when enabled, saturation.
    rated_speed : float or None
        A published top speed (m/s), capping the thrust-balance speed.
    length : float or None
        Hull length (m), for the closest-approach check (None: not published).
    source : str
        Where the coefficients come from.
    notes : tuple of str
        Assumptions and corrections, shown by ``shoal design``.
    """

    name: str
    rigid_mass: tuple[float, float, float, float]
    added_mass: tuple[float, float, float, float]
    damping: dict[str, dict[str, float]]
    limits: tuple[float, float, float]
    rated_speed: float | None = None
    length: float | None = None
    source: str = ""
    notes: tuple[str, ...] = field(default=())

    @property
    def mass_matrix(self) -> np.ndarray:
        """M = M_RB + M_A, 3x3 symmetric."""
        return mass_matrix(np.add(self.rigid_mass, self.added_mass))

    def scaled(self, mass: float = 1.0, added_mass: float = 1.0, damping: float = 1.0) -> Hull:
        """The same hull with rigid-body mass, added mass and damping scaled (plant uncertainty).

        Parameters
        ----------
        mass : float
            Factor on the rigid-body mass and inertia.
        added_mass : float
            Factor on the added mass.
        damping : float
            Factor on every damping coefficient.
        """
        return replace(
            self,
            rigid_mass=tuple(mass * v for v in self.rigid_mass),  # type: ignore[arg-type]
            added_mass=tuple(added_mass * v for v in self.added_mass),  # type: ignore[arg-type]
            damping={
                e: {k: damping * c for k, c in terms.items()} for e, terms in self.damping.items()
            },
        )

    def damping_coefficients(self) -> np.ndarray:
        """Coefficients as an array (entry, term) in the order of DAMPING_ENTRIES/TERMS."""
        return np.array(
            [[self.damping.get(e, {}).get(k, 0.0) for k in DAMPING_TERMS] for e in DAMPING_ENTRIES]
        )


def mass_matrix(m: np.ndarray) -> np.ndarray:
    """[[m11, 0, 0], [0, m22, m23], [0, m23, m33]] from (m11, m22, m33, m23).

    Parameters
    ----------
    m : numpy.ndarray
        The four entries (m11, m22, m33, m23).
    """
    m11, m22, m33, m23 = m
    return np.array([[m11, 0.0, 0.0], [0.0, m22, m23], [0.0, m23, m33]])


#: Prestero's (2001) REMUS 100 coefficients for the horizontal plane (SI units), the
#: combined ones as he tabulates them: Y_ur = Y_ura + Y_url, N_uv = N_uva + N_uvl,
#: N_ur = N_ura + N_url.
PRESTERO_REMUS100 = {
    "m": 30.48,
    "Izz": 3.45,
    "X_udot": -0.93,
    "Y_vdot": -35.5,
    "Y_rdot": 1.93,
    "N_vdot": 1.93,
    "N_rdot": -4.88,
    "X_uu": -1.62,
    "Y_vv": -131.0,
    "Y_rr": 0.632,
    "N_vv": -3.18,
    "N_rr": -9.40,
    "Y_uv": -28.6,
    "Y_ur": 5.22,
    "N_uv": -24.0,
    "N_ur": -2.0,
    "Y_uudr": 9.64,
    "N_uudr": -6.15,
}


def _remus100() -> Hull:
    """Prestero's REMUS 100 in the form M nu' + (C_RB + C_A) nu + D nu = tau.

    C_A already produces the added-mass parts of Prestero's combined coefficients:
    Y_ura = X_udot (in sway, -C_A gives X_udot u r), N_uva = Y_vdot - X_udot (the Munk
    moment) and N_ura = Y_rdot. D keeps only the lift parts, scaled with the signed surge
    speed: Y_uvl = Y_uv, Y_url = Y_ur - X_udot, N_uvl = N_uv - (Y_vdot - X_udot),
    N_url = N_ur - Y_rdot; with the cross-flow and axial drag terms.
    """
    p = PRESTERO_REMUS100
    lift_y_ur = p["Y_ur"] - p["X_udot"]
    lift_n_uv = p["N_uv"] - (p["Y_vdot"] - p["X_udot"])
    lift_n_ur = p["N_ur"] - p["Y_rdot"]
    return Hull(
        name="remus100",
        rigid_mass=(p["m"], p["m"], p["Izz"], 0.0),
        added_mass=(-p["X_udot"], -p["Y_vdot"], -p["N_rdot"], -p["Y_rdot"]),
        damping={
            # the force on the right-hand side is -D nu: each entry is minus a coefficient
            "d11": {"cu": -p["X_uu"]},
            "d22": {"cu_signed": -p["Y_uv"], "cv": -p["Y_vv"]},
            "d23": {"cu_signed": -lift_y_ur, "cr": -p["Y_rr"]},
            "d32": {"cu_signed": -lift_n_uv, "cv": -p["N_vv"]},
            "d33": {"cu_signed": -lift_n_ur, "cr": -p["N_rr"]},
        },
        limits=(40.0, 40.0, 10.0),
        rated_speed=2.6,
        length=1.33,
        source="T. Prestero, MIT/WHOI MSc thesis, 2001 (REMUS 100), planar coefficients",
        notes=(
            "limits 40 N, 40 N, 10 N m are assumptions (not in the sources)",
            "rated speed 2.6 m/s (about 5 knots) is the published top speed, an assumption here",
            "the REMUS 100 has no sway actuator; full planar actuation is the paper's idealisation",
            "cross-flow drag Y_v|v| = -131 kg/m and N_r|r| = -9.40 kg m^2, the order of "
            "Prestero's cross-flow integral over the hull (copies also carry -1310 and -94.0)",
        ),
    )


def _cybership2() -> Hull:
    return Hull(
        name="cybership2",
        rigid_mass=(23.8, 23.8, 1.76, 23.8 * 0.046),
        added_mass=(2.0, 10.0, 1.0, 0.0),
        damping={
            "d11": {"c0": 0.7225, "cu": 1.3274, "cuu": 5.8664},
            "d22": {"c0": 0.8897, "cv": 36.47, "cr": 0.805},
            "d23": {"c0": 7.25, "cv": 0.845, "cr": 3.45},
            "d32": {"c0": -0.0313, "cv": -3.956, "cr": -0.130},
            "d33": {"c0": 1.90, "cv": -0.08, "cr": 0.75},
        },
        limits=(2.0, 1.5, 1.5),
        length=1.255,
        source="R. Skjetne, O. Smogeli, T. I. Fossen, Modeling, Identification and Control 25(1), 2004",
        notes=("limits 2 N, 1.5 N, 1.5 N m are assumptions for the 1:70 model ship",),
    )


def _diag185() -> Hull:
    return Hull(
        name="diag185",
        rigid_mass=(215.0, 265.0, 80.0, 0.0),
        added_mass=(0.0, 0.0, 0.0, 0.0),
        damping={
            "d11": {"c0": 70.0, "cu": 100.0},
            "d22": {"c0": 100.0, "cv": 200.0},
            "d33": {"c0": 50.0, "cr": 100.0},
        },
        limits=(500.0, 500.0, 200.0),
        source="a diagonal model common in the formation-control literature (attribution varies)",
        notes=(
            "only the totals m11, m22, m33 are published: all of it is treated as rigid-body mass",
            "limits 500 N, 500 N, 200 N m are assumptions",
        ),
    )


HULLS = {"remus100": _remus100, "cybership2": _cybership2, "diag185": _diag185}


def hull_from_table(values: dict[str, Any], where: str) -> Hull:
    """A hull from inline values: m11, m22, m33 (required), m23, d11..d33 and limits.

    Inline masses are totals (treated as rigid-body). Each damping entry is a number (its
    constant term) or a table of the terms c0, cu, cv, cr, cuu.

    Parameters
    ----------
    values : dict
        A ``[vehicle.hull]`` table.
    where : str
        Its key path, for errors.
    """
    known = {"m11", "m22", "m33", "m23", *DAMPING_ENTRIES, "rated_speed"}
    for key in values:
        if key not in known:
            raise ScenarioError(
                f"{where}.{key}", f"unknown key (known: {', '.join(sorted(known))})"
            )
    masses = []
    for key in ("m11", "m22", "m33", "m23"):
        if key not in values and key != "m23":
            raise ScenarioError(f"{where}.{key}", "required key is missing")
        v = values.get(key, 0.0)
        if isinstance(v, bool) or not isinstance(v, int | float) or not np.isfinite(v):
            raise ScenarioError(f"{where}.{key}", f"expected a finite number, got {v!r}")
        masses.append(float(v))
    damping: dict[str, dict[str, float]] = {}
    for entry in DAMPING_ENTRIES:
        if entry not in values:
            continue
        v = values[entry]
        if isinstance(v, int | float) and not isinstance(v, bool):
            damping[entry] = {"c0": float(v)}
        elif isinstance(v, dict):
            for term, c in v.items():
                if term not in DAMPING_TERMS:
                    raise ScenarioError(
                        f"{where}.{entry}.{term}",
                        f"unknown term (known: {', '.join(DAMPING_TERMS)})",
                    )
                if isinstance(c, bool) or not isinstance(c, int | float) or not np.isfinite(c):
                    raise ScenarioError(
                        f"{where}.{entry}.{term}", f"expected a finite number, got {c!r}"
                    )
            damping[entry] = {k: float(c) for k, c in v.items()}
        else:
            raise ScenarioError(
                f"{where}.{entry}",
                "expected a number or a table of c0, cu, cv, cr, cuu, cu_signed",
            )
    rated = values.get("rated_speed")
    return Hull(
        name="inline",
        rigid_mass=tuple(masses),  # type: ignore[arg-type]
        added_mass=(0.0, 0.0, 0.0, 0.0),
        damping=damping,
        limits=(np.inf, np.inf, np.inf),
        rated_speed=None if rated is None else float(rated),
        source="inline values",
    )


def check_hull(hull: Hull, where: str) -> None:
    """Refuse a hull whose mass matrix is not symmetric positive definite.

    Parameters
    ----------
    hull : Hull
        The hull checked.
    where : str
        Its key path, for errors.
    """
    masses = np.add(hull.rigid_mass, hull.added_mass)
    for k, name in enumerate(("m11", "m22", "m33")):
        if masses[k] <= 0:
            raise ScenarioError(f"{where}.{name}", f"mass must be > 0, got {masses[k]}")
    eig = np.linalg.eigvalsh(hull.mass_matrix)
    if eig.min() <= 0:
        raise ScenarioError(
            f"{where}.m23",
            f"M is not positive definite (eigenvalues {', '.join(f'{e:.4g}' for e in eig)})",
        )


def hull(name: str) -> Hull:
    """A packaged parameter set by name: remus100, cybership2 or diag185.

    Parameters
    ----------
    name : str
        A packaged hull's name, such as ``remus100``.
    """
    if name not in HULLS:
        raise ScenarioError(
            "vehicle.parameters", f"unknown parameter set {name!r} (known: {', '.join(HULLS)})"
        )
    return HULLS[name]()
