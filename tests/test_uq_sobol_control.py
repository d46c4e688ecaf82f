"""Saltelli estimators with a control variate (``uq.sobol_control``).

Properties checked against the analytic Ishigami and Sobol' G indices (``uq.benchmarks``):
a zero control gives the plain estimators bit for bit; with a PCE of the model as control
the 95 % CIs still cover the exact indices at the nominal rate (also with a poor, linear
surrogate that misses the interactions) and are much narrower for a good surrogate; the
estimate is of the model, not of the surrogate.
"""

import numpy as np
import pytest
from foldq.uq import (
    SobolControl,
    analyze_sobol,
    evaluate,
    fit_pce,
    make_design,
    saltelli_design,
    sobol,
)
from foldq.uq.benchmarks import (
    ISHIGAMI,
    ishigami,
    ishigami_array,
    sobol_g_array,
    sobol_g_benchmark,
)

R = 16


def _saltelli_runs(bench, f, n_base, seed):
    des = saltelli_design(bench.problem, n_base, seed=seed, replicates=R)
    return des.values, f(des.values)


def _pce(bench, f, n, order, seed=3):
    des = make_design(bench.problem, n, design="sobol", seed=seed)
    ev = evaluate(lambda **p: float(f(np.array([[p[k] for k in bench.problem.names]]))[0]),
                  des, executor="serial", progress=False, model_id=f"pce-train-{n}-{order}")
    return fit_pce(bench.problem, ev, max_order=order, seed=seed)


def test_zero_control_is_the_plain_estimator():
    x, y = _saltelli_runs(ISHIGAMI, ishigami_array, 256, 5)
    zero = SobolControl(lambda a: np.zeros(len(a)), 0.0, np.zeros(3), np.zeros(3), "zero")
    plain = analyze_sobol(ISHIGAMI.problem, y, replicates=R)
    ctl = analyze_sobol(ISHIGAMI.problem, y, replicates=R, control=zero, inputs=x)
    np.testing.assert_allclose(ctl.S1, plain.S1, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(ctl.ST, plain.ST, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(ctl.S1_ci, plain.S1_ci, rtol=1e-10)
    assert ctl.control == "zero" and plain.control is None
    np.testing.assert_allclose(ctl.S1_ci_plain, plain.S1_ci, rtol=1e-12)
    assert ctl.max_halfwidth_plain == pytest.approx(plain.max_halfwidth, rel=1e-12)
    assert plain.max_halfwidth_plain is None


def _coverage(bench, f, control, seeds, n_base=256):
    hits = total = 0
    widths, plain = [], []
    for s in seeds:
        x, y = _saltelli_runs(bench, f, n_base, 100 + s)
        r = analyze_sobol(bench.problem, y, replicates=R, control=control, inputs=x)
        inside = np.concatenate([np.abs(r.S1 - bench.S1) <= r.S1_ci,
                                 np.abs(r.ST - bench.ST) <= r.ST_ci])
        hits += int(inside.sum())
        total += inside.size
        widths.append(r.max_halfwidth)
        plain.append(max(r.S1_ci_plain.max(), r.ST_ci_plain.max()))
    return hits / total, float(np.median(widths)), float(np.median(plain))


@pytest.mark.filterwarnings("ignore:fit_pce")  # the order-1 surrogate is poor on purpose
@pytest.mark.parametrize("order, min_narrowing", [(8, 5.0), (1, 0.0)])
def test_pce_control_keeps_nominal_coverage_on_ishigami(order, min_narrowing):
    """Order 8 (LOO ~3e-4): CIs >= 5x narrower than the plain ones on the same runs; order 1
    (a linear surrogate, blind to the x1-x3 interaction and to x2's sine): no narrowing
    promised, but the intervals stay honest. 40 seeds x 6 indices: a true 95 % coverage lands
    in [0.90, 0.99] with probability > 0.99."""
    pc = _pce(ISHIGAMI, ishigami_array, 200, order)
    cov, width, plain = _coverage(ISHIGAMI, ishigami_array, pc, range(40))
    assert 0.90 <= cov <= 0.99, cov
    assert plain / width >= min_narrowing, (plain, width)


@pytest.mark.filterwarnings("ignore:fit_pce")  # order 4 leaves ~15 % of the variance
def test_pce_control_on_sobol_g_covers_and_narrows():
    a = (0.0, 1.0, 4.5, 9.0, 99.0, 99.0)
    bench = sobol_g_benchmark(a)

    def f(x):
        return sobol_g_array(x, a)

    pc = _pce(bench, f, 300, 4)
    cov, width, plain = _coverage(bench, f, pc, range(40))
    assert 0.90 <= cov <= 0.99, cov
    assert width < plain


def test_bootstrap_cis_with_a_control_on_a_monte_carlo_design():
    """design "random": the controlled estimators with bootstrap CIs (blocks resampled)
    cover the exact indices (40 seeds x 6) and are narrower than SALib's plain bootstrap."""
    pc = _pce(ISHIGAMI, ishigami_array, 200, 8)
    hits = total = 0
    narrower = []
    for s in range(40):
        des = saltelli_design(ISHIGAMI.problem, 256, seed=200 + s, sampler="random")
        r = analyze_sobol(ISHIGAMI.problem, ishigami_array(des.values), control=pc,
                          inputs=des.values, seed=s)
        inside = np.concatenate([np.abs(r.S1 - ISHIGAMI.S1) <= r.S1_ci,
                                 np.abs(r.ST - ISHIGAMI.ST) <= r.ST_ci])
        hits += int(inside.sum())
        total += inside.size
        narrower.append(r.max_halfwidth < max(r.S1_ci_plain.max(), r.ST_ci_plain.max()))
    assert r.ci_method == "bootstrap"
    assert 0.90 <= hits / total <= 0.99, hits / total
    assert all(narrower)


def test_the_estimate_is_the_models_not_the_surrogates():
    """A surrogate of a *different* model (Ishigami with b = 0) as control: the corrected
    estimates still converge to the Ishigami indices, and the CIs exclude the surrogate's."""
    def other(x):
        return ishigami_array(x, b=0.0)

    pc = _pce(ISHIGAMI, other, 200, 8)
    x, y = _saltelli_runs(ISHIGAMI, ishigami_array, 4096, 7)
    r = analyze_sobol(ISHIGAMI.problem, y, replicates=R, control=pc, inputs=x)
    assert np.all(np.abs(r.ST - ISHIGAMI.ST) <= r.ST_ci)
    assert np.any(np.abs(r.ST - pc.ST) > r.ST_ci)


def test_sequential_driver_with_a_control_stops_earlier():
    pc = _pce(ISHIGAMI, ishigami_array, 200, 8)
    kw = dict(n_start=64, tol=0.05, seed=2, executor="serial", progress=False)
    plain = sobol(ishigami, ISHIGAMI.problem, model_id="ish-plain", **kw)
    ctl = sobol(ishigami, ISHIGAMI.problem, model_id="ish-ctl", control=pc, **kw)
    assert ctl.stopped_by == plain.stopped_by == "tolerance"
    assert ctl.n_evals < plain.n_evals
    assert "max_halfwidth_plain" in ctl.history[-1] and ctl.control.startswith("PCE order")
    assert np.all(np.abs(ctl.ST - ISHIGAMI.ST) <= ctl.ST_ci)


@pytest.mark.parametrize("bad, match", [
    (dict(control=SobolControl(lambda a: np.zeros(len(a)), 1.0, np.zeros(2), np.zeros(2))),
     "indices for 2 inputs"),
    (dict(control=object()), "SobolControl or have"),
    (dict(control=SobolControl(lambda a: np.zeros(len(a)), 1.0, np.zeros(3), np.zeros(3),
                               names=("x2", "x1", "x3"))), "not the problem's"),
    (dict(control=SobolControl(lambda a: np.zeros(len(a)), 0.0, np.zeros(3), np.zeros(3)),
          inputs=None), "needs the design's inputs"),
    (dict(control=SobolControl(lambda a: np.full(len(a), np.nan), 1.0, np.zeros(3),
                               np.zeros(3)), inputs="x"), "finite values"),
])
def test_control_validation(bad, match):
    x, y = _saltelli_runs(ISHIGAMI, ishigami_array, 32, 1)
    if bad.get("inputs") == "x":
        bad = {**bad, "inputs": x}
    with pytest.raises(ValueError, match=match):
        analyze_sobol(ISHIGAMI.problem, y, replicates=R, **bad)


@pytest.mark.parametrize("kw, field", [
    (dict(variance=-1.0), "variance"), (dict(variance=np.nan), "variance"),
    (dict(S1=np.zeros(3), ST=np.zeros(2)), "S1 and control.ST"),
    (dict(predict=3), "predict"),
])
def test_sobol_control_fields(kw, field):
    base = dict(predict=lambda a: a[:, 0], variance=1.0, S1=np.zeros(3), ST=np.zeros(3))
    with pytest.raises(ValueError, match=field):
        SobolControl(**{**base, **kw})


def test_default_replicates_keep_four_points_per_scramble():
    from foldq.uq.sobol import default_replicates

    ns = (4, 6, 8, 12, 16, 32, 48, 64, 96, 128, 256, 1024)
    assert [default_replicates(n) for n in ns] == [2, 3, 2, 3, 4, 8, 12, 16, 12, 16, 16, 16]
    for n in ns:  # every default is a valid first stage of the driver
        r = default_replicates(n)
        per = n // r
        assert n % r == 0 and per >= 2 and per & (per - 1) == 0


@pytest.mark.filterwarnings("ignore:fit_pce")
def test_an_evaluation_in_another_column_order_is_refused_with_a_control():
    from foldq.uq import Problem

    P = ISHIGAMI.problem
    rev = Problem(inputs=tuple(reversed(P.inputs)))
    des = saltelli_design(rev, 8, seed=1, replicates=2)
    ev = evaluate(ishigami, des, executor="serial", progress=False, model_id="ish-rev")
    pc = _pce(ISHIGAMI, ishigami_array, 100, 3)
    with pytest.raises(ValueError, match="not the problem's"):
        analyze_sobol(P, ev, replicates=2, control=pc)
