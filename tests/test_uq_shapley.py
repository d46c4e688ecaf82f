"""Dependent inputs: Gaussian copula sampling, Shapley effects, grouped Sobol' indices.

Reference case: the linear model ``Y = b1 X1 + b2 X2 + b3 X3`` with Gaussian inputs, X1
independent and corr(X2, X3) = rho. Its Shapley effects have the closed form of Iooss &
Prieur (2019), "Shapley effects for sensitivity analysis with correlated inputs: comparisons
with Sobol' indices, numerical estimation and applications", Int. J. Uncertain. Quantif.
9(5), 493-514, sec. 3.1 (also Owen & Prieur 2017, SIAM/ASA JUQ 5, 986-1002)::

    V   = b1^2 s1^2 + b2^2 s2^2 + b3^2 s3^2 + 2 rho b2 b3 s2 s3
    Sh1 = b1^2 s1^2 / V
    Sh2 = (b2^2 s2^2 + rho b2 b3 s2 s3 + rho^2 (b3^2 s3^2 - b2^2 s2^2) / 2) / V
    Sh3 = (b3^2 s3^2 + rho b2 b3 s2 s3 + rho^2 (b2^2 s2^2 - b3^2 s3^2) / 2) / V
"""

import numpy as np
import pytest
import scipy.stats
from foldq.uq import (
    GaussianCopula,
    Input,
    Problem,
    fit_pce,
    grouped_sobol,
    make_design,
    normal,
    random_design,
    saltelli_design,
    shapley_effects,
)
from foldq.uq.benchmarks import ISHIGAMI, ishigami_array
from foldq.uq.sobol import analyze_sobol

B = np.array([1.0, 2.0, 0.5])
S = np.array([1.0, 1.5, 2.0])
RHO = 0.6


def _linear_problem(rho=RHO):
    inputs = [Input(f"x{i + 1}", normal(0.0, s)) for i, s in enumerate(S)]
    corr = np.array([[1.0, rho], [rho, 1.0]])
    return Problem(inputs=inputs, copula=GaussianCopula(("x2", "x3"), corr))


def _linear(x):
    return x @ B


def _closed_form(rho=RHO):
    a1, a2, a3 = (B * S) ** 2
    c = rho * B[1] * B[2] * S[1] * S[2]
    v = a1 + a2 + a3 + 2 * c
    sh = np.array([a1, a2 + c + rho**2 * (a3 - a2) / 2, a3 + c + rho**2 * (a2 - a3) / 2]) / v
    return sh, v


def test_copula_samples_have_the_correlation_and_the_marginals():
    prob = _linear_problem()
    x = random_design(prob, 40_000, seed=1).values
    assert np.corrcoef(x[:, 1], x[:, 2])[0, 1] == pytest.approx(RHO, abs=0.01)
    assert abs(np.corrcoef(x[:, 0], x[:, 1])[0, 1]) < 0.02
    np.testing.assert_allclose(x.std(axis=0), S, rtol=0.02)
    # cdf inverts ppf (dependence removed)
    u = np.random.default_rng(0).random((50, 3))
    np.testing.assert_allclose(prob.cdf(prob.ppf(u)), u, atol=1e-10)
    assert prob.dependent and not prob.independent().dependent
    assert prob.independent().with_copula(prob.copula) == prob


def test_shapley_linear_gaussian_matches_iooss_prieur_closed_form():
    sh_exact, v = _closed_form()
    res = shapley_effects(_linear, _linear_problem(), n_outer=20_000, seed=2)
    assert res.variance == pytest.approx(v, rel=0.03)
    assert res.shapley.sum() == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_array_less(np.abs(res.shapley - sh_exact), 4 * res.shapley_se + 0.005)
    assert np.all(res.shapley_se < 0.02)
    # the closed form itself against Shapley values of the exact Gaussian cost function
    # c(u) = b_u' (S_uu - S_uv S_vv^-1 S_vu) b_u
    cov = np.diag(S) @ _linear_problem().correlation() @ np.diag(S)

    def cost(u):
        u = list(u)
        v = [j for j in range(3) if j not in u]
        if not u:
            return 0.0
        c = cov[np.ix_(u, u)]
        if v:
            c = c - cov[np.ix_(u, v)] @ np.linalg.solve(cov[np.ix_(v, v)], cov[np.ix_(v, u)])
        return float(B[u] @ c @ B[u])

    w = {0: 1 / 3, 1: 1 / 6, 2: 1 / 3}
    sh = [sum(w[len(u)] * (cost(set(u) | {i}) - cost(u)) for u in
              [(), *[(j,) for j in range(3) if j != i], tuple(j for j in range(3) if j != i)])
          for i in range(3)]
    np.testing.assert_allclose(np.array(sh) / v, sh_exact, rtol=1e-12)


def test_shapley_without_dependence_is_the_sobol_share():
    """Ishigami (independent): Sh1 = S1 + S13/2, Sh2 = S2, Sh3 = S13/2 with S13 = ST3."""
    res = shapley_effects(ishigami_array, ISHIGAMI.problem, n_outer=20_000, seed=3)
    s1, st = ISHIGAMI.S1, ISHIGAMI.ST
    exact = np.array([s1[0] + st[2] / 2, s1[1], st[2] / 2])
    np.testing.assert_array_less(np.abs(res.shapley - exact), 4 * res.shapley_se + 0.01)
    np.testing.assert_array_less(np.abs(res.first - s1), 4 * res.first_se + 0.005)
    np.testing.assert_array_less(np.abs(res.total - st), 4 * res.total_se + 0.005)


def test_grouped_indices_of_a_dependent_group():
    """A group holding both correlated inputs: first = total = Var(b2 X2 + b3 X3) / V."""
    _, v = _closed_form()
    exact = 1 - (B[0] * S[0]) ** 2 / v
    res = grouped_sobol(_linear, _linear_problem(), {"pair": ("x2", "x3")}, seed=4)
    assert res.groups == ("pair", "x1")
    np.testing.assert_allclose(res.first, [exact, 1 - exact], atol=5 * res.first_se.max() + 0.01)
    np.testing.assert_allclose(res.total, [exact, 1 - exact], atol=5 * res.total_se.max() + 0.01)
    with pytest.raises(ValueError, match="couples"):
        grouped_sobol(_linear, _linear_problem(), {"a": ("x2",)})


def test_dependent_problem_is_refused_by_sobol_and_pce_but_surrogate_works():
    prob = _linear_problem()
    design = saltelli_design(prob, 64, seed=0, replicates=16)
    with pytest.raises(ValueError, match="independent"):
        analyze_sobol(prob, _linear(design.values), replicates=16)
    with pytest.raises(ValueError, match="dependent"):
        fit_pce(prob, design.values, _linear(design.values))
    # the documented route: a PCE on the independent marginals, Shapley on the joint law
    ind = prob.independent()
    d = make_design(ind, 60, seed=1)
    sur = fit_pce(ind, d.values, _linear(d.values), n_bootstrap=0)
    res = shapley_effects(sur.predict, prob, n_outer=20_000, seed=2)
    np.testing.assert_allclose(res.shapley, _closed_form()[0], atol=0.03)


def test_copula_fit_and_scipy_marginals():
    h_gel = [0.62, 0.58, 0.66, 0.55, 0.60]
    h_pdms = [0.41, 0.38, 0.44, 0.36, 0.40]
    cop = GaussianCopula.fit({"h_gel": h_gel, "h_pdms": h_pdms})
    assert cop.corr[0, 1] == pytest.approx(np.corrcoef(h_gel, h_pdms)[0, 1])
    inp = Input("k", scipy.stats.gamma(2.0, scale=0.5))
    assert inp.dist.kind == "scipy" and inp.dist.germ == "normal"
    assert Input("b", scipy.stats.beta(2.0, 3.0)).dist.germ == "uniform"
    u = np.linspace(0.05, 0.95, 7)
    np.testing.assert_allclose(inp.dist.ppf(u), scipy.stats.gamma(2.0, scale=0.5).ppf(u))
    assert inp.to_dict()["name"] == "gamma"
    with pytest.raises(ValueError, match="positive definite|symmetric"):
        GaussianCopula(("a", "b"), [[1.0, 0.5], [0.4, 1.0]])
    with pytest.raises(ValueError, match="not inputs"):
        Problem(inputs=[Input("a", normal(0, 1)), Input("c", normal(0, 1))], copula=cop)


def test_with_fixed_drops_the_copula_of_a_fixed_input():
    prob = _linear_problem()
    assert prob.with_fixed(x3=0.0).copula is None
    kept = prob.with_fixed(x1=0.0)
    assert kept.copula is not None and kept.copula.names == ("x2", "x3")
    assert kept.to_dict()["copula"]["corr"][0][1] == pytest.approx(RHO)
