"""Limits with known answers: the small-strain bilayer against Timoshenko's beam theory."""

from __future__ import annotations

import pytest
from foldq.model.analytic import timoshenko_curvature
from foldq.model.fold import solve_fold
from foldq.studies.bench_limits import fe_curvature

EPS = 1e-3


@pytest.mark.parametrize(
    "h_gel, h_pdms, E_gel",
    [
        (0.6, 0.4, 22.0),  # the paper's hinge: n = E1/E2 ~ 0.01
        (0.3, 0.6, 200.0),
        (0.5, 0.5, 1000.0),
    ],
)
def test_bilayer_matches_timoshenko_plane_strain(h_gel, h_pdms, E_gel):
    res = solve_fold(variant="bilayer", h_gel=h_gel, h_pdms=h_pdms, E_gel=E_gel,
                     swelling_strain=EPS)
    kappa = timoshenko_curvature(h_gel, h_pdms, E_gel, 2000.0, EPS, nu_gel=0.28,
                                 nu_pdms=0.49, plane_strain=True)
    assert kappa > 0
    assert fe_curvature(res) == pytest.approx(kappa, rel=0.02)


def test_bilayer_curvature_is_linear_in_small_swelling():
    k1 = fe_curvature(solve_fold(variant="bilayer", swelling_strain=EPS))
    k2 = fe_curvature(solve_fold(variant="bilayer", swelling_strain=2 * EPS))
    assert k2 / k1 == pytest.approx(2.0, rel=2e-3)
