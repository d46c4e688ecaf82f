"""The field-theory gel (model.gel_field): its own free-swelling curve, moduli and tangent."""

from __future__ import annotations

import numpy as np
import pytest
from foldq.model import FoldModel
from foldq.model.fold import material_field
from foldq.model.gel_field import FieldGelLaw, fit_gel_field
from foldq.model.materials import free_swelling_curve
from foldq.model.mesh import build_mesh
from foldq.model.solver import FoldSolver, SolverOptions
from foldq.model.spec import parse

T_MEAS = np.array([45.0, 40.2, 38.1, 34.7, 28.6, 22.0])


@pytest.fixture(scope="module")
def gel():
    return fit_gel_field(22.0, 0.28, 0.9016)


def test_fit_meets_its_targets(gel):
    E, nu = gel.moduli(22.0)
    assert E == pytest.approx(22.0, rel=1e-4)
    assert nu == pytest.approx(0.28, abs=1e-6)
    ratio = np.array([gel.free_stretch(t) for t in T_MEAS]) / gel.lam_hot
    # end points exact (weighted), the rest within the four-constant fit of the curve
    assert ratio[0] == pytest.approx(1.0, abs=1e-9)
    assert ratio[-1] - 1.0 == pytest.approx(0.9016, abs=1e-3)
    assert np.max(np.abs(ratio - 1.0 - free_swelling_curve(T_MEAS, "secant"))) < 0.06


def test_reference_is_stress_free_and_free_swelling_is_stress_free(gel):
    law = FieldGelLaw(gel)
    for lam in (0.0, 0.37, 1.0):
        T = law.temperature(lam)
        s = gel.free_stretch(T) / gel.lam_hot
        F = s * np.eye(3)[:, :, None]
        P = law.tangent_plane(F, lam)[0]
        assert np.max(np.abs(P)) < 1e-8 * gel.G_dry


def test_tangent_and_stress_are_consistent(gel, rng):
    F = np.eye(3)[:, :, None] + 0.2 * rng.uniform(-1.0, 1.0, (3, 3, 5))
    F[:2, 2] = F[2, :2] = 0.0
    F *= 1.4
    P, A, A_p3, A_33 = gel.tangent_plane(F, 30.0)
    h = 1e-6
    for k in range(2):
        for L in range(2):
            Fp, Fm = F.copy(), F.copy()
            Fp[k, L] += h
            Fm[k, L] -= h
            dP = (gel.tangent_plane(Fp, 30.0)[0] - gel.tangent_plane(Fm, 30.0)[0]) / (2 * h)
            np.testing.assert_allclose(dP[:2, :2], A[:, :, k, L], atol=1e-6 * np.abs(A).max())
            np.testing.assert_allclose(dP[2, 2], A_p3[k, L], atol=1e-6 * np.abs(A).max())
            dW = (gel.energy_density(Fp, 30.0) - gel.energy_density(Fm, 30.0)) / (2 * h)
            np.testing.assert_allclose(dW, P[k, L], atol=1e-5 * np.abs(P).max())
    Fp, Fm = F.copy(), F.copy()
    Fp[2, 2] += h
    Fm[2, 2] -= h
    d33 = (gel.tangent_plane(Fp, 30.0)[0][2, 2] - gel.tangent_plane(Fm, 30.0)[0][2, 2]) / (2 * h)
    np.testing.assert_allclose(d33, A_33, atol=1e-6 * np.abs(A_33).max())


def test_unconstrained_fe_gel_follows_its_free_swelling_curve(gel):
    """A gel on a negligibly stiff PDMS layer, out-of-plane stretch free (generalised plane
    strain): at every converged load step the out-of-plane stretch is the free stretch."""
    spec = parse(variant="bilayer", gel_model="field", E_pdms=1e-3, strip_length=6.0,
                 generalized_plane_strain=True)
    solver = FoldSolver(build_mesh(spec.geometry, spec.mesh),
                        SolverOptions(generalized_plane_strain=True))
    field = material_field(solver, spec.materials)
    seen = []
    solver.solve(field, callback=lambda lam, u: seen.append((lam, u[-1])))
    assert len(seen) >= 2 and seen[-1][0] == pytest.approx(1.0)
    for lam, stretch in seen:
        T = FieldGelLaw.temperature(lam)
        assert stretch == pytest.approx(gel.free_stretch(T) / gel.lam_hot, rel=1e-4)


def test_field_gel_folds_the_default_hinge():
    a = FoldModel(warm=None).angle(gel_model="field")
    assert 30.0 < a < 150.0


def test_full_tangent_matches_finite_differences(gel, rng):
    F = 1.3 * (np.eye(3)[:, :, None] + 0.2 * rng.uniform(-1.0, 1.0, (3, 3, 4)))
    P, A = gel.tangent(F, 35.0)
    h = 1e-6
    for k in range(3):
        for L in range(3):
            Fp, Fm = F.copy(), F.copy()
            Fp[k, L] += h
            Fm[k, L] -= h
            dP = (gel.tangent(Fp, 35.0)[0] - gel.tangent(Fm, 35.0)[0]) / (2 * h)
            np.testing.assert_allclose(dP, A[:, :, k, L], atol=1e-6 * np.abs(A).max())


def test_uniform_modulus_field_changes_nothing():
    fm = FoldModel(warm=None)
    a = fm.angle(gel_model="field", hinge_width=1.1)
    b = fm.solve(E_gel_field=lambda x, y: np.full_like(x, 22.0), gel_model="field",
                 hinge_width=1.1).angle_deg
    assert b == pytest.approx(a, abs=1e-9)


def test_path_model_refuses_the_field_gel():
    from foldq.model.path import CoolingPath, PathModel

    with pytest.raises(ValueError, match="gel_model"):
        PathModel().angle(CoolingPath(n_steps=3), gel_model="field")


def test_fit_refuses_a_volume_transition_inside_the_range():
    """At a free swelling of 0.45 every fit that meets nu = 0.28 has three free-swelling
    states at 45 C (a volume phase transition on the load path): refused, not solved."""
    from foldq.model.gel_field import _invalid

    with pytest.raises(ValueError, match="phase transition"):
        fit_gel_field(22.0, 0.28, 0.45)
    good = fit_gel_field(22.0, 0.28, 0.9016)
    assert _invalid(good, 1.9016) == ""
