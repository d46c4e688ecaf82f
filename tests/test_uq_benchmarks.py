"""Reference problems: analytic values against published numbers and brute-force Monte Carlo."""

import numpy as np
import pytest
from foldq.uq import evaluate, sobol_design
from foldq.uq.benchmarks import (
    ISHIGAMI,
    LINEAR_MEAN,
    LINEAR_SD,
    ishigami,
    linear,
    linear_problem,
    sobol_g,
    sobol_g_benchmark,
    sobol_g_indices,
)


def test_ishigami_published_indices():
    # Saltelli et al. (2008), Global Sensitivity Analysis: The Primer, for a = 7, b = 0.1
    np.testing.assert_allclose(ISHIGAMI.S1, [0.3139, 0.4424, 0.0], atol=1e-4)
    np.testing.assert_allclose(ISHIGAMI.ST, [0.5576, 0.4424, 0.2437], atol=1e-4)
    assert ISHIGAMI.variance == pytest.approx(13.8446, abs=1e-4)


def test_sobol_g_indices_properties():
    s1, st = sobol_g_indices([0.0, 0.0])
    # two identical inputs with a = 0: V_i = 1/3, V = (4/3)**2 - 1 = 7/9
    np.testing.assert_allclose(s1, [3 / 7, 3 / 7])
    np.testing.assert_allclose(st, [4 / 7, 4 / 7])
    bench = sobol_g_benchmark()
    assert np.all(bench.ST >= bench.S1) and bench.S1.sum() <= 1
    with pytest.raises(ValueError, match="a must"):
        sobol_g_benchmark([-1.0])


@pytest.mark.parametrize(
    ("f", "bench"),
    [(ishigami, ISHIGAMI), (sobol_g, sobol_g_benchmark())],
    ids=["ishigami", "sobol_g"],
)
def test_mean_and_variance_by_qmc(f, bench):
    ev = evaluate(f, sobol_design(bench.problem, 4096, seed=0), executor="serial", progress=False)
    assert ev.outputs.mean() == pytest.approx(bench.mean, abs=0.02 * np.sqrt(bench.variance))
    assert ev.outputs.var() == pytest.approx(bench.variance, rel=0.03)


def test_linear_reference():
    ev = evaluate(linear, sobol_design(linear_problem(), 4096, seed=0), executor="serial",
                  progress=False)
    assert ev.outputs.mean() == pytest.approx(LINEAR_MEAN, abs=0.01)
    assert ev.outputs.std() == pytest.approx(LINEAR_SD, rel=0.01)


def test_vectorised_forms_equal_the_scalar_models():
    from foldq.uq.benchmarks import (
        ISHIGAMI,
        ishigami,
        ishigami_array,
        sobol_g,
        sobol_g_array,
        sobol_g_problem,
    )
    from foldq.uq.sampling import random_design

    x = random_design(ISHIGAMI.problem, 20, seed=0).values
    np.testing.assert_allclose(ishigami_array(x), [ishigami(*r) for r in x], rtol=1e-14)
    a = (0.0, 1.0, 9.0)
    x = random_design(sobol_g_problem(a), 20, seed=1).values
    expected = [sobol_g(a, **{f"x{i + 1}": v for i, v in enumerate(r)}) for r in x]
    np.testing.assert_allclose(sobol_g_array(x, a), expected, rtol=1e-14)


def test_borehole_physics():
    """Flow is proportional to the head difference Hu - Hl and falls with the length L."""
    from foldq.uq.benchmarks import BOREHOLE_BOUNDS, borehole_array

    mid = np.array([(lo + hi) / 2 for _, lo, hi in BOREHOLE_BOUNDS])
    x = np.tile(mid, (3, 1))
    x[1, 3] += 50.0  # Hu
    x[2, 6] += 200.0  # L
    y = borehole_array(x)
    assert y[1] / y[0] == pytest.approx((mid[3] + 50 - mid[5]) / (mid[3] - mid[5]), rel=1e-12)
    assert y[2] < y[0]
    assert 10 < y[0] < 300  # m^3/yr


def test_bench_uq_smoke_run_has_every_section():
    from foldq.studies import bench_uq

    res = bench_uq.run(bench_uq.BenchUQConfig.smoke())
    assert set(res) >= {"pce", "pce_unseen", "saltelli", "sequential", "control", "config"}
    ctl = res["control"]["ishigami"]["surrogates"]["good"]["rows"][0]
    assert 0 <= ctl["coverage"] <= 1
    assert ctl["median_max_halfwidth"] < ctl["median_max_halfwidth_plain"]
    assert set(res["pce"]) == {"ishigami", "sobol_g8"}
    assert set(res["pce_unseen"]) == {"borehole", "sobol_g6_other_a"}
    seq = res["sequential"]["ishigami"]
    assert seq["stopped_by_tolerance"] == 1 and seq["runs"][0]["max_error"] < 0.05
    row = res["saltelli"]["sobol_g8"]["rows"][0]
    assert 0 <= row["coverage"] <= 1 and row["median_halfwidth_over_error"] > 0
