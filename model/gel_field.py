"""Field-theory gel: Flory-Rehner free energy at fixed chemical potential (Hong, Liu, Suo).

Per unit *dry* volume, with ``F_d`` the deformation from the dry network, ``J_d = det F_d`` and
the polymer volume fraction ``phi = 1 / J_d`` (Hong, Liu, Suo, Int. J. Solids Struct. 46 (2009)
3282; Cai, Suo, J. Mech. Phys. Solids 59 (2011) 2259)::

    W = G_d / 2 (I1 - 3 - 2 ln J_d) + f(J_d)
    f(J) = -(kT / v) [(J - 1) ln(J / (J - 1)) + chi(T, phi) / J]      (water at mu = 0)
    chi(T, phi) = A0 + B0 T + (A1 + B1 T) phi                        (T in kelvin)

with ``G_d = N k T`` the dry network's shear modulus and ``v`` the volume of a water molecule.
The finite-element reference is the gel freely swollen at 45 C (stretch ``lam_hot`` from dry):
``F_d = lam_hot F`` and the energy per unit reference volume is ``W(lam_hot F) / lam_hot^3``, so
``P = a F + b(J) F^-T`` with ``a = G_d / lam_hot`` and ``b = -G_d / lam_hot^3 + f'(J_d) J``.
The gel is hyperelastic at every temperature (no diffusion kinetics: the 12 h soaks reach
equilibrium), so the load parameter is the temperature, ``T = 45 - 23 lam`` (deg C).

Constants (:func:`fit_gel_field`): the four chi constants reproduce the paper's free-swelling
curve (the ratio lam(T) / lam(45 C) at the six measured temperatures, in the chosen reading) in
least squares; ``G_d`` gives the measured E at 22 C and ``lam_hot`` gives the measured Poisson
ratio at 22 C (both drained small-strain moduli about the free 22 C state). E at 45 C is then a
prediction, not a fit (the paper notes that the 45 C samples cool during testing).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from .mechanics import det3 as _det3
from .mechanics import inv_transpose3 as _inv_transpose3

__all__ = ["FieldGelLaw", "GelFieldParams", "fit_gel_field", "KELVIN", "kT_over_v"]

KELVIN = 273.15
#: Volume of a water molecule (m^3) and Boltzmann's constant (J/K).
V_WATER, K_B = 2.99e-29, 1.380649e-23
T_HOT, T_COLD = 45.0, 22.0


def kT_over_v(T_c):
    """Osmotic stress scale kT / v (kPa) at ``T_c`` deg C."""
    return K_B * (np.asarray(T_c, dtype=float) + KELVIN) / V_WATER / 1e3


@dataclass(frozen=True)
class GelFieldParams:
    """Constants of the field-theory gel.

    Attributes
    ----------
    G_dry : float
        Shear modulus of the dry network N k T (kPa), taken at 22 C.
    lam_hot : float
        Free-swelling stretch at 45 C relative to the dry network (-), > 1.
    A0, B0, A1, B1 : float
        chi(T, phi) = A0 + B0 T + (A1 + B1 T) phi, T in kelvin (B in 1/K).
    """

    G_dry: float
    lam_hot: float
    A0: float
    B0: float
    A1: float
    B1: float

    def __post_init__(self):
        if not (np.isfinite(self.G_dry) and self.G_dry > 0):
            raise ValueError(f"G_dry must be > 0 kPa, got {self.G_dry!r}")
        if not (np.isfinite(self.lam_hot) and self.lam_hot > 1.0):
            raise ValueError(f"lam_hot must be > 1, got {self.lam_hot!r}")

    # ------------------------------------------------------------- mixing part
    def chi(self, T_c, phi):
        """Interaction parameter at ``T_c`` deg C and polymer fraction ``phi``."""
        Tk = np.asarray(T_c, dtype=float) + KELVIN
        return self.A0 + self.B0 * Tk + (self.A1 + self.B1 * Tk) * phi

    def _chi01(self, T_c):
        Tk = np.asarray(T_c, dtype=float) + KELVIN
        return self.A0 + self.B0 * Tk, self.A1 + self.B1 * Tk

    def mixing(self, J, T_c, order: int = 0):
        """``f(J)`` (order 0) or its first / second derivative in ``J`` (kPa per dry volume)."""
        c0, c1 = self._chi01(T_c)
        s = kT_over_v(T_c)
        J = np.asarray(J, dtype=float)
        if order == 0:
            return -s * ((J - 1.0) * np.log(J / (J - 1.0)) + c0 / J + c1 / J**2)
        if order == 1:
            return -s * (np.log(J / (J - 1.0)) - 1.0 / J - c0 / J**2 - 2.0 * c1 / J**3)
        return -s * (1.0 / J - 1.0 / (J - 1.0) + 1.0 / J**2 + 2.0 * c0 / J**3
                     + 6.0 * c1 / J**4)

    def G(self, T_c):
        """N k T (kPa) at ``T_c``: the network modulus scales with temperature."""
        return self.G_dry * (np.asarray(T_c, dtype=float) + KELVIN) / (T_COLD + KELVIN)

    # --------------------------------------------------------- free swelling
    def free_residual(self, lam, T_c):
        """Stress-free condition of free swelling at stretch ``lam`` (kPa; zero at equilibrium)."""
        return self.G(T_c) * (1.0 / lam - 1.0 / lam**3) + self.mixing(lam**3, T_c, 1)

    def free_stretch(self, T_c) -> float:
        """Free-swelling stretch from dry at ``T_c`` deg C (root of :meth:`free_residual`)."""
        return brentq(lambda x: self.free_residual(x, T_c), 1.0 + 1e-9, 20.0, xtol=1e-13)

    def moduli(self, T_c) -> tuple[float, float]:
        """Drained small-strain E (kPa) and nu about the free state at ``T_c``."""
        lam = self.free_stretch(T_c)
        mu = self.G(T_c) / lam
        J = lam**3
        lame = self.mixing(J, T_c, 2) * J + self.mixing(J, T_c, 1)
        # per unit free-state volume: P = a F + b F^-T, linearised mu = a, lambda = c
        E = mu * (3.0 * lame + 2.0 * mu) / (lame + mu)
        return float(E), float(lame / (2.0 * (lame + mu)))

    # ------------------------------------------------------ FE constitutive law
    def _ab(self, J, T_c):
        lh = self.lam_hot
        G = self.G(T_c)
        Jd = lh**3 * J
        a = G / lh
        b = -G / lh**3 + self.mixing(Jd, T_c, 1) * J
        bJ = self.mixing(Jd, T_c, 2) * lh**3 * J * J + self.mixing(Jd, T_c, 1) * J  # J db/dJ
        return a, b, bJ

    def energy_density(self, F, T_c):
        """Energy per unit reference (45 C free) volume, up to a constant (kPa)."""
        lh = self.lam_hot
        J = _det3(F)
        I1 = np.einsum("ij...,ij...->...", F, F)
        G = self.G(T_c)
        with np.errstate(invalid="ignore", divide="ignore"):
            W = 0.5 * G * (lh**2 * I1 - 3.0 - 2.0 * np.log(lh**3 * J)) + self.mixing(
                lh**3 * J, T_c)
        return np.where(J * lh**3 > 1.0, W, np.inf) / lh**3

    def tangent_plane(self, F, T_c):
        """Stress and tangent blocks of :func:`model.mechanics.tangent_plane` (same layout)."""
        J = _det3(F)
        FiT = _inv_transpose3(F, J)
        a, b, bJ = self._ab(J, T_c)
        P = a * F + b * FiT
        g, f33, g33 = FiT[:2, :2], F[2, 2], FiT[2, 2]
        eye = np.eye(2).reshape((2, 2) + (1,) * (F.ndim - 2))
        A = (a * np.einsum("ik...,JL...->iJkL...", eye, eye)
             + bJ * np.einsum("iJ...,kL...->iJkL...", g, g)
             - b * np.einsum("iL...,kJ...->iJkL...", g, g))
        A_p3 = bJ * g * g33
        A_33 = a + (bJ - b) * g33 * g33
        del f33
        return P, A, A_p3, A_33

    def tangent(self, F, T_c):
        """Stress and the full tangent ``dP_iJ / dF_kL`` (3D; layout of
        :func:`model.mechanics.tangent`)."""
        J = _det3(F)
        FiT = _inv_transpose3(F, J)
        a, b, bJ = self._ab(J, T_c)
        eye = np.eye(3).reshape((3, 3) + (1,) * (F.ndim - 2))
        A = (a * np.einsum("ik...,JL...->iJkL...", eye, eye)
             + bJ * np.einsum("iJ...,kL...->iJkL...", FiT, FiT)
             - b * np.einsum("iL...,kJ...->iJkL...", FiT, FiT))
        return a * F + b * FiT, A


def _chi_rows(lam, T_c, G):
    """Rows of the linear free-swelling condition in (A0, B0, A1, B1) at stretches ``lam``."""
    J = lam**3
    Tk = T_c + KELVIN
    s = kT_over_v(T_c)
    # G (1/lam - 1/lam^3) - s [ln(J/(J-1)) - 1/J] + s [c0 / J^2 + 2 c1 / J^3] = 0
    rhs = -(G * (1.0 / lam - 1.0 / lam**3) - s * (np.log(J / (J - 1.0)) - 1.0 / J)) / s
    M = np.stack([1.0 / J**2, Tk / J**2, 2.0 / J**3, 2.0 * Tk / J**3], axis=1)
    return M, rhs


def _fit_at(lam_cold: float, T: np.ndarray, ratio: np.ndarray, E: float, nu: float):
    mu = E / (2.0 * (1.0 + nu))
    G_dry = mu * lam_cold  # per current volume mu = G / lam at 22 C
    lam_hot = lam_cold / ratio[np.argmin(np.abs(T - T_COLD))]
    lam = lam_hot * ratio
    M, rhs = _chi_rows(lam, T, G_dry * (T + KELVIN) / (T_COLD + KELVIN))
    # the end points (45 C: the stress-free reference; 22 C: the swelling that folds the
    # hinge) weigh 100x, so they are met to round-off; columns scaled (T ~ 300 K)
    w = np.where(np.isclose(T, T_HOT) | np.isclose(T, T_COLD), 100.0, 1.0)
    scale = np.abs(M).max(axis=0)
    coef = np.linalg.lstsq(w[:, None] * M / scale, w * rhs, rcond=None)[0] / scale
    p = GelFieldParams(G_dry, lam_hot, *map(float, coef))
    # the FE reference is exactly stress-free: lam_hot is the fitted model's 45 C state
    return GelFieldParams(G_dry, p.free_stretch(T_HOT), *map(float, coef))


@functools.lru_cache(maxsize=32)
def fit_gel_field(E_gel: float = 22.0, nu_gel: float = 0.28, swelling_strain: float = 0.9016,
                  reading: str = "secant",
                  T_points: tuple[float, ...] = (45.0, 40.2, 38.1, 34.7, 28.6, 22.0)
                  ) -> GelFieldParams:
    """Constants from the free-swelling curve and the 22 C modulus and Poisson ratio.

    Parameters
    ----------
    E_gel, nu_gel : float
        Measured drained Young's modulus (kPa) and Poisson ratio of the gel at 22 C.
    swelling_strain : float
        Free linear swelling strain 45 -> 22 C; the reading's curve is scaled to it.
    reading : str
        Free-swelling reading of :func:`model.materials.free_swelling_curve` (its shape).
    T_points : tuple of float
        Temperatures (deg C) of the paper's free-swelling measurement.

    Raises
    ------
    ValueError
        No swelling stretch at 22 C reproduces ``nu_gel`` (the message gives the range), or
        every candidate fit has a volume phase transition, deswelling on cooling or
        non-positive drained moduli inside 22-45 C (the message says which).
    """
    from .materials import free_swelling_curve

    T = np.asarray(T_points, dtype=float)
    curve = np.asarray(free_swelling_curve(T, reading), dtype=float)
    ratio = 1.0 + curve * swelling_strain / float(free_swelling_curve(T_COLD, reading))

    def nu_gap(lc):
        return _fit_at(lc, T, ratio, E_gel, nu_gel).moduli(T_COLD)[1] - nu_gel

    grid = np.geomspace(1.05 * ratio.max(), 12.0, 16)
    vals = []
    for lc in grid:
        try:
            vals.append(nu_gap(lc))
        except ValueError:
            vals.append(math.nan)
    vals = np.asarray(vals)
    ok = np.flatnonzero(np.isfinite(vals[:-1]) & np.isfinite(vals[1:])
                        & (np.sign(vals[:-1]) != np.sign(vals[1:])))
    if ok.size == 0:
        raise ValueError(f"nu_gel = {nu_gel} is not reachable: drained nu at 22 C spans "
                         f"{np.nanmin(vals) + nu_gel:.3f}..{np.nanmax(vals) + nu_gel:.3f}")
    for i in ok:
        lc = brentq(nu_gap, grid[i], grid[i + 1], xtol=1e-12)
        p = _fit_at(lc, T, ratio, E_gel, nu_gel)
        why = _invalid(p, ratio[np.argmin(np.abs(T - T_COLD))])
        if not why:
            return p
    raise ValueError(f"no valid field-theory fit for E_gel={E_gel}, nu_gel={nu_gel}, "
                     f"swelling_strain={swelling_strain}: {why}")


def _invalid(p: GelFieldParams, ratio_cold: float) -> str:
    """Why a fit is not usable ('' if it is): one free-swelling state at every temperature in
    [22, 45] C (no volume phase transition inside the range: the energy must stay convex along
    the load path), swelling on cooling, positive drained moduli, the 22 C swelling met."""
    lam = np.geomspace(1.0 + 1e-6, 20.0, 4000)
    prev = None
    for Tc in np.linspace(T_HOT, T_COLD, 24):
        r = p.free_residual(lam, Tc)
        n_roots = int(np.sum(np.sign(r[1:]) != np.sign(r[:-1])))
        if n_roots != 1:
            return f"{n_roots} free-swelling states at {Tc:.1f} C (phase transition in range)"
        x = p.free_stretch(Tc)
        if prev is not None and x < prev - 1e-12:
            return f"the gel deswells on cooling at {Tc:.1f} C"
        prev = x
        E, nu = p.moduli(Tc)
        if not (E > 0.0 and -1.0 < nu < 0.5):
            return f"drained moduli E={E:.3g} kPa, nu={nu:.3g} at {Tc:.1f} C"
    got = p.free_stretch(T_COLD) / p.lam_hot
    if abs(got - ratio_cold) > 1e-3 * ratio_cold:
        return f"22 C swelling ratio {got:.4f}, wanted {ratio_cold:.4f}"
    return ""


class FieldGelLaw:
    """The field-theory gel as a point law of the FE solver: load fraction -> temperature.

    ``lam = 0`` is 45 C (the stress-free reference), ``lam = 1`` is 22 C, linear in between
    (chi is linear in T, so the load path is a straight line in chi).


    Parameters
    ----------
    params : GelFieldParams
    scale : ndarray, optional
        Per-point factor on the whole energy (one per masked point), e.g. ``E(x, y) / E_gel``
        of a cross-link gradient: the stiffness scales, the free-swelling curve is unchanged.
    """

    def __init__(self, params: GelFieldParams, scale: np.ndarray | None = None):
        self.params = params
        self.scale = None if scale is None else np.asarray(scale, dtype=float)

    @staticmethod
    def temperature(lam) -> float:
        """Temperature (deg C) at load fraction ``lam``."""
        return T_HOT + (T_COLD - T_HOT) * float(lam)

    def _scaled(self, arrays):
        if self.scale is None:
            return arrays
        return tuple(x * self.scale for x in arrays)

    def energy_density(self, F, lam):
        W = self.params.energy_density(F, self.temperature(lam))
        return W if self.scale is None else W * self.scale

    def tangent_plane(self, F, lam):
        return self._scaled(self.params.tangent_plane(F, self.temperature(lam)))

    def tangent(self, F, lam):
        return self._scaled(self.params.tangent(F, self.temperature(lam)))
