"""Saltelli/Sobol' indices: analytic values inside the CIs, sequential extension, stopping.

The CI checks run the Saltelli design on the vectorised Ishigami and Sobol' G functions
(``uq.benchmarks``, exact indices derived there) over many seeds: coverage of the 95 % CIs
and the ratio of the largest half-width to the largest actual error are the properties the
randomised-QMC intervals must have (issue 11).
"""

import json

import numpy as np
import pytest
from foldq.uq import (
    MemoryStore,
    analyze_sobol,
    evaluate,
    saltelli_design,
    sobol,
)
from foldq.uq.benchmarks import (
    ISHIGAMI,
    ishigami,
    ishigami_array,
    sobol_g,
    sobol_g_array,
    sobol_g_benchmark,
)
from foldq.uq.store import record_key
from SALib.analyze import sobol as salib_analyze

G8_A = (0.0, 1.0, 4.5, 9.0, 99.0, 99.0, 99.0, 99.0)
R = 16


class CountingModel:
    """Ishigami with a call counter (in-process, serial executor)."""

    model_id = "ishigami-counted@1"

    def __init__(self):
        self.calls = 0

    def __call__(self, **p):
        self.calls += 1
        return ishigami(**p)


def fragile(x1, x2, x3, a, b):
    if x1 > 2.5:
        raise RuntimeError("solver diverged")
    return ishigami(x1, x2, x3, a, b)


def _inside(res, s1, st):
    return np.abs(res.S1 - s1) <= res.S1_ci, np.abs(res.ST - st) <= res.ST_ci


def test_ishigami_analytic_indices_inside_ci():
    res = sobol(ishigami, ISHIGAMI.problem, n_start=2048, tol=1.0, seed=1, executor="serial",
                progress=False)
    in1, int_ = _inside(res, ISHIGAMI.S1, ISHIGAMI.ST)
    assert in1.all() and int_.all(), res.to_frame()
    assert res.max_halfwidth < 0.08  # N = 2048 base points
    np.testing.assert_allclose(ISHIGAMI.S1, [0.3139, 0.4424, 0.0], atol=1e-4)


def test_sobol_g_analytic_indices_inside_ci():
    bench = sobol_g_benchmark()
    res = sobol(sobol_g, bench.problem, n_start=1024, tol=1.0, seed=2, executor="serial",
                progress=False)
    in1, int_ = _inside(res, bench.S1, bench.ST)
    assert in1.all() and int_.all(), res.to_frame()
    # the ranking of the inputs is recovered
    assert list(np.argsort(-res.ST)[:4]) == [0, 1, 2, 3]


def _coverage_and_ratio(bench, f, n_base, seeds, replicates):
    hits = total = 0
    ratios = []
    for seed in seeds:
        design = saltelli_design(bench.problem, n_base, seed, replicates=replicates or 1)
        res = analyze_sobol(bench.problem, f(design.values), replicates=replicates)
        err = np.abs(np.concatenate([res.S1 - bench.S1, res.ST - bench.ST]))
        hw = np.concatenate([res.S1_ci, res.ST_ci])
        hits += int((err <= hw).sum())
        total += err.size
        ratios.append(hw.max() / err.max())
    return hits / total, float(np.median(ratios))


@pytest.mark.parametrize("n_base", [256, 1024])
@pytest.mark.parametrize("case", ["ishigami", "sobol_g8"])
def test_rqmc_ci_coverage_and_width_over_seeds(case, n_base):
    """Randomised QMC: 95 % CIs cover 0.90-0.99 of the exact indices over 40 seeds, and the
    largest half-width is at most 4x the largest actual error (median over seeds)."""
    if case == "ishigami":
        bench, f = ISHIGAMI, ishigami_array
    else:
        bench, f = sobol_g_benchmark(G8_A), lambda x: sobol_g_array(x, G8_A)
    cov, ratio = _coverage_and_ratio(bench, f, n_base, range(40), R)
    # 40 seeds x 6 or 16 indices: a true 95 % coverage lands in [0.90, 0.99] with prob > 0.99
    assert 0.90 <= cov <= 0.99, cov
    assert ratio <= 4.0, ratio


def test_single_scramble_bootstrap_is_what_the_replicates_fix():
    """The old path (one scramble, bootstrap) overstates the error many times over."""
    _, ratio = _coverage_and_ratio(ISHIGAMI, ishigami_array, 2048, range(5), None)
    assert ratio > 4.0


def test_bootstrap_is_kept_and_honest_for_monte_carlo_designs():
    hits = total = 0
    for seed in range(20):
        design = saltelli_design(ISHIGAMI.problem, 512, seed, sampler="random")
        res = analyze_sobol(ISHIGAMI.problem, ishigami_array(design.values), seed=seed)
        assert res.ci_method == "bootstrap"
        in1, int_ = _inside(res, ISHIGAMI.S1, ISHIGAMI.ST)
        hits += int(in1.sum() + int_.sum())
        total += 6
    assert 0.88 <= hits / total <= 1.0
    seq = sobol(ishigami, ISHIGAMI.problem, n_start=256, tol=1.0, seed=1, design="random",
                executor="serial", progress=False)
    assert seq.ci_method == "bootstrap" and seq.replicates == 1


def test_point_estimates_equal_salib():
    design = saltelli_design(ISHIGAMI.problem, 256, seed=3, replicates=R)
    y = ishigami_array(design.values)
    ours = analyze_sobol(ISHIGAMI.problem, y, replicates=R)
    ref = salib_analyze.analyze(ISHIGAMI.problem.to_salib(), y, calc_second_order=False,
                                num_resamples=10, seed=1)
    np.testing.assert_allclose(ours.S1, ref["S1"], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(ours.ST, ref["ST"], rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("case", ["ishigami", "sobol_g8"])
def test_sequential_driver_stops_on_tolerance_005(case):
    """``sobol(tol=0.05)`` stops on the tolerance (default budget) with the error below it."""
    if case == "ishigami":
        bench, f = ISHIGAMI, ishigami
    else:
        bench, f = sobol_g_benchmark(G8_A), sobol_g
    for seed in range(3):
        res = sobol(f, bench.problem, tol=0.05, seed=seed, executor="serial", progress=False)
        err = max(np.abs(res.S1 - bench.S1).max(), np.abs(res.ST - bench.ST).max())
        assert res.stopped_by == "tolerance", res.history
        assert res.max_halfwidth < 0.05 and err < 0.05


def test_sequential_extends_not_restarts_and_stops_by_budget():
    model, store = CountingModel(), MemoryStore()
    d = ISHIGAMI.problem.dimension
    res = sobol(model, ISHIGAMI.problem, n_start=64, tol=1e-6, max_evals=64 * (d + 2) * 4,
                seed=7, store=store, executor="serial", progress=False)
    assert res.stopped_by == "budget"
    assert [h["n_base"] for h in res.history] == [64, 128, 256]
    assert res.n_evals == 256 * (d + 2) == model.calls  # nothing computed twice
    assert store.stats().per_model == {model.model_id: (res.n_evals, 0)}
    # the stored points are exactly the one-shot design of the final size
    big = saltelli_design(ISHIGAMI.problem, 256, seed=7, replicates=R)
    keys = {record_key(model.model_id, p) for p in big.as_dicts()}
    assert keys == {r.key for r in store.records()}
    # continuing with a larger budget reuses every stored run
    res2 = sobol(model, ISHIGAMI.problem, n_start=64, tol=1e-6, max_evals=512 * (d + 2),
                 seed=7, store=store, executor="serial", progress=False)
    assert res2.n_evals == 512 * (d + 2)
    assert model.calls == res2.n_evals  # only the new half was computed
    assert res2.history[2]["max_halfwidth"] == res.history[2]["max_halfwidth"]
    assert res2.max_halfwidth < res.max_halfwidth


def test_stops_by_tolerance():
    res = sobol(ishigami, ISHIGAMI.problem, n_start=256, tol=0.3, max_evals=100_000, seed=3,
                executor="serial", progress=False)
    assert res.stopped_by == "tolerance"
    assert res.max_halfwidth < 0.3 and res.n_evals == 256 * 5 and len(res.history) == 1
    res = sobol(ishigami, ISHIGAMI.problem, n_start=256, tol=0.1, max_evals=100_000, seed=3,
                executor="serial", progress=False)
    assert res.stopped_by == "tolerance" and res.max_halfwidth < 0.1
    assert res.history[-2]["max_halfwidth"] >= 0.1
    json.dumps(res.to_dict())
    assert list(res.to_frame().columns) == ["S1", "S1_ci", "ST", "ST_ci"]


def test_analysis_only_path_matches_and_never_calls_model():
    design = saltelli_design(ISHIGAMI.problem, 256, seed=5, replicates=R)
    ev = evaluate(ishigami, design, executor="serial", progress=False)
    a = analyze_sobol(ISHIGAMI.problem, ev, replicates=R)
    b = analyze_sobol(ISHIGAMI.problem, ev.outputs, replicates=R)
    np.testing.assert_array_equal(a.S1, b.S1)
    np.testing.assert_array_equal(a.ST_ci, b.ST_ci)  # same seed, same bootstrap
    full = sobol(ishigami, ISHIGAMI.problem, n_start=256, tol=1.0, seed=5, executor="serial",
                 progress=False)
    np.testing.assert_array_equal(full.S1, a.S1)
    np.testing.assert_array_equal(full.ST, a.ST)
    np.testing.assert_array_equal(full.ST_ci, a.ST_ci)
    assert a.stopped_by is None and a.ci_method == "replicates" and a.replicates == R
    with pytest.raises(ValueError, match="N \\* \\(d \\+ 2\\)"):
        analyze_sobol(ISHIGAMI.problem, ev.outputs[:-1])


def test_failures_drop_whole_blocks_or_raise():
    design = saltelli_design(ISHIGAMI.problem, 256, seed=8)
    ev = evaluate(fragile, design, executor="serial", progress=False)
    assert ev.n_failed > 0
    res = analyze_sobol(ISHIGAMI.problem, ev, seed=0)
    bad_blocks = ev.failed.reshape(256, 5).any(axis=1)
    assert res.n_failed == ev.n_failed
    assert res.n_blocks_dropped == bad_blocks.sum()
    assert res.n_base == 256 - bad_blocks.sum()
    assert np.all(np.isfinite(res.S1)) and np.all(np.isfinite(res.ST))
    with pytest.raises(ValueError, match=f"{ev.n_failed} of 1280 evaluations failed"):
        analyze_sobol(ISHIGAMI.problem, ev, on_failure="raise")
    design = saltelli_design(ISHIGAMI.problem, 256, seed=8, replicates=R)
    ev = evaluate(fragile, design, executor="serial", progress=False)
    rep = analyze_sobol(ISHIGAMI.problem, ev, replicates=R)
    assert np.all(np.isfinite(rep.S1_ci)) and rep.n_base == 256 - rep.n_blocks_dropped
    seq = sobol(fragile, ISHIGAMI.problem, n_start=256, tol=1.0, seed=8, executor="serial",
                progress=False)
    assert seq.n_failed == ev.n_failed and seq.n_blocks_dropped == rep.n_blocks_dropped


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [({"n_start": 100}, "n_start"), ({"tol": 0.0}, "tol"), ({"max_evals": 10}, "max_evals"),
     ({"on_failure": "ignore"}, "on_failure"), ({"replicates": 1}, "replicates"),
     ({"design": "lhs"}, "design"), ({"n_start": 256, "replicates": 3}, "n_start")],
)
def test_sobol_validation(kwargs, field):
    with pytest.raises(ValueError, match=field):
        sobol(ishigami, ISHIGAMI.problem, seed=0, executor="serial", **kwargs)


def test_same_seed_same_indices_serial_parallel_and_store():
    kw = {"n_start": 64, "tol": 1e-6, "max_evals": 64 * 5 * 2, "seed": 4, "progress": False}
    serial = sobol(ishigami, ISHIGAMI.problem, executor="serial", **kw)
    parallel = sobol(ishigami, ISHIGAMI.problem, executor="process", chunksize=40, **kw)
    stored = sobol(ishigami, ISHIGAMI.problem, executor="serial", store=MemoryStore(), **kw)
    assert serial.to_dict() == parallel.to_dict() == stored.to_dict()


def test_replicate_with_too_few_blocks_is_skipped_not_fatal():
    design = saltelli_design(ISHIGAMI.problem, 8, seed=2, replicates=4)  # 2 blocks each
    y = ishigami_array(design.values)
    y[0] = np.nan  # replicate 0 keeps 1 complete block
    res = analyze_sobol(ISHIGAMI.problem, y, replicates=4)
    assert res.n_blocks_dropped == 1 and np.all(np.isfinite(res.S1_ci))
    y[5 * 4] = np.nan  # block 4: replicate 0 has no block left ...
    y[5 * 1] = y[5 * 2] = np.nan  # ... and replicates 1, 2 keep one each: 1 usable replicate
    res = analyze_sobol(ISHIGAMI.problem, y, replicates=4)
    assert np.all(np.isinf(res.S1_ci)) and np.all(np.isinf(res.ST_ci))
