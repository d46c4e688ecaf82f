"""Polynomial chaos: Ishigami indices, exact reproduction of polynomials, LOO, surrogate API.

Regression tests (a)-(d) of issue 11 are marked in their docstrings.
"""

import itertools
import json
import warnings

import chaospy
import numpy as np
import pytest
from foldq.uq import (
    Input,
    Problem,
    evaluate,
    fit_pce,
    lognormal,
    make_design,
    pce,
    random_design,
    truncnormal,
)
from foldq.uq.benchmarks import (
    ISHIGAMI,
    ishigami,
    ishigami_array,
    polynomial,
    polynomial_problem,
    sobol_g,
    sobol_g_array,
    sobol_g_benchmark,
)
from foldq.uq.pce import LOO_WARN
from foldq.uq.pce_basis import design_matrix, germ_kinds, germ_tables, multi_indices
from foldq.uq.pce_fit import Fit, bootstrap

G8_A = (0.0, 1.0, 4.5, 9.0, 99.0, 99.0, 99.0, 99.0)


def _univariate(problem, max_degree):
    """chaospy's orthonormal polynomials per input (the reference for our recurrences)."""
    out = []
    for inp in problem.inputs:
        dist = chaospy.Normal(0.0, 1.0) if inp.dist.germ == "normal" else chaospy.Uniform(-1, 1)
        out.append(chaospy.generate_expansion(max_degree, dist, normed=True))
    return tuple(out)


def _basis(polys, idx, z):
    """Design matrix of the chaospy product basis, shape (n, P)."""
    n = z.shape[0]
    psi = np.ones((idx.shape[0], n))
    for i, poly in enumerate(polys):
        table = np.asarray(poly(z[:, i]), dtype=float).reshape(len(poly), n)
        psi *= table[idx[:, i]]
    return psi.T


_multi_indices = multi_indices


def _max_error(res, s1, st):
    return max(np.abs(res.S1 - s1).max(), np.abs(res.ST - st).max())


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


@pytest.mark.parametrize("method", ["sparse", "ols"])
def test_polynomial_model_is_reproduced_exactly(method):
    problem = polynomial_problem()
    res = pce(polynomial, problem, n_evals=60, max_order=6, seed=2, executor="serial",
              progress=False, n_bootstrap=10, method=method)
    if method == "ols":
        assert res.order == 3
    else:  # 1 + 2 x1 - x2**2 + x1 x3**2 / 2 has exactly 8 terms in the germ (x affine in z)
        assert res.n_terms == 8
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
    res = fit_pce(problem, ev, max_order=4, n_bootstrap=0, method="ols")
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
     ({"conf_level": 2.0}, "conf_level"), ({"method": "lars"}, "method"),
     ({"max_candidates": 1}, "max_candidates"), ({"max_fraction": 1.0}, "max_fraction"),
     ({"method": "ols", "cross_truncation": (0.5, 1.0)}, "cross_truncation")],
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


def test_recurrence_basis_equals_chaospy_to_high_degree():
    problem = polynomial_problem()
    z = problem.germ_ppf(random_design(problem, 30, seed=1).unit)
    idx = _multi_indices(3, 12, 0.5)
    ours = design_matrix(germ_kinds(problem), idx, z)
    ref = _basis(_univariate(problem, 12), idx, z)
    np.testing.assert_allclose(ours, ref, rtol=1e-7, atol=1e-7)


def test_a_order_search_covers_every_affordable_order():
    """(a) Ishigami n = 100 seed 1 used to stop at order 1 (LOO 0.89, error 0.67) after two
    non-improving orders although orders 4-5 fit the budget and score better."""
    res = pce(ishigami, ISHIGAMI.problem, 100, seed=1, executor="serial", progress=False,
              n_bootstrap=0, method="ols")
    # every order with 1.5 x terms <= 100 runs is tried: P = 4, 10, 20, 35, 56 for p = 1..5
    assert sorted(res.order_loo) == [1, 2, 3, 4, 5]
    assert res.order == min(res.order_loo, key=res.order_loo.get) >= 4
    assert res.loo < res.order_loo[1]
    sparse = pce(ishigami, ISHIGAMI.problem, 100, seed=1, executor="serial", progress=False,
                 n_bootstrap=0)
    assert len(sparse.order_loo) > 5  # the sparse search goes far beyond the OLS budget
    assert _max_error(sparse, ISHIGAMI.S1, ISHIGAMI.ST) < 0.05


@pytest.mark.parametrize("method", ["ols", "sparse"])
def test_b_no_rank_deficient_refits_on_a_representable_cubic(method):
    """(b) At n = 30 = 1.5 x 20 terms, 115 of 200 multiplicity-bootstrap refits of a cubic
    were rank deficient and the CI of an exact index was +/- 0.36."""
    res = pce(polynomial, polynomial_problem(), 30, max_order=3, seed=0, executor="serial",
              progress=False, n_bootstrap=200, method=method)
    assert res.n_rank_deficient == 0
    np.testing.assert_allclose(res.S1_ci, 0, atol=1e-8)
    np.testing.assert_allclose(res.ST_ci, 0, atol=1e-8)


def test_b_rank_deficient_refits_are_counted_not_hidden():
    """Fewer distinct points than terms: every refit is rank deficient, and counted; a fit on
    such a design is refused (every order rank deficient)."""
    problem = polynomial_problem()
    x = np.repeat(random_design(problem, 3, seed=0).values, 10, axis=0)  # 30 rows, 3 distinct
    y = np.array([polynomial(*r) for r in x])
    tables = germ_tables(germ_kinds(problem), problem.to_germ(x), 1)
    idx = _multi_indices(3, 1, 1.0)  # 4 terms > 3 distinct points
    fit = Fit(1, 1.0, idx, np.zeros(4), 0.0, 0.0, idx, {1: 0.0})
    s1, st, bad = bootstrap(fit, tables, y, 25, np.random.default_rng(0))
    assert bad == 25 and s1.size == 0
    with pytest.raises(ValueError, match="not enough"):
        fit_pce(problem, x, y, method="ols", max_order=3, n_bootstrap=20)


def test_c_large_loo_error_warns_and_flags():
    """(c) Sobol' G at n = 50 by OLS: LOO 1.48 and S1 of the dominant input 0 +/- 0.21, with
    no warning."""
    bench = sobol_g_benchmark()
    with pytest.warns(UserWarning, match="relative error .* > 0.1"):
        res = pce(sobol_g, bench.problem, 50, seed=0, executor="serial", progress=False,
                  n_bootstrap=20, method="ols")
    assert res.loo > LOO_WARN and res.loo_warning
    assert res.to_dict()["loo_warning"] is True
    # the sparse fit's corrected LOO error is optimistic here (~0.001 for a validation error
    # of ~0.25): the cross-validated error of the selection raises the flag
    with pytest.warns(UserWarning, match="cross-validation"):
        sparse = pce(sobol_g, bench.problem, 50, seed=1, executor="serial", progress=False,
                     n_bootstrap=20)
    assert sparse.loo < LOO_WARN < sparse.cv_error and sparse.loo_warning
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        good = pce(polynomial, polynomial_problem(), 40, seed=0, executor="serial",
                   progress=False, n_bootstrap=0)
    assert not good.loo_warning


def test_d_ci_coverage_on_ishigami_at_n50():
    """(d) Bootstrap CIs ignored truncation error: coverage 10/30 on Ishigami at n = 50."""
    hits = total = 0
    for seed in range(8):
        design = make_design(ISHIGAMI.problem, 50, seed=seed)
        y = ishigami_array(design.values)
        res = fit_pce(ISHIGAMI.problem, design.values, y, germ=ISHIGAMI.problem.germ_ppf(
            design.unit), n_bootstrap=50, seed=seed)
        hits += int((np.abs(res.S1 - ISHIGAMI.S1) <= res.S1_ci).sum())
        hits += int((np.abs(res.ST - ISHIGAMI.ST) <= res.ST_ci).sum())
        total += 6
    assert hits / total >= 0.9


@pytest.mark.parametrize(("case", "n"), [("ishigami", 50), ("sobol_g8", 100)])
def test_sparse_reaches_005_with_openturns_budget(case, n):
    """Runs OpenTURNS' sparse LARS PCE needs for max index error 0.05 (issue 11): Ishigami 50,
    Sobol' G (a = 0, 1, 4.5, 9, 99 x 4) 100. Median over 5 seeds."""
    if case == "ishigami":
        bench, f = ISHIGAMI, ishigami_array
    else:
        bench, f = sobol_g_benchmark(G8_A), lambda x: sobol_g_array(x, G8_A)
    errs = []
    for seed in range(5):
        design = make_design(bench.problem, n, seed=seed)
        res = fit_pce(bench.problem, design.values, f(design.values),
                      germ=bench.problem.germ_ppf(design.unit), n_bootstrap=0)
        errs.append(_max_error(res, bench.S1, bench.ST))
    assert np.median(errs) <= 0.05, errs


def test_sparse_recovers_a_product_with_every_interaction():
    """``prod_i (1 + x_i)``, 5 uniform inputs: interactions of every order (not tuned on).

    Exact indices: each factor has mean m = 3/2 and variance v = 1/12, so
    ``V = (m**2 + v)**5 - m**10``, ``S1 = v m**8 / V``, ``ST = v (m**2 + v)**4 / V``.
    """
    problem = Problem(inputs=[Input(f"x{i}", "uniform", low=0.0, high=1.0) for i in range(5)])
    m, v = 1.5, 1.0 / 12.0
    var = (m**2 + v) ** 5 - m**10
    s1, st = np.full(5, v * m**8 / var), np.full(5, v * (m**2 + v) ** 4 / var)
    errs = []
    for seed in range(5):
        design = make_design(problem, 50, seed=seed)
        y = np.prod(1.0 + design.values, axis=1)
        res = fit_pce(problem, design.values, y, germ=problem.germ_ppf(design.unit),
                      n_bootstrap=0)
        errs.append(_max_error(res, s1, st))
    assert np.median(errs) <= 0.05, errs
