"""Smoke test of the FElupe peer check (skipped without the optional ``bench`` extra)."""

import json

import numpy as np
import pytest

fem = pytest.importorskip("felupe")

from foldq.model.mechanics import energy_density, first_piola, tangent  # noqa: E402
from foldq.studies.bench_felupe import (  # noqa: E402
    BenchCase,
    BenchConfig,
    SwollenNeoHooke,
    _json_safe,
    run,
)


@pytest.mark.parametrize("energy", ["swollen", "reference"])
def test_swollen_neo_hooke_matches_model_mechanics(energy):
    """The FElupe user material reproduces foldq's energy, stress and tangent."""
    rng = np.random.default_rng(3)
    F = np.eye(3)[:, :, None, None] + 0.2 * rng.standard_normal((3, 3, 2, 4))
    mu, kappa, eps = np.array([1.0, 2.0, 3.0, 4.0]), np.array([5.0, 9.0, 2.0, 7.0]), 0.3
    umat = SwollenNeoHooke(mu, kappa, np.full(4, eps), energy=energy)
    umat.lam = 0.7
    s = 1.0 + 0.7 * eps
    np.testing.assert_allclose(
        umat.function([F, None])[0], energy_density(F, mu, kappa, s, energy), rtol=1e-12
    )
    np.testing.assert_allclose(
        umat.gradient([F, np.zeros(0)])[0], first_piola(F, mu, kappa, s, energy), rtol=1e-11
    )
    np.testing.assert_allclose(
        umat.hessian([F, np.zeros(0)])[0], tangent(F, mu, kappa, s, energy)[1],
        rtol=1e-10, atol=1e-12,
    )


def test_bench_default_angle_agrees():
    res = run(BenchConfig(cases=(BenchCase("default"),), repeats=1))
    (case,) = res.cases
    assert res.passed
    assert abs(case.difference_deg) < 1e-6
    assert case.ndof_foldq == case.ndof_felupe
    assert case.nodes_match < 1e-9
    assert case.load_steps_felupe == pytest.approx(case.load_steps_foldq)
    assert case.time_ratio > 0
    d = json.loads(json.dumps(_json_safe(res.to_dict())))
    assert d["felupe_version"] == fem.__version__
    assert d["cases"][0]["params"]["h_gel"] == pytest.approx(case.params["h_gel"])


@pytest.mark.parametrize(
    "kwargs", [{"cases": ()}, {"repeats": 0}, {"tolerance_deg": 0.0}]
)
def test_bench_config_rejects_bad_values(kwargs):
    with pytest.raises(ValueError):
        BenchConfig(**kwargs)
