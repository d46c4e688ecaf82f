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
