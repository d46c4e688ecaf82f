"""The fold study's dependence analysis, checked on a linear Gaussian model.

For ``y = b1 x1 + b2 x2 + b3 x3`` with ``(x1, x2)`` bivariate normal (sds s1, s2, correlation
r) and ``x3`` independent, the Shapley effects have the closed form (Owen & Prieur 2017;
Iooss & Prieur 2019, section 3.1)

    Sh1 V = b1^2 s1^2 (1 - r^2 / 2) + r b1 b2 s1 s2 + r^2 b2^2 s2^2 / 2,   Sh3 V = b3^2 s3^2,

with ``V = b1^2 s1^2 + b2^2 s2^2 + 2 r b1 b2 s1 s2 + b3^2 s3^2``, and the grouped first-order
index of ``{x1, x2}`` is ``(V - b3^2 s3^2) / V``. The thicknesses here are the study's own
(five printed samples), so ``r`` is the study's fitted correlation.
"""

import numpy as np
import pytest
from foldq import uq
from foldq.studies import dependence as dep

B = {"h_gel": 30.0, "h_pdms": -60.0, "E_gel": 0.8}


def _linear(**p):
    return sum(B[k] * p[k] for k in B)


@pytest.fixture(scope="module")
def result():
    g, p = (np.array(v) for v in dep.THICKNESSES.values())
    sd = {"h_gel": g.std(ddof=1), "h_pdms": p.std(ddof=1), "E_gel": 11.0}
    prob = uq.Problem(inputs=(uq.Input("h_gel", uq.normal(g.mean(), sd["h_gel"])),
                              uq.Input("h_pdms", uq.normal(p.mean(), sd["h_pdms"])),
                              uq.Input("E_gel", uq.normal(22.0, sd["E_gel"]))))
    pc = uq.pce(_linear, prob, n_evals=40, seed=3, progress=False, executor="serial")
    return dep.run(pc, dep.DependenceConfig(n_outer=4000, n_inner=3, n_grouped=4000)), sd


def _exact(s, r):
    a1, a2, a3 = (B[k] * s[k] for k in ("h_gel", "h_pdms", "E_gel"))
    V = a1**2 + a2**2 + 2 * r * a1 * a2 + a3**2
    sh1 = (a1**2 * (1 - r**2 / 2) + r * a1 * a2 + r**2 * a2**2 / 2) / V
    sh2 = (a2**2 * (1 - r**2 / 2) + r * a1 * a2 + r**2 * a1**2 / 2) / V
    return np.array([sh1, sh2, a3**2 / V]), (V - a3**2) / V, np.array([a1, a2, a3]) ** 2


def test_fitted_correlation_is_the_prints(result):
    res, _ = result
    g, p = (np.array(v) for v in dep.THICKNESSES.values())
    assert res.correlation == pytest.approx(np.corrcoef(g, p)[0, 1], abs=1e-12)
    assert res.correlation > 0.9


def test_shapley_effects_match_the_linear_gaussian_closed_form(result):
    res, prob = result
    sh, grouped_s1, a2 = _exact(prob, res.correlation)
    cor = res.correlated
    assert np.all(np.abs(cor.shapley - sh) <= 4 * cor.shapley_se + 0.01), (cor.shapley, sh)
    # independent law: Shapley = S1 = ST = a_i^2 / sum a^2
    ind = res.independent
    assert np.all(np.abs(ind.shapley - a2 / a2.sum()) <= 4 * ind.shapley_se + 0.01)
    # the correlation moves the shares by far more than the Monte Carlo error
    assert np.max(np.abs(cor.shapley - ind.shapley)) > 10 * np.max(cor.shapley_se)


def test_grouped_printing_index(result):
    res, prob = result
    _, grouped_s1, _ = _exact(prob, res.correlation)
    g = res.grouped_frame().loc["printing"]
    assert abs(g["S1"] - grouped_s1) <= 4 * g["S1_se"] + 0.01
    table = dep.write_frame(res)
    assert list(table["name"]) == ["h_gel", "h_pdms", "E_gel", "printing"]


def test_config_and_inputs_are_checked(result):
    with pytest.raises(ValueError, match="n_outer"):
        dep.DependenceConfig(n_outer=1)
    prob = uq.Problem(inputs=(uq.Input("x", uq.normal(0, 1)), uq.Input("y", uq.normal(0, 1))))
    pc = uq.pce(lambda x, y: x + y, prob, n_evals=20, seed=1, progress=False,
                executor="serial")
    with pytest.raises(ValueError, match="h_gel"):
        dep.run(pc)
