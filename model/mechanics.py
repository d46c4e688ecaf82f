"""Compressible neo-Hookean solid with an isotropic swelling eigenstretch.

Everything here is a pure, vectorised function of the deformation gradient. Arrays carry the
tensor indices first and any number of trailing "point" axes (elements, quadrature points), so
``F`` has shape ``(3, 3, ...)`` and the tangent ``(3, 3, 3, 3, ...)``.

Model (the paper's Abaqus neo-Hookean, ``C10 = mu/2``, ``D1 = 2/kappa``)::

    W(Fe) = mu/2 (J^-2/3 I1 - 3) + kappa/2 (J - 1)^2,     J = det Fe,  I1 = tr(Fe^T Fe)

with the multiplicative split ``F = Fe Fs``, ``Fs = s I`` (``s = 1 + eps``, eps the free linear
swelling strain). The energy density is per unit *swollen* volume (``energy="swollen"``, total
energy per reference volume ``s^3 W(Fe)``) or per unit *reference* volume
(``energy="reference"``, total energy ``W(Fe)``); see :func:`first_piola`.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "lame_from_young",
    "energy_density",
    "first_piola",
    "tangent",
    "ENERGY_CONVENTIONS",
    "det3",
    "inv_transpose3",
]

ENERGY_CONVENTIONS = ("swollen", "reference")


def lame_from_young(E, nu):
    """Shear and bulk modulus of the neo-Hookean model from small-strain E and nu.

    Parameters
    ----------
    E : float or ndarray
        Young's modulus (any stress unit; foldq uses kPa).
    nu : float or ndarray
        Poisson's ratio, in (-1, 0.5).

    Returns
    -------
    mu, kappa : ndarray
        Shear modulus ``E / (2 (1 + nu))`` and bulk modulus ``E / (3 (1 - 2 nu))``.
    """
    E = np.asarray(E, dtype=float)
    nu = np.asarray(nu, dtype=float)
    return E / (2.0 * (1.0 + nu)), E / (3.0 * (1.0 - 2.0 * nu))


def _det3(F):
    return (
        F[0, 0] * (F[1, 1] * F[2, 2] - F[1, 2] * F[2, 1])
        - F[0, 1] * (F[1, 0] * F[2, 2] - F[1, 2] * F[2, 0])
        + F[0, 2] * (F[1, 0] * F[2, 1] - F[1, 1] * F[2, 0])
    )


def _inv_transpose3(F, J):
    """Cofactor / J, i.e. F^-T, for arrays of shape (3, 3, ...)."""
    C = np.empty_like(F)
    C[0, 0] = F[1, 1] * F[2, 2] - F[1, 2] * F[2, 1]
    C[0, 1] = F[1, 2] * F[2, 0] - F[1, 0] * F[2, 2]
    C[0, 2] = F[1, 0] * F[2, 1] - F[1, 1] * F[2, 0]
    C[1, 0] = F[0, 2] * F[2, 1] - F[0, 1] * F[2, 2]
    C[1, 1] = F[0, 0] * F[2, 2] - F[0, 2] * F[2, 0]
    C[1, 2] = F[0, 1] * F[2, 0] - F[0, 0] * F[2, 1]
    C[2, 0] = F[0, 1] * F[1, 2] - F[0, 2] * F[1, 1]
    C[2, 1] = F[0, 2] * F[1, 0] - F[0, 0] * F[1, 2]
    C[2, 2] = F[0, 0] * F[1, 1] - F[0, 1] * F[1, 0]
    return C / J


def det3(F):
    """Determinant of arrays of 3x3 matrices, shape (3, 3, ...) -> (...)."""
    return _det3(F)


def inv_transpose3(F, J):
    """``F^-T`` of arrays of 3x3 matrices given their determinants ``J``."""
    return _inv_transpose3(F, J)


def _volume_factor(s, energy: str):
    if energy == "swollen":
        return s**3
    if energy == "reference":
        return np.ones_like(s)
    raise ValueError(f"energy must be one of {ENERGY_CONVENTIONS}, got {energy!r}")


def energy_density(F, mu, kappa, s=1.0, energy: str = "swollen"):
    """Strain energy per unit reference volume.

    Parameters
    ----------
    F : ndarray, shape (3, 3, ...)
        Total deformation gradient.
    mu, kappa : float or ndarray, broadcastable to ``F.shape[2:]``
        Shear and bulk modulus of the swollen (current-temperature) material.
    s : float or ndarray
        Isotropic swelling stretch ``1 + eps`` (1 for an inert material).
    energy : {"swollen", "reference"}
        Whether ``W`` is an energy per unit swollen volume (scaled by ``s^3``) or per unit
        reference volume.

    Returns
    -------
    ndarray, shape ``F.shape[2:]``
    """
    s = np.asarray(s, dtype=float)
    Fe = F / s
    J = _det3(Fe)
    I1 = np.einsum("ij...,ij...->...", Fe, Fe)
    W = 0.5 * mu * (J ** (-2.0 / 3.0) * I1 - 3.0) + 0.5 * kappa * (J - 1.0) ** 2
    return _volume_factor(s, energy) * W


def _elastic_piola(Fe, mu, kappa):
    J = _det3(Fe)
    FiT = _inv_transpose3(Fe, J)
    I1 = np.einsum("ij...,ij...->...", Fe, Fe)
    Jm = J ** (-2.0 / 3.0)
    P = mu * Jm * (Fe - I1 / 3.0 * FiT) + kappa * J * (J - 1.0) * FiT
    return P, J, FiT, I1, Jm


def first_piola(F, mu, kappa, s=1.0, energy: str = "swollen"):
    """First Piola-Kirchhoff stress ``P = dW/dF`` (per reference area).

    With ``Fe = F / s``: ``P = c(s) / s * Pe(Fe)`` where ``Pe = dW/dFe`` and ``c = s^3``
    (``energy="swollen"``) or 1 (``"reference"``).

    Returns
    -------
    ndarray, shape (3, 3, ...)
    """
    s = np.asarray(s, dtype=float)
    Pe = _elastic_piola(F / s, mu, kappa)[0]
    return (_volume_factor(s, energy) / s) * Pe


def tangent(F, mu, kappa, s=1.0, energy: str = "swollen"):
    """Stress and consistent tangent ``A_iJkL = dP_iJ / dF_kL``.

    Returns
    -------
    P : ndarray, shape (3, 3, ...)
    A : ndarray, shape (3, 3, 3, 3, ...)
    """
    s = np.asarray(s, dtype=float)
    Fe = F / s
    Pe, J, FiT, I1, Jm = _elastic_piola(Fe, mu, kappa)
    eye = np.eye(3).reshape((3, 3) + (1,) * (F.ndim - 2))
    dev = Fe - I1 / 3.0 * FiT
    # d(J^-2/3)/dFe = -2/3 J^-2/3 FiT ; dI1/dFe = 2 Fe ; dFiT_iJ/dFe_kL = -FiT_iL FiT_kJ
    A = (
        np.einsum("ik...,JL...->iJkL...", eye, eye) * 1.0
        - (2.0 / 3.0) * np.einsum("iJ...,kL...->iJkL...", dev, FiT)
        - (2.0 / 3.0) * np.einsum("iJ...,kL...->iJkL...", FiT, Fe)
        + (I1 / 3.0) * np.einsum("iL...,kJ...->iJkL...", FiT, FiT)
    ) * (mu * Jm)
    A = A + kappa * (
        (2.0 * J * J - J) * np.einsum("iJ...,kL...->iJkL...", FiT, FiT)
        - (J * J - J) * np.einsum("iL...,kJ...->iJkL...", FiT, FiT)
    )
    c = _volume_factor(s, energy)
    return (c / s) * Pe, (c / s**2) * A


def tangent_plane(F, mu, kappa, s=1.0, energy: str = "swollen"):
    """Stress and the tangent blocks needed in (generalised) plane strain.

    ``F`` has the plane-strain structure (``F[:2, 2] = F[2, :2] = 0``). Computes only what a
    2D solve contracts: 4x fewer operations than :func:`tangent`.

    Returns
    -------
    P : ndarray, shape (3, 3, ...)
    A : ndarray, shape (2, 2, 2, 2, ...)
        In-plane block ``dP_iJ / dF_kL``, i, J, k, L in {0, 1}.
    A_p3 : ndarray, shape (2, 2, ...)
        ``dP_iJ / dF_33`` (equal to ``dP_33 / dF_iJ`` by symmetry of the tangent).
    A_33 : ndarray, shape (...)
        ``dP_33 / dF_33``.
    """
    s = np.asarray(s, dtype=float)
    Fe = F / s
    Pe, J, FiT, I1, Jm = _elastic_piola(Fe, mu, kappa)
    f, g = Fe[:2, :2], FiT[:2, :2]
    dev = f - I1 / 3.0 * g
    eye = np.eye(2).reshape((2, 2) + (1,) * (F.ndim - 2))
    muJ = mu * Jm
    a1 = 2.0 * J * J - J
    a2 = J * J - J
    A = (
        muJ
        * (
            np.einsum("ik...,JL...->iJkL...", eye, eye)
            - (2.0 / 3.0) * (np.einsum("iJ...,kL...->iJkL...", dev, g)
                             + np.einsum("iJ...,kL...->iJkL...", g, f))
            + (I1 / 3.0) * np.einsum("iL...,kJ...->iJkL...", g, g)
        )
        + kappa * (a1 * np.einsum("iJ...,kL...->iJkL...", g, g)
                   - a2 * np.einsum("iL...,kJ...->iJkL...", g, g))
    )
    f33, g33 = Fe[2, 2], FiT[2, 2]
    A_p3 = muJ * (-(2.0 / 3.0) * (dev * g33 + g * f33)) + kappa * a1 * g * g33
    dev33 = f33 - I1 / 3.0 * g33
    A_33 = muJ * (1.0 - (2.0 / 3.0) * dev33 * g33 - (2.0 / 3.0) * g33 * f33
                  + (I1 / 3.0) * g33 * g33) + kappa * (a1 - a2) * g33 * g33
    c = _volume_factor(s, energy)
    return (c / s) * Pe, (c / s**2) * A, (c / s**2) * A_p3, (c / s**2) * A_33
