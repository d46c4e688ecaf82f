"""Monte Carlo estimators: CI coverage over repeated seeds, failures, analysis-only path."""

import json

import numpy as np
import pytest
from foldq.uq import MemoryStore, evaluate, monte_carlo, random_design, summarize
from foldq.uq.benchmarks import LINEAR_MEAN, LINEAR_SD, linear, linear_problem
from scipy import stats

N_SEEDS = 200


def _binomial_band(n, p, sds=3.5):
    """Accepted number of successes: mean +/- `sds` binomial standard deviations."""
    m, s = n * p, np.sqrt(n * p * (1 - p))
    return m - sds * s, min(n, m + sds * s)


def test_ci_coverage_over_repeated_seeds():
    problem = linear_problem()
    hits = {"mean": 0, "sd": 0, "median": 0}
    for seed in range(N_SEEDS):
        r = monte_carlo(linear, problem, 100, seed=seed, executor="serial", progress=False)
        lo, hi = r.mean_ci[0]
        hits["mean"] += lo <= LINEAR_MEAN <= hi
        lo, hi = r.sd_ci[0]
        hits["sd"] += lo <= LINEAR_SD <= hi
        lo, hi = r.quantile_ci[0, 1]
        hits["median"] += lo <= LINEAR_MEAN <= hi  # symmetric output: median = mean
    low, high = _binomial_band(N_SEEDS, 0.95)
    assert low <= hits["mean"] <= high, hits
    assert low <= hits["sd"] <= high, hits
    assert hits["median"] >= low, hits  # order-statistic CI is conservative (>= 95 %)


def test_quantile_standard_errors_match_spread_over_seeds():
    """The reported quantile se is close to the sd of the estimate over repeated seeds."""
    problem = linear_problem()
    q95, se = [], []
    for seed in range(60):
        r = monte_carlo(linear, problem, 400, seed=seed, executor="serial", progress=False)
        q95.append(r.quantiles[0, 2])
        se.append(r.quantile_se[0, 2])
    assert np.std(q95, ddof=1) == pytest.approx(np.mean(se), rel=0.35)


def test_statistics_match_numpy_and_reproducible():
    problem = linear_problem()
    r = monte_carlo(linear, problem, 500, seed=4, executor="serial", progress=False)
    ev = evaluate(linear, random_design(problem, 500, seed=4), executor="serial", progress=False)
    y = ev.outputs
    assert r.mean[0] == pytest.approx(y.mean())
    assert r.sd[0] == pytest.approx(y.std(ddof=1))
    assert r.mean_se[0] == pytest.approx(y.std(ddof=1) / np.sqrt(500))
    np.testing.assert_allclose(r.quantiles[0], np.quantile(y, [0.05, 0.5, 0.95]))
    r2 = monte_carlo(linear, problem, 500, seed=4, executor="serial", store=MemoryStore(),
                     progress=False)
    assert r2.to_dict() == r.to_dict()
    assert r.n == 500 and r.n_failed == 0
    json.dumps(r.to_dict())
    assert set(r.to_frame().columns) >= {"mean", "sd", "q5", "q50", "q95", "q95_se"}


def test_failures_are_dropped_and_reported_never_imputed():
    y = np.array([1.0, 2.0, np.nan, 4.0, 100.0])
    failed = np.array([False, False, True, False, False])
    r = summarize(y, failed=failed)
    assert (r.n, r.n_failed, r.n_used) == (5, 1, 4)
    assert r.failure_policy == "dropped"
    assert r.mean[0] == pytest.approx(np.mean([1.0, 2.0, 4.0, 100.0]))
    # a row flagged failed is dropped even if it carries a number
    r2 = summarize(np.array([1.0, 2.0, 3.0, 50.0]), failed=np.array([0, 0, 0, 1], bool))
    assert r2.mean[0] == pytest.approx(2.0) and r2.n_failed == 1


def test_multi_output_summary():
    rng = np.random.default_rng(0)
    y = np.column_stack([rng.normal(0, 1, 300), rng.normal(5, 2, 300)])
    r = summarize(y, quantiles=(0.1, 0.9))
    assert r.output_names == ("output_0", "output_1")
    assert r.quantiles.shape == (2, 2) and r.quantile_ci.shape == (2, 2, 2)
    assert r.mean[1] == pytest.approx(5, abs=0.4)


def test_order_statistic_interval_has_nominal_coverage_exactly():
    """For n=50 and p=0.5 the rank interval's binomial coverage is >= 95 %."""
    n, p = 50, 0.5
    lo = int(stats.binom.ppf(0.025, n, p))
    hi = int(stats.binom.ppf(0.975, n, p)) + 1
    assert stats.binom.cdf(hi - 1, n, p) - stats.binom.cdf(lo - 1, n, p) >= 0.95


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [({"quantiles": (0.0, 0.5)}, "quantiles"), ({"confidence": 1.5}, "confidence"),
     ({"design": "grid"}, "design")],
)
def test_monte_carlo_validation(kwargs, field):
    with pytest.raises(ValueError, match=field):
        monte_carlo(linear, linear_problem(), 10, seed=0, executor="serial", **kwargs)


def fragile_linear(x1, x2):
    if x1 > 2.0:
        raise ValueError("outside the model's range")
    return linear(x1, x2)


def test_monte_carlo_counts_stored_failures():
    store = MemoryStore()
    r = monte_carlo(fragile_linear, linear_problem(), 300, seed=8, executor="serial",
                    store=store, progress=False, model_id="fragile@1")
    n_ok, n_bad = store.stats().per_model["fragile@1"]
    assert r.n_failed == n_bad > 0 and r.n_used == n_ok
    failures = [rec for rec in store.records() if not rec.ok]
    assert {rec.error_type for rec in failures} == {"ValueError"}
    again = monte_carlo(fragile_linear, linear_problem(), 300, seed=8, executor="serial",
                        store=store, progress=False, model_id="fragile@1")
    assert again.to_dict() == r.to_dict()
