"""Verification of the constitutive kernels: consistent stress and tangent, invariance."""

from __future__ import annotations

import numpy as np
import pytest
from foldq.model.mechanics import (
    ENERGY_CONVENTIONS,
    energy_density,
    first_piola,
    lame_from_young,
    tangent,
    tangent_plane,
)

MU, KAPPA = lame_from_young(np.array([22.0, 2000.0, 300.0, 50.0, 900.0]),
                            np.array([0.28, 0.49, 0.14, 0.3, 0.45]))
SWELL = np.array([1.9, 1.0, 1.3, 0.8, 1.05])  # eigenstretch s = 1 + eps per point
H = 1e-6


def _rel(a, b):
    return np.max(np.abs(a - b)) / np.max(np.abs(b))


def test_lame_from_young():
    mu, kappa = lame_from_young(2000.0, 0.25)
    assert mu == pytest.approx(800.0)
    assert kappa == pytest.approx(2000.0 / 1.5)


@pytest.mark.parametrize("energy", ENERGY_CONVENTIONS)
def test_stress_is_energy_derivative(rng, random_F, energy):
    F = random_F(rng)
    P = first_piola(F, MU, KAPPA, SWELL, energy)
    fd = np.zeros_like(P)
    for i in range(3):
        for j in range(3):
            dF = np.zeros_like(F)
            dF[i, j] = H
            fd[i, j] = (energy_density(F + dF, MU, KAPPA, SWELL, energy)
                        - energy_density(F - dF, MU, KAPPA, SWELL, energy)) / (2 * H)
    assert _rel(fd, P) < 1e-6


@pytest.mark.parametrize("energy", ENERGY_CONVENTIONS)
def test_tangent_is_stress_derivative(rng, random_F, energy):
    F = random_F(rng)
    P, A = tangent(F, MU, KAPPA, SWELL, energy)
    assert np.allclose(P, first_piola(F, MU, KAPPA, SWELL, energy), rtol=1e-13, atol=0)
    fd = np.zeros_like(A)
    for k in range(3):
        for L in range(3):
            dF = np.zeros_like(F)
            dF[k, L] = H
            fd[:, :, k, L] = (first_piola(F + dF, MU, KAPPA, SWELL, energy)
                              - first_piola(F - dF, MU, KAPPA, SWELL, energy)) / (2 * H)
    assert _rel(fd, A) < 1e-6
    # major symmetry of a hyperelastic tangent
    assert np.allclose(A, np.einsum("iJkL...->kLiJ...", A), rtol=0, atol=1e-9 * np.abs(A).max())


@pytest.mark.parametrize("energy", ENERGY_CONVENTIONS)
def test_tangent_plane_blocks(rng, random_F, energy):
    F = random_F(rng, plane=True)
    P, A, A_p3, A_33 = tangent_plane(F, MU, KAPPA, SWELL, energy)
    P3, A3 = tangent(F, MU, KAPPA, SWELL, energy)
    assert np.allclose(P, P3, rtol=1e-13, atol=0)

    def dP(k, L):
        dF = np.zeros_like(F)
        dF[k, L] = H
        return (first_piola(F + dF, MU, KAPPA, SWELL, energy)
                - first_piola(F - dF, MU, KAPPA, SWELL, energy)) / (2 * H)

    fd = np.zeros_like(A)
    for k in range(2):
        for L in range(2):
            fd[:, :, k, L] = dP(k, L)[:2, :2]
    assert _rel(fd, A) < 1e-6
    d33 = dP(2, 2)
    assert _rel(d33[:2, :2], A_p3) < 1e-6
    assert _rel(d33[2, 2], A_33) < 1e-6
    assert _rel(A3[:2, :2, :2, :2], A) < 1e-12


def _rotation(theta):
    R = np.zeros((3, 3, theta.size))
    c, s = np.cos(theta), np.sin(theta)
    R[0, 0], R[0, 1], R[1, 0], R[1, 1], R[2, 2] = c, -s, s, c, 1.0
    return R


@pytest.mark.parametrize("energy", ENERGY_CONVENTIONS)
def test_rigid_rotation_of_swollen_state_is_stress_free(rng, energy):
    theta = rng.uniform(-np.pi, np.pi, SWELL.size)
    F = SWELL * _rotation(theta)  # free swelling followed by a rigid rotation
    assert np.max(np.abs(first_piola(F, MU, KAPPA, SWELL, energy))) < 1e-10 * MU.max()
    assert np.max(np.abs(energy_density(F, MU, KAPPA, SWELL, energy))) < 1e-10 * MU.max()
    # and an unswollen material is stressed by the same deformation in proportion to eps
    P0 = first_piola(F, MU, KAPPA, 1.0, energy)
    assert np.all(np.abs(P0[:, :, SWELL != 1.0]).max(axis=(0, 1)) > 1e-3 * MU[SWELL != 1.0])


def test_unknown_energy_convention():
    with pytest.raises(ValueError, match="energy"):
        energy_density(np.eye(3)[:, :, None], 1.0, 1.0, 1.0, energy="current")
