"""Polynomial chaos: Ishigami indices, exact reproduction of polynomials, LOO, surrogate API."""

import itertools
import json

import numpy as np
import pytest
from foldq.uq import Input, Problem, evaluate, fit_pce, lognormal, pce, random_design, truncnormal
from foldq.uq.benchmarks import ISHIGAMI, ishigami, polynomial, polynomial_problem
from foldq.uq.pce import _basis, _multi_indices, _univariate


def log_model(k, x):
    return float(np.log(k)) + 2.0 * x


def fragile(x1, x2, x3, a, b):
    if x1 + x2 > 4.0:
        raise RuntimeError("diverged")
    return ishigami(x1, x2, x3, a, b)


def _exact_polynomial_indices():
    """Mean, variance, S1, ST of `polynomial` by tensor Gauss quadrature (exact for it)."""
    gl, wl = np.polynomial.legendre.leggauss(6)
    gh, wh = np.polynomial.hermite_e.hermegauss(6)
    wl, wh = wl / wl.sum(), wh / wh.sum()
    x1 = 0.5 + 1.5 * gl  # U(-1, 2)
    x2 = 0.5 + 0.3 * gh  # N(0.5, 0.3)
    x3 = 0.5 + 0.5 * gl  # U(0, 1)
    grid = np.array(np.meshgrid(x1, x2, x3, indexing="ij"))
    w = np.einsum("i,j,k->ijk", wl, wh, wl)
    f = polynomial(*grid)
    mean = (w * f).sum()
    var = (w * (f - mean) ** 2).sum()
    ws = (wl, wh, wl)
    s1, st = [], []
    for i in range(3):
        others = tuple(j for j in range(3) if j != i)
        cond = (w * f).sum(axis=others) / w.sum(axis=others)  # E[f | x_i]
        s1.append((ws[i] * (cond - mean) ** 2).sum() / var)
        cond_not_i = (w * f).sum(axis=i) / w.sum(axis=i)  # E[f | x_~i]
        w_not_i = w.sum(axis=i)
        st.append(1 - (w_not_i * (cond_not_i - mean) ** 2).sum() / var)
    return mean, var, np.array(s1), np.array(st)


def test_ishigami_indices_within_002_with_300_evaluations():
    res = pce(ishigami, ISHIGAMI.problem, n_evals=300, max_order=10, seed=1, executor="serial",
              progress=False, n_bootstrap=0)  # CIs are checked below on a smaller fit
    assert res.n_evals <= 300
    np.testing.assert_allclose(res.S1, ISHIGAMI.S1, atol=0.02)
    np.testing.assert_allclose(res.ST, ISHIGAMI.ST, atol=0.02)
    assert res.mean == pytest.approx(ISHIGAMI.mean, abs=0.05)
    assert res.variance == pytest.approx(ISHIGAMI.variance, rel=0.02)
    assert res.q2 > 0.98 and res.loo == pytest.approx(1 - res.q2)


def test_bootstrap_cis_cover_the_analytic_indices():
    res = pce(ishigami, ISHIGAMI.problem, n_evals=200, max_order=8, seed=5, executor="serial",
              progress=False, n_bootstrap=50)
    assert np.all(res.S1_ci > 0) and np.all(res.ST_ci > 0)
    assert np.all(np.abs(res.S1 - ISHIGAMI.S1) <= res.S1_ci)
    assert np.all(np.abs(res.ST - ISHIGAMI.ST) <= res.ST_ci)


def test_polynomial_model_is_reproduced_exactly():
    problem = polynomial_problem()
    res = pce(polynomial, problem, n_evals=60, max_order=6, seed=2, executor="serial",
              progress=False, n_bootstrap=10)
    assert res.order == 3
    assert res.loo < 1e-20
    x = random_design(problem, 50, seed=3).values
    np.testing.assert_allclose(res.predict(x), [polynomial(*r) for r in x], rtol=1e-12, atol=1e-12)
    mean, var, s1, st = _exact_polynomial_indices()
    assert res.mean == pytest.approx(mean, rel=1e-12)
    assert res.variance == pytest.approx(var, rel=1e-10)
    np.testing.assert_allclose(res.S1, s1, atol=1e-12)
    np.testing.assert_allclose(res.ST, st, atol=1e-12)
    np.testing.assert_allclose(res.S1_ci, 0, atol=1e-10)  # exact fit: no bootstrap spread


def test_lognormal_germ_makes_log_model_linear():
    problem = Problem(
        inputs=[Input("k", lognormal(2.0, 0.8)), Input("x", truncnormal(0, 1, -1, 3))]
    )
    res = pce(log_model, problem, n_evals=80, max_order=4, seed=4, executor="serial",
              progress=False, n_bootstrap=0)
    assert np.all(np.isnan(res.S1_ci))
    # log(k) is affine in the normal germ of k: reproduced to round-off
    k = np.array([0.5, 2.0, 6.0])
    pred = res.predict({"k": k, "x": 0.0})
    assert res.loo < 1e-3
    np.testing.assert_allclose(pred, np.log(k), atol=0.05)


def test_closed_form_loo_equals_brute_force():
    problem = ISHIGAMI.problem
    design = random_design(problem, 80, seed=6)
    ev = evaluate(ishigami, design, executor="serial", progress=False)
    res = fit_pce(problem, ev, max_order=4, n_bootstrap=0)
    idx = _multi_indices(3, res.order, 1.0)
    psi = _basis(_univariate(problem, res.order), idx, problem.to_germ(ev.inputs))
    y = ev.outputs
    errs = []
    for i in range(y.size):
        keep = np.arange(y.size) != i
        c = np.linalg.lstsq(psi[keep], y[keep], rcond=None)[0]
        errs.append(y[i] - psi[i] @ c)
    assert res.loo == pytest.approx(np.mean(np.square(errs)) / np.var(y), rel=1e-8)
    assert res.loo_rmse == pytest.approx(np.sqrt(np.mean(np.square(errs))), rel=1e-8)
    assert min(res.order_loo, key=res.order_loo.get) == res.order


def test_surrogate_api_and_serialisation():
    res = pce(polynomial, polynomial_problem(), n_evals=40, max_order=3, seed=1,
              executor="serial", progress=False, n_bootstrap=5)
    design = random_design(polynomial_problem(), 5, seed=9)
    by_array = res.predict(design.values)
    np.testing.assert_allclose(res.predict(design), by_array)
    np.testing.assert_allclose(
        res.predict({n: design.values[:, j] for j, n in enumerate(res.names)}), by_array
    )
    ev = evaluate(res, design, executor="serial", progress=False)  # surrogate as a model
    np.testing.assert_allclose(ev.outputs, by_array)
    d = res.to_dict()
    json.dumps(d)
    # the dict holds the full polynomial: rebuild and evaluate it
    z = polynomial_problem().to_germ(design.values)
    idx = np.array(d["multi_indices"])
    psi = _basis(_univariate(polynomial_problem(), int(idx.max())), idx, z)
    np.testing.assert_allclose(psi @ np.array(d["coefficients"]), by_array)
    assert list(res.to_frame().index) == ["x1", "x2", "x3"]
    with pytest.raises(ValueError, match="lack inputs"):
        res.predict({"x1": 0.0})


def test_failed_training_runs_are_dropped_and_counted():
    res = pce(fragile, ISHIGAMI.problem, n_evals=120, max_order=5, seed=3, executor="serial",
              progress=False, n_bootstrap=0)
    assert res.n_evals == 120 and 0 < res.n_failed < 120


def test_reproducible_with_seed():
    a = pce(ishigami, ISHIGAMI.problem, 100, max_order=5, seed=11, executor="serial",
            progress=False, n_bootstrap=10)
    b = pce(ishigami, ISHIGAMI.problem, 100, max_order=5, seed=11, executor="serial",
            progress=False, n_bootstrap=10)
    assert a.to_dict() == b.to_dict()


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [({"max_order": 0}, "max_order"), ({"cross_truncation": 1.5}, "cross_truncation"),
     ({"n_bootstrap": -1}, "n_bootstrap"), ({"oversampling": 0.5}, "oversampling"),
     ({"conf_level": 2.0}, "conf_level")],
)
def test_fit_pce_validation(kwargs, field):
    x = np.zeros((10, 3))
    with pytest.raises(ValueError, match=field):
        fit_pce(ISHIGAMI.problem, x, np.zeros(10), **kwargs)


def test_hyperbolic_truncation_reduces_terms():
    full = _multi_indices(4, 5, 1.0).shape[0]
    hyper = _multi_indices(4, 5, 0.5).shape[0]
    assert hyper < full
    assert full == len(list(itertools.combinations(range(5 + 4), 4)))  # C(9, 4)


def test_product_basis_equals_chaospy_expansion():
    """The design matrix spans exactly chaospy's orthonormal expansion of the germ."""
    import chaospy
    from foldq.uq.pce import germ_distribution

    problem = polynomial_problem()  # uniform, normal, uniform germs
    z = problem.germ_ppf(random_design(problem, 40, seed=0).unit)
    ours = _basis(_univariate(problem, 3), _multi_indices(3, 3, 1.0), z)
    expansion = chaospy.generate_expansion(3, germ_distribution(problem), normed=True)
    theirs = np.asarray(expansion(*z.T)).T
    assert ours.shape == theirs.shape
    # same functions (possibly in another order): match columns one to one
    for col in theirs.T:
        assert np.min(np.max(np.abs(ours - col[:, None]), axis=0)) < 1e-10
