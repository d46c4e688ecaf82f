"""The discrepancy study finds effects hidden in synthetic FE campaigns (issue 5).

Every scenario uses the same 20-sample campaign (thicknesses spread like a printing
campaign), angles from the FE model with one effect switched on, and Gaussian angle noise of
1.5 deg. The FE surrogate grids (6 mechanisms x 20 samples x 9 points; 7 points leave a
0.5 deg spline error at c_E = 1.3, see results/discrepancy/bench.json) are solved once into
a module-scoped :class:`uq.SQLiteStore`; each scenario's truth costs 20 more solves, and
noise realisations cost none. The default suite keeps no-effect (6 seeds), two mechanisms
and the out-of-library case; the other four mechanisms are marked slow.

Effect sizes (realistic, and detectable at 1.5 deg noise; rms of FE(effect) - FE(baseline)
over the campaign, measured on this campaign):

============================  =======  ==========  ==========================================
mechanism                     size     rms signal  note
============================  =======  ==========  ==========================================
gel_modulus_scale  c_E        1.3      7.2 deg     +5 to +10 deg, larger for thin gels
swelling_scale     c_eps      0.9      2.9 deg     nearly a constant offset (-2.6 to -3.3)
hinge_spread       k          0.5      8.3 deg     -3 to +16 deg, grows with h_gel
gel_thickness_bias b          -0.1 mm  3.5 deg     b = +0.05..+0.1 mm gives < 1 deg (see below)
crosslink_gradient 1/delta    2 /mm    7.9 deg     -13 to +3 deg
pdms_swelling      eps_pdms   0.02     3.3 deg     nearly a constant offset
============================  =======  ==========  ==========================================

``gel_thickness_bias`` is nearly undetectable at a positive bias: the angle has a broad
maximum in h_gel inside the campaign, so b = +0.08 mm moves the angles by 0.7 deg rms
(+0.15 mm: 1.4 deg) and looks like a small mean offset. A negative bias (the gel is thinner
than measured) pushes the thin samples down the steep side: b = -0.08 mm gives 2.4 deg rms,
-0.1 mm 3.5 deg, -0.15 mm 6.4 deg; -0.1 mm is the smallest size giving about 4 deg rms.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from foldq import uq
from foldq.model.mechanisms import MECHANISMS
from foldq.studies import discrepancy as sd
from foldq.studies.discrepancy import DiscrepancyConfig, run, synthetic_campaign, synthetic_truth

N = 20
NOISE = 1.5
GRID = 9
FAST = {"n_perm": 999, "n_boot": 200}
EFFECTS = {
    "gel_modulus_scale": 1.3,
    "swelling_scale": 0.9,
    "hinge_spread": 0.5,
    "gel_thickness_bias": -0.1,
    "crosslink_gradient": 2.0,
    "pdms_swelling": 0.02,
}
NULL_SEEDS = (11, 12, 13, 14, 15, 16)
JSON_KEYS = ("n_samples", "baseline", "structure", "candidates", "cause",
             "indistinguishable", "unexplained", "gain")
CANDIDATE_KEYS = ("name", "params", "ci", "loo_rmse", "aicc", "p_value")


@pytest.fixture(scope="module")
def campaign():
    """One campaign geometry for every scenario."""
    return synthetic_campaign(N, rng=2024)


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    """Run store shared by the scenarios: the surrogate grids are solved once."""
    return uq.SQLiteStore(tmp_path_factory.mktemp("discrepancy") / "runs.sqlite")


def truth(campaign, store, mechanism=None):
    """Noise-free FE angles of the campaign (cached in the store)."""
    value = EFFECTS[mechanism] if mechanism else 0.0
    return synthetic_truth(campaign, mechanism, value, executor=None, store=store)


def study(campaign, store, angles, seed, n_check=0, **columns):
    df = campaign.assign(angle_deg=angles, **columns)
    return run(DiscrepancyConfig(data=df, grid_points=GRID, angle_sd=NOISE, seed=seed,
                                 store=store, n_check=n_check, executor=None, **FAST))


@pytest.fixture(scope="module")
def null_truth(campaign, store):
    """Baseline FE angles; the first study on them builds every surrogate grid."""
    y = truth(campaign, store)
    res = study(campaign, store, y + np.random.default_rng(NULL_SEEDS[0]).normal(0, NOISE, N),
                seed=NULL_SEEDS[0], n_check=2)
    return y, res


def test_baseline_is_the_null_truth(null_truth):
    """The synthetic truth without effect and the study's baseline are the same FE model."""
    y, res = null_truth
    np.testing.assert_allclose(res.diagnosis.baseline_pred, y, atol=1e-3)
    assert res.surrogate_check["max_abs_deg"] < 0.1


def test_no_effect_false_alarm_rate(campaign, store, null_truth):
    """No effect: a cause is named in at most 1 of 6 noise realisations."""
    y, first = null_truth
    causes = [first.diagnosis.cause]
    for seed in NULL_SEEDS[1:]:
        noisy = y + np.random.default_rng(seed).normal(0, NOISE, N)
        causes.append(study(campaign, store, noisy, seed=seed).diagnosis.cause)
    false = [c for c in causes if c is not None]
    assert len(false) <= 1, causes


def _check_found(res, mechanism):
    diag = res.diagnosis
    named = (diag.cause,) + diag.indistinguishable
    assert diag.cause is not None, diag.summary
    assert mechanism in named, diag.summary
    lo, hi = diag.fit(mechanism).ci[0]
    assert lo <= EFFECTS[mechanism] <= hi, (mechanism, diag.fit(mechanism).estimate, (lo, hi))


SLOW = {"swelling_scale", "pdms_swelling", "gel_thickness_bias", "crosslink_gradient"}


@pytest.mark.parametrize("mechanism", [
    pytest.param(m, marks=pytest.mark.slow) if m in SLOW else m for m in EFFECTS
])
def test_hidden_mechanism_is_found(campaign, store, null_truth, mechanism):
    """One effect on at a realistic size: it is named (or indistinguishable from the cause)
    and its 95 % profile interval covers the true value; the JSON carries the CLI keys."""
    y = truth(campaign, store, mechanism)
    noisy = y + np.random.default_rng(1).normal(0, NOISE, N)
    res = study(campaign, store, noisy, seed=1)
    _check_found(res, mechanism)
    # the spline surrogate reproduces the FE truth at the true value
    spl = res.candidate(mechanism).predict(np.array([EFFECTS[mechanism]]))
    assert np.max(np.abs(spl - y)) < 0.1
    d = json.loads(json.dumps(res.to_dict(), allow_nan=False))
    assert all(k in d for k in JSON_KEYS)
    assert all(k in d["candidates"][0] for k in CANDIDATE_KEYS)
    assert res.fe_solves["computed"]["grids"] == 0  # surrogates came from the store
    # the evidence behind the verdict: sample count and the detectable effects at 80 % power
    ev = d["evidence"]
    assert ev["n_samples"] == N and ev["min_samples"] == 3 and ev["power"] == 0.8
    lo, hi = ev["detectable"][mechanism]
    assert (lo is not None and EFFECTS[mechanism] <= lo) or (hi is not None
                                                            and EFFECTS[mechanism] >= hi)


def test_effect_outside_library_is_unexplained(campaign, store, null_truth):
    """A humidity trend (no mechanism has it) is reported against humidity, not blamed on a
    mechanism with confidence."""
    y, _ = null_truth
    rng = np.random.default_rng(7)
    humidity = np.round(rng.uniform(30.0, 70.0, N), 1)  # % RH at the angle measurement
    noisy = y + 0.2 * (humidity - humidity.mean()) + rng.normal(0, NOISE, N)
    res = study(campaign, store, noisy, seed=7, humidity=humidity)
    diag = res.diagnosis
    assert "humidity" in diag.structure.significant_covariates
    assert "humidity" in diag.unexplained, diag.summary
    assert diag.cause is None, diag.summary


# ----------------------------------------------------------------- robustness (no FE)
def _fake_baseline(**sample):
    a = 40.0 + 30.0 * (0.9 - sample["h_gel"])
    return np.array([a] + [a + s for _ in sd.MATERIAL_SD for s in (1.0, -1.0)])


def _fake_grid(name, values, **sample):
    """Linear in the parameter; some points fail (NaN), one mechanism fails everywhere."""
    m = MECHANISMS[name]
    v = np.asarray(values, dtype=float)
    a = 40.0 + 30.0 * (0.9 - sample["h_gel"]) + 5.0 * sample["h_gel"] * (v - m.null)
    if name == "pdms_swelling":
        if sample["h_gel"] > 0.8:
            raise RuntimeError("fake FE failure")
        a[:-2] = np.nan  # too few points left
    if name == "hinge_spread" and sample["h_gel"] < 0.6:
        a[-1] = np.nan  # upper end fails: fitted on a shorter range
    if name == "swelling_scale":
        a[1] = np.nan  # an interior failure is bridged by the spline
    return a


def test_failed_grid_points_are_recorded_and_candidates_dropped(monkeypatch):
    monkeypatch.setattr(sd, "baseline_sensitivity", _fake_baseline)
    monkeypatch.setattr(sd, "mechanism_grid", _fake_grid)
    camp = synthetic_campaign(8, rng=3)
    y = 40.0 + 30.0 * (0.9 - camp["h_gel"].to_numpy()) + 2.0 * camp["h_gel"].to_numpy()
    res = run(DiscrepancyConfig(data=camp.assign(angle_deg=y), grid_points=7, executor="serial",
                                n_check=0, seed=0, **FAST))
    g = res.grids
    assert "pdms_swelling" in res.dropped and "pdms_swelling" not in [
        c.name for c in res.diagnosis.candidates]
    assert g["hinge_spread"].dropped is None
    assert g["hinge_spread"].bounds[1] < MECHANISMS["hinge_spread"].bounds[1]
    assert g["swelling_scale"].bounds == MECHANISMS["swelling_scale"].bounds
    assert g["swelling_scale"].n_failed == 8
    assert res.grid_failures == sum(int(np.isnan(x.angles).sum()) for x in g.values())
    assert len(res.diagnosis.candidates) == 5
    d = json.loads(json.dumps(res.to_dict(), allow_nan=False))
    assert d["mechanisms"]["swelling_scale"]["n_failed"] == 8
    assert "no converged grid point" in d["dropped"]["pdms_swelling"]
    assert all(k in d for k in JSON_KEYS)


def test_build_candidate_reasons():
    vals = sd.grid_values("crosslink_gradient", 7)
    ok = np.arange(7.0)[None, :] + np.zeros((3, 1))
    cand, grid = sd.build_candidate("crosslink_gradient", vals, ok)
    assert cand is not None and grid.bounds == (0.0, 6.0)
    bad = ok.copy()
    bad[1, 0] = np.nan  # the null (a bound) failed
    cand, grid = sd.build_candidate("crosslink_gradient", vals, bad, ["a", "b", "c"])
    assert cand is None and "excludes the null" in grid.dropped
    bad = np.full((3, 7), np.nan)
    cand, grid = sd.build_candidate("crosslink_gradient", vals, bad)
    assert cand is None and "no converged" in grid.dropped


@pytest.mark.parametrize("kw", [{"mechanisms": ("nope",)}, {"mechanisms": ()},
                                {"grid_points": 3}, {"angle_sd": 0.0}, {"n_check": -1}])
def test_config_validation(kw):
    with pytest.raises(ValueError):
        DiscrepancyConfig(**kw)


# --------------------------------------------------------- input validation (no FE solve)
def _no_solve(*args, **kwargs):
    raise AssertionError("an FE solve started before the input was validated")


@pytest.fixture
def no_fe(monkeypatch):
    monkeypatch.setattr(sd, "baseline_sensitivity", _no_solve)
    monkeypatch.setattr(sd, "mechanism_grid", _no_solve)


def _frame(n=4, **change):
    camp = synthetic_campaign(n, rng=3)
    df = camp.assign(angle_deg=np.linspace(40.0, 60.0, n))
    for col, (row, value) in change.items():
        df.loc[row, col] = value
    return df


def _run(df, **kw):
    return run(DiscrepancyConfig(data=df, executor="serial", n_check=0, **FAST, **kw))


@pytest.mark.parametrize("n", [1, 2])
def test_too_few_samples_refused_before_any_solve(no_fe, n):
    with pytest.raises(ValueError, match=r"2 sample|1 sample") as err:
        _run(_frame(n))
    assert "at least 3" in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize("angle", [200.0, -30.0, 1e6, np.inf])
def test_unphysical_angle_refused_with_range(no_fe, angle):
    with pytest.raises(ValueError, match="angle_deg") as err:
        _run(_frame(angle_deg=(1, angle)))
    msg = str(err.value)
    assert "data row 2" in msg and "\n" not in msg
    if np.isfinite(angle):
        assert "[0, 180] deg" in msg


@pytest.mark.parametrize(("col", "value"), [("h_gel", 50.0), ("h_gel", 1e-300),
                                            ("h_pdms", 7.0)])
def test_thickness_outside_model_range_refused(no_fe, col, value):
    from foldq.model.params import MIN_LAYER

    with pytest.raises(ValueError, match=col) as err:
        _run(_frame(**{col: (2, value)}))
    msg = str(err.value)
    assert "data row 3" in msg and f"[{MIN_LAYER:g}, " in msg and "mm" in msg


@pytest.mark.parametrize(("text", "words"), [
    ("", "empty"),
    ("sample,h_gel,angle_deg\n1,0.6,50\n", "missing required column(s) ['h_pdms']"),
    ("sample,h_gel,h_pdms,angle_deg\n", "no data rows"),
    ("sample,h_gel,h_pdms,angle_deg\na,0.6,0.4,50\nb,0.7,x,50\nc,0.8,0.4,50\n",
     "data row 2 (line 3), sample 'b', column 'h_pdms': non-numeric value 'x'"),
    ("sample,h_gel,h_pdms,angle_deg\na,0.6,0.4,50\na,0.7,0.4,50\nc,0.8,0.4,50\n",
     "duplicated sample id 'a'"),
    ("sample,h_gel,h_pdms,angle_deg\na,0.6,0.4,NaN\nb,0.7,0.4,50\nc,0.8,0.4,50\n",
     "column 'angle_deg': missing value"),
    ("sample,h_gel,h_pdms,angle_deg,angle_sd\na,0.6,0.4,50,200\nb,0.7,0.4,50,1\n"
     "c,0.8,0.4,50,1\n", "column 'angle_sd': 200 deg is outside the physical range"),
])  # fmt: skip
def test_bad_csv_is_one_line_naming_column_and_row(no_fe, tmp_path, text, words):
    p = tmp_path / "m.csv"
    p.write_text(text)
    with pytest.raises(ValueError) as err:
        _run(p)
    assert words in str(err.value) and "\n" not in str(err.value)


def test_row_cap_and_cost_threshold(no_fe, monkeypatch):
    from foldq.studies import budget, measured

    with pytest.raises(ValueError, match="at most 10 samples"):
        measured.read_measurements(_frame(11), max_rows=10)
    big = _frame(1000)  # 63,000 FE solves: hours on one worker
    with pytest.raises(budget.BudgetError, match="allow_large") as err:
        _run(big)
    assert "FE solves" in str(err.value) and "\n" not in str(err.value)

    class Started(Exception):
        pass

    def started(*args, **kwargs):
        raise Started

    monkeypatch.setattr(sd.uq, "evaluate", started)
    with pytest.raises(Started):  # allow_large=True lets it start solving
        _run(big, allow_large=True)


def test_failed_baseline_solve_is_one_line_naming_the_sample(monkeypatch):
    from foldq import model

    def fake(**sample):
        if sample["h_gel"] > 0.8:
            raise model.FoldSolveError("Newton did not converge\nafter 40 iterations", 0.4)
        return _fake_baseline(**sample)

    monkeypatch.setattr(sd, "baseline_sensitivity", fake)
    monkeypatch.setattr(sd, "mechanism_grid", _no_solve)
    df = _frame(6)
    first = int(np.flatnonzero(df["h_gel"].to_numpy() > 0.8)[0])
    with pytest.raises(RuntimeError) as err:
        _run(df)
    msg = str(err.value)
    assert "\n" not in msg and f"sample {df['sample'][first]!r}" in msg
    assert "h_gel = " in msg and "Newton did not converge" in msg


def test_cli_diagnose_bad_input_exit_2_one_line(capsys, tmp_path, no_fe):
    from foldq.studies.cli import main

    p = tmp_path / "two.csv"
    p.write_text("sample,h_gel,h_pdms,angle_deg\n1,0.9,0.49,52\n2,0.78,0.47,48\n")
    rc = main(["diagnose", str(p), "--json", "--quiet", "--executor", "serial"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "MEASURED" in err[0] and "at least 3" in err[0]
