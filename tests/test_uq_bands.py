"""Uncertainty bands along a sweep: analytic quantiles, fixed-parameter sweeps, surrogates."""

import json

import numpy as np
import pytest
from foldq.uq import MemoryStore, band, pce
from foldq.uq.benchmarks import ISHIGAMI, ishigami, linear, linear_problem

SWEEP = np.array([-1.0, 0.0, 2.0])


def fragile_linear(x1, x2):
    if x2 > 0.9:
        raise RuntimeError("diverged")
    return linear(x1, x2)


def test_band_of_linear_model_matches_analytic_quantiles():
    res = band(linear, linear_problem(), "x1", SWEEP, n=512, seed=1, executor="serial",
               progress=False)
    # at fixed x1 = s the output is 1 + 2 s + 3 U(0, 1)
    expected_q = 1 + 2 * SWEEP[:, None] + 3 * np.array([0.05, 0.5, 0.95])
    np.testing.assert_allclose(res.quantiles, expected_q, atol=0.02)
    np.testing.assert_allclose(res.mean, 2.5 + 2 * SWEEP, atol=0.01)
    np.testing.assert_allclose(res.sd, 3 / np.sqrt(12), rtol=0.01)
    df = res.to_frame()
    assert list(df.index) == list(SWEEP)
    assert {"q5", "q50", "q95", "mean", "sd", "mean_minus_sd", "mean_plus_sd"} <= set(df.columns)
    assert "surrogate_rmse" not in df.columns and res.surrogate_rmse is None
    json.dumps(res.to_dict())


def test_band_over_a_fixed_parameter_with_store():
    store = MemoryStore()
    res = band(ishigami, ISHIGAMI.problem, "a", [0.0, 7.0], n=1024, seed=2, executor="serial",
               store=store, progress=False)
    np.testing.assert_allclose(res.mean, [0.0, 3.5], atol=0.05)  # E[f] = a / 2
    assert store.stats().n_total == 2 * 1024
    again = band(ishigami, ISHIGAMI.problem, "a", [0.0, 7.0], n=1024, seed=2, executor="serial",
                 store=store, progress=False)
    assert again.to_dict() == res.to_dict()
    assert store.stats().n_total == 2 * 1024


def test_surrogate_band_reports_its_own_error():
    exact = pce(linear, linear_problem(), 40, max_order=2, seed=3, executor="serial",
                progress=False, n_bootstrap=0)
    res = band(exact, linear_problem(), "x1", SWEEP, n=512, seed=1)
    ref = band(linear, linear_problem(), "x1", SWEEP, n=512, seed=1, executor="serial",
               progress=False)
    assert res.source == "surrogate" and res.surrogate_rmse < 1e-10
    np.testing.assert_allclose(res.quantiles, ref.quantiles, atol=1e-9)

    rough = pce(ishigami, ISHIGAMI.problem, 60, max_order=3, seed=3, executor="serial",
                progress=False, n_bootstrap=0)
    rb = band(rough, ISHIGAMI.problem, "x1", [0.0, 1.0], n=256, seed=4)
    assert rb.surrogate_rmse == pytest.approx(rough.loo_rmse) and rb.surrogate_rmse > 0.1
    np.testing.assert_allclose(rb.sd_total, np.sqrt(rb.sd**2 + rough.loo_rmse**2))
    assert {"surrogate_rmse", "sd_total"} <= set(rb.to_frame().columns)
    with pytest.raises(ValueError, match="not an input of the surrogate"):
        band(rough, ISHIGAMI.problem, "a", [1.0], n=16, seed=0)


def test_failures_counted_per_sweep_value():
    res = band(fragile_linear, linear_problem(), "x1", SWEEP, n=200, seed=5, executor="serial",
               progress=False, design="random")
    assert np.all(res.n_failed > 0) and np.all(res.n_failed == res.n_failed[0])  # same design
    assert np.all(res.quantiles[:, 2] < 1 + 2 * SWEEP + 3 * 0.9 + 1e-9)  # failed tail dropped


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [({"quantiles": (0.5, 1.0)}, "quantiles"), ({"sweep_values": []}, "sweep_values"),
     ({"sweep_name": "1x"}, "sweep_name")],
)
def test_band_validation(kwargs, field):
    args = {"sweep_name": "x1", "sweep_values": [0.0], **kwargs}
    with pytest.raises(ValueError, match=field):
        band(linear, linear_problem(), n=8, seed=0, executor="serial", **args)
