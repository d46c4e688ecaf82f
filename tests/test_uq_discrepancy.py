"""Tests of the generic model-discrepancy engine (uq.discrepancy).

The reference problem is Timoshenko's bilayer curvature (an analytic toy standing in
for the FE fold model)::

    kappa = 6 eps (1 + m)^2 / (h (3 (1 + m)^2 + (1 + m n)(m^2 + 1 / (m n)))),
    m = h1 / h2, n = E1 / E2, h = h1 + h2, angle = kappa w (deg),

with h1 ~ U(0.55, 0.95) mm, h2 ~ U(0.35, 0.5) mm, E1/E2 = 0.011, eps = 0.9, w = 2 mm
(about 45 deg), noise sd 1.5 deg and 24 samples. A discrepancy is hidden in one
mechanism and the engine must find it, or report that it cannot.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from foldq.studies.measured import NON_COVARIATES, read_measurements
from foldq.uq.discrepancy import (
    Candidate,
    covariate_frame,
    diagnose,
    fit_candidate,
    residual_structure,
    stattests,
)
from scipy import stats

N0, EPS0, W0 = 0.011, 0.9, 2.0
NOISE = 1.5
N = 24


def angle(h1, h2, n=N0, eps=EPS0, w=W0):
    """Timoshenko bilayer fold angle (deg) of a hinge of width w (mm)."""
    m = h1 / h2
    h = h1 + h2
    kappa = 6 * eps * (1 + m) ** 2 / (h * (3 * (1 + m) ** 2 + (1 + m * n) * (m**2 + 1 / (m * n))))
    return np.degrees(kappa * w)


TRUE = {"width": 0.8, "modulus": 0.7, "h1bias": 0.08}


def make_data(seed, effect=None, n=N, noise=NOISE):
    """Synthetic measurements with an effect hidden in one mechanism."""
    rng = np.random.default_rng(seed)
    h1 = rng.uniform(0.55, 0.95, n)
    h2 = rng.uniform(0.35, 0.5, n)
    hum = rng.uniform(30, 70, n)
    truth = angle(h1, h2)
    if effect == "width":  # effective hinge width grows with gel thickness
        truth = angle(h1, h2, w=W0 * (1 + TRUE["width"] * (h1 - 0.75)))
    elif effect == "modulus":  # gel softer than assumed
        truth = angle(h1, h2, n=N0 * TRUE["modulus"])
    elif effect == "h1bias":  # gel thicker than measured
        truth = angle(h1 + TRUE["h1bias"], h2)
    elif effect == "humidity":  # outside the candidate library
        truth = truth + 0.15 * (hum - 50)
    elif effect is not None:
        raise ValueError(effect)
    y = truth + rng.normal(0, noise, n)
    cov = pd.DataFrame({"h_gel": h1, "h_pdms": h2, "humidity": hum})
    return y, cov


def baseline(cov):
    return angle(cov["h_gel"].to_numpy(), cov["h_pdms"].to_numpy())


def library(cov, *, delay=0.0):
    """Six candidate extensions of the toy model (optionally with a slow predict)."""
    h1 = cov["h_gel"].to_numpy()
    h2 = cov["h_pdms"].to_numpy()

    def slow(f):
        if not delay:
            return f

        def g(p):
            time.sleep(delay)
            return f(p)

        return g

    return [
        Candidate(
            "gel_modulus_scale", ("s_E",), (1.0,), ((0.2, 5.0),), (1.0,),
            slow(lambda p: angle(h1, h2, n=N0 * p[0])), "gel stiffer/softer than measured",
        ),
        Candidate(
            "strain_scale", ("s_eps",), (1.0,), ((0.5, 1.5),), (1.0,),
            slow(lambda p: angle(h1, h2, eps=EPS0 * p[0])), "swelling strain mis-estimated",
        ),
        Candidate(
            "width_slope", ("a_w",), (0.0,), ((-3.0, 3.0),), (0.0,),
            slow(lambda p: angle(h1, h2, w=W0 * (1 + p[0] * (h1 - 0.75)))),
            "hinge width grows with gel thickness",
        ),
        Candidate(
            "h1_bias", ("b_h1",), (0.0,), ((-0.2, 0.2),), (0.0,),
            slow(lambda p: angle(h1 + p[0], h2)), "gel thickness measured with a bias",
        ),
        Candidate(
            "modulus_thickness", ("beta",), (0.0,), ((-4.0, 4.0),), (0.0,),
            slow(lambda p: angle(h1, h2, n=N0 * (h1 / 0.75) ** p[0])),
            "gel modulus depends on thickness",
        ),
        Candidate(
            "modulus_and_strain", ("s_E", "s_eps"), (1.0, 1.0), ((0.2, 5.0), (0.5, 1.5)),
            (1.0, 1.0), slow(lambda p: angle(h1, h2, n=N0 * p[0], eps=EPS0 * p[1])),
            "both modulus and strain off",
        ),
    ]  # fmt: skip


def run(seed, effect=None, *, n_perm=1999, n_boot=500, **kw):
    y, cov = make_data(seed, effect)
    return diagnose(
        y, NOISE, baseline(cov), np.full(N, NOISE), cov, library(cov),
        rng=seed, n_perm=n_perm, n_boot=n_boot, **kw,
    )  # fmt: skip


def linear_candidate(x, b0, *, bounds=(-10.0, 10.0), null=0.0):
    return Candidate("linear", ("theta",), (null,), (bounds,), (null,), lambda p: b0 + p[0] * x)


# ------------------------------------------------------------------------------ _stats
def test_holm_matches_hand_computation():
    p = [0.01, 0.04, 0.03, 0.005, np.nan]
    # sorted 0.005, 0.01, 0.03, 0.04 -> 4*0.005, 3*0.01, 2*0.03, 1*0.04 with running max
    expected = [0.03, 0.06, 0.06, 0.02, np.nan]
    np.testing.assert_allclose(stattests.holm(p), expected)


def test_sign_flip_exact_enumeration():
    z = np.array([1.0, 2.0, 0.5, 3.0])
    stat, p, exact = stattests.sign_flip_test(z, n_perm=999)
    assert exact and stat == pytest.approx(1.625)
    # only the all-plus and all-minus patterns reach |mean| >= 1.625
    assert p == pytest.approx(2 / 16)


def test_permutation_corr_matches_spearman_distribution():
    rng = np.random.default_rng(3)
    x = rng.normal(size=40)
    z = 0.4 * x + rng.normal(size=40)
    stat, p = stattests.permutation_corr_test(z, x[:, None], n_perm=20000, rng=1)
    ref = stats.spearmanr(z, x)
    assert stat[0] == pytest.approx(ref.statistic, abs=1e-12)
    assert p[0] == pytest.approx(ref.pvalue, abs=0.01)


def test_chibar_weights():
    np.testing.assert_allclose(stattests.chibar_weights([False]), [0, 1])
    np.testing.assert_allclose(stattests.chibar_weights([True]), [0.5, 0.5])
    np.testing.assert_allclose(stattests.chibar_weights([True, False]), [0, 0.5, 0.5])
    w = stattests.chibar_weights([True, True], corr=0.5)
    np.testing.assert_allclose(w, [0.25 - 1 / 12, 0.5, 0.25 + 1 / 12])
    # orthant weight w2 = P(Z1 > 0, Z2 > 0) for correlation 0.5, by simulation
    z = np.random.default_rng(0).multivariate_normal([0, 0], [[1, 0.5], [0.5, 1]], 200000)
    assert np.mean((z > 0).all(axis=1)) == pytest.approx(w[2], abs=0.005)


def test_gaussian_m2ll_and_aicc_against_scipy():
    rng = np.random.default_rng(0)
    s = rng.uniform(0.5, 2, 10)
    r = rng.normal(0, s)
    ref = -2 * stats.norm.logpdf(r, scale=s).sum()
    got = stattests.gaussian_m2ll(float(np.sum((r / s) ** 2)), 10, float(np.sum(np.log(s**2))),
                               sigma_known=True)  # fmt: skip
    assert got == pytest.approx(ref)
    sig = math.sqrt(np.mean(r**2))
    ref_est = -2 * stats.norm.logpdf(r, scale=sig).sum()
    got_est = stattests.gaussian_m2ll(float(r @ r), 10, 0.0, sigma_known=False)
    assert got_est == pytest.approx(ref_est)
    assert stattests.aicc(10.0, 2, 10) == pytest.approx(10 + 4 + 12 / 7)
    assert stattests.aicc(10.0, 9, 10) == math.inf


# -------------------------------------------------------------------- read_measurements
GOOD = "sample,h_gel,h_pdms,angle_deg,angle_sd,humidity,notes\n" + "\n".join(
    f"S{i},{0.6 + 0.05 * i:.3f},0.40,{45 + i},1.0,{40 + i},ok" for i in range(1, 6)
)


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "m.csv"
    p.write_text(text)
    return p


def test_read_measurements_good_file(tmp_path):
    df = read_measurements(write(tmp_path, GOOD))
    assert list(df.columns) == ["sample", "h_gel", "h_pdms", "angle_deg", "angle_sd", "humidity"]
    assert df["sample"].tolist() == [f"S{i}" for i in range(1, 6)]
    assert df["h_gel"].dtype == float and df["h_gel"].iloc[0] == pytest.approx(0.65)
    assert list(covariate_frame(df, NON_COVARIATES).columns) == ["h_gel", "h_pdms", "humidity"]
    pd.testing.assert_frame_equal(read_measurements(pd.read_csv(write(tmp_path, GOOD))), df)


def _replace_cell(text, row, col, value):
    lines = text.splitlines()
    header = lines[0].split(",")
    cells = lines[row].split(",")
    cells[header.index(col)] = value
    lines[row] = ",".join(cells)
    return "\n".join(lines)


@pytest.mark.parametrize(
    ("row", "col", "value", "words"),
    [
        (3, "h_gel", "abc", ["data row 3", "S3", "'h_gel'", "non-numeric"]),
        (2, "h_pdms", "-0.4", ["data row 2", "S2", "'h_pdms'", "> 0"]),
        (4, "h_gel", "0", ["data row 4", "S4", "'h_gel'", "> 0"]),
        (5, "angle_deg", "", ["data row 5", "S5", "'angle_deg'", "missing"]),
        (1, "angle_sd", "0", ["data row 1", "S1", "'angle_sd'", "> 0"]),
        (2, "humidity", "nan", ["data row 2", "S2", "'humidity'", "missing"]),
        (3, "angle_deg", "inf", ["data row 3", "S3", "'angle_deg'", "non-finite"]),
        (4, "sample", "S2", ["data row 4", "'sample'", "duplicated", "S2", "data row 2"]),
    ],
)
def test_read_measurements_bad_cell_names_row_and_column(tmp_path, row, col, value, words):
    path = write(tmp_path, _replace_cell(GOOD, row, col, value))
    with pytest.raises(ValueError) as err:
        read_measurements(path)
    for w in words:
        assert w in str(err.value)


def test_read_measurements_bad_files(tmp_path):
    with pytest.raises(ValueError, match="empty"):
        read_measurements(write(tmp_path, ""))
    with pytest.raises(ValueError, match="no data rows"):
        read_measurements(write(tmp_path, "sample,h_gel,h_pdms,angle_deg\n"))
    with pytest.raises(ValueError, match=r"header row.*'angle_deg'"):
        read_measurements(write(tmp_path, "sample,h_gel,h_pdms\nS1,0.6,0.4\n"))
    with pytest.raises(ValueError, match=r"header row.*duplicated.*h_gel"):
        read_measurements(write(tmp_path, "sample,h_gel,h_gel,h_pdms,angle_deg\nS1,1,1,1,1\n"))
    # partial angles may be missing, other cells not
    text = "sample,h_gel,h_pdms,angle_deg,theta1_deg\nS1,0.6,0.4,48,15.2\nS2,0.7,0.4,50,\n"
    df = read_measurements(write(tmp_path, text))
    assert np.isnan(df["theta1_deg"].iloc[1])


# ------------------------------------------------------------------ residual_structure
def test_residual_structure_finds_planted_trend_only():
    y, cov = make_data(0, "humidity")
    r = y - baseline(cov)
    st = residual_structure(r, cov, NOISE, n_perm=4999, rng=0)
    assert st.significant_covariates == ("humidity",)
    assert not st.bias_significant
    t = st.test("humidity")
    assert t.slope == pytest.approx(0.15, abs=0.06)
    frame = st.to_frame()
    assert list(frame.index) == ["mean", "h_gel", "h_pdms", "humidity"]
    assert (frame["p_adjusted"] >= frame["p_value"] - 1e-15).all()
    # reproducible
    again = residual_structure(r, cov, NOISE, n_perm=4999, rng=0)
    assert again.to_dict() == st.to_dict()
    json.dumps(st.to_dict())


def test_residual_structure_bias_and_validation():
    rng = np.random.default_rng(1)
    st = residual_structure(rng.normal(1.0, 1.0, 12), None, n_perm=9999)
    assert st.exact_bias and st.bias_significant  # 2**12 patterns enumerated
    with pytest.raises(ValueError, match="'batch'"):
        residual_structure(np.ones(3), pd.DataFrame({"batch": ["a", "b", "c"]}))
    with pytest.raises(ValueError, match="rows"):
        residual_structure(np.ones(3), pd.DataFrame({"x": [1.0, 2.0]}))


# ------------------------------------------------------------------------ fit_candidate
@pytest.mark.parametrize("sigma", ["known", "estimated"])
def test_fit_candidate_linear_model_matches_closed_form(sigma):
    rng = np.random.default_rng(5)
    n = 15
    x = rng.uniform(-1, 1, n)
    b0 = rng.normal(50, 5, n)
    s = rng.uniform(1, 2, n)
    y = b0 + 0.7 * x + rng.normal(0, s)
    fit = fit_candidate(linear_candidate(x, b0), y, s, sigma=sigma, loo="gn")
    # weighted least squares through the origin on u = y - b0
    u, w = y - b0, 1 / s**2
    theta = np.sum(w * x * u) / np.sum(w * x * x)
    rss = np.sum(w * (u - theta * x) ** 2)
    rss0 = np.sum(w * u * u)
    var = 1 / np.sum(w * x * x)
    if sigma == "estimated":
        var *= rss / (n - 1)
        q = stats.t.ppf(0.975, n - 1)  # the F(1, n-1) profile interval is the t interval
        p_ref = stats.f.sf((rss0 - rss) / (rss / (n - 1)), 1, n - 1)
        m2ll = n * math.log(2 * math.pi * rss / n) + n + np.sum(np.log(s**2))
        k = 2
    else:
        q = stats.norm.ppf(0.975)
        p_ref = stats.chi2.sf(rss0 - rss, 1)
        m2ll = rss + np.sum(np.log(2 * math.pi * s**2))
        k = 1
    assert fit.estimate[0] == pytest.approx(theta, rel=1e-6)
    assert fit.se[0] == pytest.approx(math.sqrt(var), rel=1e-5)
    assert fit.ci[0] == pytest.approx((theta - q * math.sqrt(var), theta + q * math.sqrt(var)),
                                      rel=1e-4)  # fmt: skip
    assert fit.lr_p == pytest.approx(p_ref, rel=1e-5)
    assert fit.aicc == pytest.approx(m2ll + 2 * k + 2 * k * (k + 1) / (n - k - 1), rel=1e-8)
    # LOO of a linear model: e_i / (1 - h_ii)
    h = w * x * x / np.sum(w * x * x)
    loo_resid = (u - theta * x) / (1 - h)
    np.testing.assert_allclose(y - fit.loo_pred, loo_resid, atol=1e-6)
    assert fit.loo_rmse == pytest.approx(math.sqrt(np.mean(loo_resid**2)), rel=1e-6)
    json.dumps(fit.to_dict())
    assert list(fit.to_frame().columns)[:4] == ["estimate", "se", "ci_lo", "ci_hi"]


def test_fast_loo_matches_exact_refits():
    y, cov = make_data(2, "width")
    for cand in library(cov):
        fast = fit_candidate(cand, y, NOISE, loo="gn")
        exact = fit_candidate(cand, y, NOISE, loo="exact")
        np.testing.assert_allclose(fast.loo_pred, exact.loo_pred, atol=2e-3)
        assert fast.n_predict_calls < exact.n_predict_calls


def test_profile_ci_coverage_nonlinear():
    """95 % profile intervals of the true mechanism cover the truth (20 data sets)."""
    hits = 0
    for seed in range(20):
        y, cov = make_data(100 + seed, "width")
        cand = library(cov)[2]
        fit = fit_candidate(cand, y, NOISE, loo="none")
        lo, hi = fit.ci[0]
        hits += lo <= TRUE["width"] <= hi
    # P(hits <= 16 | p = 0.95) = 1.6 %
    assert hits >= 17


def test_boundary_null_uses_chibar_square():
    """One-sided candidate (null on the lower bound): LR p-values are calibrated."""
    n_rep = 300
    p = np.empty(n_rep)
    for rep in range(n_rep):
        y, cov = make_data(1000 + rep)
        h1, h2 = cov["h_gel"].to_numpy(), cov["h_pdms"].to_numpy()
        cand = Candidate(
            "h1_excess", ("b",), (0.0,), ((0.0, 0.2),), (0.0,),
            lambda q, h1=h1, h2=h2: angle(h1 + q[0], h2),
        )  # fmt: skip
        fit = fit_candidate(cand, y, NOISE, loo="none")
        assert "chi-bar" in fit.lr_test
        p[rep] = fit.lr_p
    # about half of the estimates sit on the bound (p = 1)
    assert 0.35 < np.mean(p == 1.0) < 0.65
    # size of the 0.10 test within a binomial 99.9 % band
    rate = np.mean(p < 0.10)
    assert stats.binom.cdf(round(rate * n_rep), n_rep, 0.10) > 5e-4
    assert stats.binom.sf(round(rate * n_rep) - 1, n_rep, 0.10) > 5e-4


def test_candidate_validation():
    with pytest.raises(ValueError, match="null"):
        Candidate("c", ("a",), (0.0,), ((0.0, 1.0),), (2.0,), lambda p: p)
    with pytest.raises(ValueError, match="x0 has 2"):
        Candidate("c", ("a",), (0.0, 1.0), ((0.0, 1.0),), (0.0,), lambda p: p)
    bad = Candidate("c", ("a",), (0.0,), ((0.0, 1.0),), (0.0,), lambda p: np.zeros(3))
    with pytest.raises(ValueError, match="shape"):
        fit_candidate(bad, np.zeros(5), 1.0)


# ---------------------------------------------------------------------------- diagnose
@pytest.mark.parametrize(
    ("effect", "name", "param"),
    [("width", "width_slope", "a_w"), ("modulus", "gel_modulus_scale", "s_E"),
     ("h1bias", "h1_bias", "b_h1")],
)  # fmt: skip
def test_diagnose_names_hidden_mechanism(effect, name, param):
    res = run(7, effect)
    assert res.cause is not None
    assert res.cause == name or name in res.indistinguishable
    fit = res.fit(name)
    lo, hi = fit.ci_dict[param]
    assert lo <= TRUE[effect] <= hi
    assert res.structure.any_significant
    assert res.unexplained == () and not res.unexplained_bias
    g = res.gain.metric("loo_rmse")
    assert g.difference < 0 and g.difference_ci[1] < 0
    assert res.gain.metric("coverage").extended >= 0.75
    d = res.to_dict()
    assert d["cause"] == res.cause
    assert d["candidates"][0]["name"] == res.cause


def test_diagnose_false_alarm_rate():
    """No effect: a cause is named in at most 4 of 20 data sets (2 alpha with margin)."""
    named = [run(200 + seed).cause for seed in range(20)]
    n_alarm = sum(c is not None for c in named)
    # P(X >= 5 | n = 20, p = 0.05) = 1.6 %; the nominal rate is alpha = 0.05
    assert n_alarm <= 4, named


def test_diagnose_no_effect_summary():
    res = run(201)
    assert res.cause is None and res.indistinguishable == ()
    if not res.structure.any_significant:
        assert "No discrepancy beyond noise" in res.summary
        assert res.unexplained == ()


def test_diagnose_effect_outside_library_is_unexplained():
    wrong_confident = 0
    for seed in range(5):
        res = run(300 + seed, "humidity")
        assert "humidity" in res.unexplained, res.summary
        if res.cause is not None:
            # a partial cause may be named, but it must leave humidity unexplained
            assert "humidity" in res.cause_structure.significant_covariates
            wrong_confident += res.p_adjusted[0] < 1e-3
    assert wrong_confident <= 1


def test_diagnose_auto_sigma_switches_when_sd_too_small():
    y, cov = make_data(11, "width", noise=4.0)
    res = diagnose(y, 1.0, baseline(cov), np.full(N, 4.0), cov, library(cov), rng=0,
                   n_perm=999, n_boot=200)  # fmt: skip
    assert res.sigma_mode == "estimated" and res.sigma_switched
    assert all(not f.sigma_known for f in res.candidates)
    # with the scale estimated, the F-based intervals are those of noise 4, not 1
    assert res.fit("width_slope").scale == pytest.approx(4.0, rel=0.4)


def test_diagnose_result_dict_and_determinism():
    a = run(7, "width")
    b = run(7, "width")
    da, db = a.to_dict(), b.to_dict()
    assert json.loads(json.dumps(da)) == da
    assert da == db
    for key in ("n_samples", "baseline", "structure", "candidates", "cause",
                "indistinguishable", "unexplained", "gain"):  # fmt: skip
        assert key in da
    c0 = da["candidates"][0]
    for key in ("name", "params", "ci", "loo_rmse", "aicc", "p_value"):
        assert key in c0
    assert isinstance(c0["params"], dict) and isinstance(c0["ci"][next(iter(c0["ci"]))], list)
    aiccs = [c["aicc"] for c in da["candidates"]]
    assert aiccs == sorted(aiccs)
    assert da["n_samples"] == N
    frame = a.to_frame()
    assert list(frame.index) == [c["name"] for c in da["candidates"]]
    assert set(a.gain.to_frame().index) == {"loo_rmse", "mean_abs_pct", "coverage"}


def test_diagnose_speed_with_slow_predict():
    """Six candidates, 24 samples, predict costing ~1 ms: few calls, a few seconds."""
    y, cov = make_data(7, "width")
    cands = library(cov, delay=1e-3)
    t0 = time.perf_counter()
    res = diagnose(y, NOISE, baseline(cov), np.full(N, NOISE), cov, cands, rng=0,
                   n_perm=999, n_boot=200)  # fmt: skip
    elapsed = time.perf_counter() - t0
    calls = sum(f.n_predict_calls for f in res.candidates)
    assert calls < 1200, [(f.name, f.n_predict_calls) for f in res.candidates]
    assert elapsed < 15.0


def test_plots_return_figures():
    from foldq.uq.discrepancy import plots as dp
    from matplotlib.figure import Figure

    res = run(7, "width", n_perm=199, n_boot=100)
    for fn in (dp.plot_residuals, dp.plot_ranking, dp.plot_predicted_vs_observed):
        fig = fn(res)
        assert isinstance(fig, Figure)
        assert len(fig.axes) >= 2


def test_interval_on_search_bound_is_flagged_and_said():
    """Truth just inside the upper bound: the profile interval is clipped there, the fit,
    the ranking table, the evidence and the verdict prose all say so."""
    rng = np.random.default_rng(8)
    x = rng.uniform(-1, 1, N)
    b0 = rng.normal(50, 5, N)
    y = b0 + 0.495 * x + rng.normal(0, 0.05, N)
    cand = linear_candidate(x, b0, bounds=(-10.0, 0.5))
    res = diagnose(y, 0.05, b0, np.full(N, 0.05), {"x": x}, [cand], rng=1, n_perm=199,
                   n_boot=100)  # fmt: skip
    fit = res.fit("linear")
    assert res.cause == "linear"
    assert fit.ci_at_bound == ((False, True),) and fit.at_bound == (True,)
    assert fit.ci[0][1] == 0.5 and fit.bounds == ((-10.0, 0.5),)
    assert res.evidence.truncated == ("theta",)
    assert "truncated by the search range [-10, 0.5] (upper end on the bound)" in res.summary
    assert res.to_frame().loc["linear", "ci_at_bound"] == "theta (upper)"
    d = json.loads(json.dumps(res.to_dict()))
    assert d["candidates"][0]["at_bound"] == {"theta": True}
    assert d["evidence"]["truncated"] == ["theta"]
    # an interior interval is not flagged
    inner = fit_candidate(linear_candidate(x, b0), y, 0.05)
    assert inner.ci_at_bound == ((False, False),) and inner.at_bound == (False,)
    res2 = diagnose(y, 0.05, b0, np.full(N, 0.05), {"x": x}, [linear_candidate(x, b0)],
                    rng=1, n_perm=199, n_boot=100)  # fmt: skip
    assert "truncated" not in res2.summary and res2.evidence.truncated == ()


def test_diagnose_evidence_and_minimum_samples():
    res = run(7, "width", n_perm=199, n_boot=100)
    ev = res.evidence
    assert (ev.n_samples, ev.min_samples, ev.n_candidates) == (N, 4, 6)  # a 2-parameter one
    assert ev.power is None and ev.detectable == ()
    assert f"Evidence: {N} samples, 6 candidates" in res.summary
    y, cov = make_data(7)
    few = cov.iloc[:2]
    with pytest.raises(ValueError, match="2 sample.*at least 4"):  # a 2-parameter candidate
        diagnose(y[:2], NOISE, baseline(few), np.full(2, NOISE), few, library(few), rng=0)
    with pytest.raises(ValueError, match="2 sample.*at least 3"):  # one-parameter only
        diagnose(y[:2], NOISE, baseline(few), np.full(2, NOISE), few,
                 [library(few)[0]], rng=0)  # fmt: skip
