"""Material data of the NC-PNIPAM gel and the silica-filled PDMS, and the swelling strain.

All values are from Zhao et al., Soft Matter 2022, 18, 8771 (see ``shared/paper/REFERENCE.md``):
moduli in kPa, temperatures in deg C, the gel's "thermal expansion coefficient" in 1/deg C.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "ALPHA_TABLE_T",
    "ALPHA_TABLE",
    "SWELLING_READINGS",
    "Materials",
    "alpha_quadratic",
    "swelling_strain",
    "free_swelling_curve",
]

#: Temperatures (deg C) at which the paper reports the gel's expansion coefficient.
ALPHA_TABLE_T = (45.0, 40.0, 35.0, 30.0)
#: The reported coefficients (1/deg C), slopes of a cubic fit of dL/L0 vs T (paper, Results).
ALPHA_TABLE = (-0.0213, -0.0192, -0.0251, -0.0392)
#: Readings of how the swelling strain from 45 C to 22 C follows from the table.
SWELLING_READINGS = ("secant", "integrated", "table")

T_HOT = 45.0
T_COLD = 22.0


def alpha_quadratic(T):
    """Quadratic least-squares fit of the alpha table, evaluated at ``T`` (deg C).

    The four reported values satisfy the third difference to 2e-4, so they are slopes of the
    cubic dL/L0 fit the paper describes; the quadratic is that slope.
    """
    coef = np.polyfit(ALPHA_TABLE_T, ALPHA_TABLE, 2)
    return np.polyval(coef, T)


def _alpha_table(T):
    """Piecewise-linear table with constant extrapolation (what Abaqus does with a table)."""
    Tt = np.asarray(ALPHA_TABLE_T)[::-1]
    at = np.asarray(ALPHA_TABLE)[::-1]
    return np.interp(T, Tt, at)


def free_swelling_curve(T, reading: str = "secant", T0: float = T_HOT):
    """Free linear swelling strain dL/L0 of the gel cooled from ``T0`` to ``T``.

    Parameters
    ----------
    T : float or ndarray
        Temperature (deg C), 22 <= T <= 45 is the measured range.
    reading : {"secant", "integrated", "table"}
        ``"secant"``: Abaqus' convention, eps = alpha(T) (T - T0) with the table extrapolated
        as a constant below 30 C (0.90 at 22 C); ``"integrated"``: the integral of the quadratic
        slope (0.82); ``"table"``: the integral of the piecewise-linear table with constant
        extrapolation (0.69).
    T0 : float
        Reference (stress-free) temperature, deg C.

    Returns
    -------
    ndarray
        Linear strain, positive for swelling (cooling).
    """
    T = np.asarray(T, dtype=float)
    if reading == "secant":
        return _alpha_table(T) * (T - T0)
    if reading == "integrated":
        coef = np.polyint(np.polyfit(ALPHA_TABLE_T, ALPHA_TABLE, 2))
        return np.polyval(coef, T) - np.polyval(coef, T0)
    if reading == "table":
        grid = np.linspace(T0, T, 2001) if T.ndim == 0 else None
        if grid is not None:
            return np.asarray(np.trapezoid(_alpha_table(grid), grid))
        return np.array([free_swelling_curve(t, "table", T0) for t in T])
    raise ValueError(f"reading must be one of {SWELLING_READINGS}, got {reading!r}")


def swelling_strain(reading: str = "secant") -> float:
    """Free linear swelling strain of the gel from 45 C to 22 C under ``reading``."""
    return float(free_swelling_curve(T_COLD, reading))


@dataclass(frozen=True)
class Materials:
    """Material parameters of the hinge (kPa, dimensionless).

    Attributes
    ----------
    E_gel, nu_gel : float
        Gel Young's modulus (kPa) and Poisson ratio in the swollen state at 22 C
        (paper: 22 +/- 11 kPa, 0.28 +/- 0.015).
    E_gel_hot, nu_gel_hot : float
        Gel at 45 C (deswollen): 324 +/- 94 kPa, 0.14 +/- 0.017. Used only by the
        temperature-path (incremental) formulation.
    E_pdms, nu_pdms : float
        PDMS with 15 wt% silica: 2000 +/- 188 kPa; nu = 0.49 (literature).
    swelling_strain : float
        Free linear swelling strain of the gel from 45 C to 22 C.
    pdms_swelling_strain : float
        Free linear swelling strain of the PDMS (paper: 0).
    energy : {"swollen", "reference"}
        Whether the hyperelastic energy is per unit swollen or per unit reference volume.
    gel_model : {"thermal", "field"}
        ``"thermal"``: the paper's thermal analogy (neo-Hookean with an isotropic swelling
        eigenstretch); ``"field"``: the Flory-Rehner field-theory gel of ``model.gel_field``
        (constants fitted to E_gel, nu_gel and the free-swelling curve scaled to
        ``swelling_strain``; ``energy`` does not apply to it).
    """

    E_gel: float = 22.0
    nu_gel: float = 0.28
    E_gel_hot: float = 324.0
    nu_gel_hot: float = 0.14
    E_pdms: float = 2000.0
    nu_pdms: float = 0.49
    swelling_strain: float = field(default_factory=lambda: swelling_strain("secant"))
    pdms_swelling_strain: float = 0.0
    energy: str = "swollen"
    gel_model: str = "thermal"

    def __post_init__(self):
        for name in ("E_gel", "E_gel_hot", "E_pdms"):
            v = getattr(self, name)
            if not np.isfinite(v) or v <= 0:
                raise ValueError(f"{name} must be a finite modulus > 0 kPa, got {v!r}")
        for name in ("nu_gel", "nu_gel_hot", "nu_pdms"):
            v = getattr(self, name)
            if not np.isfinite(v) or not (-1.0 < v < 0.5):
                raise ValueError(f"{name} must be in (-1, 0.5), got {v!r}")
        for name in ("swelling_strain", "pdms_swelling_strain"):
            v = getattr(self, name)
            if not np.isfinite(v) or not (-0.9 < v < 3.0):
                raise ValueError(f"{name} must be a linear strain in (-0.9, 3), got {v!r}")
        if self.gel_model not in ("thermal", "field"):
            raise ValueError(f"gel_model must be 'thermal' or 'field', got {self.gel_model!r}")
        if self.energy not in ("swollen", "reference"):
            raise ValueError(f"energy must be 'swollen' or 'reference', got {self.energy!r}")
