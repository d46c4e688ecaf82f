"""The paper reproduction study at smoke size, the path formulation and the 3D solver."""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
from foldq.model import DEFAULT_HINGE_WIDTH, FoldModel
from foldq.model.path import CoolingPath, PathModel
from foldq.studies import paper_solves
from foldq.studies.calibrate import CalibrationConfig
from foldq.studies.data import SAMPLES
from foldq.studies.paper import (
    CLOSEST_FALLBACK,
    PAPER,
    THETA_A,
    PaperConfig,
    PaperResult,
    Setting,
    reproduce,
    run,
    write,
)


def _counted_run(cfg: PaperConfig) -> tuple[PaperResult, list]:
    """``run(cfg)`` recording every ``(point, full)`` solved."""
    calls: list = []
    real = paper_solves.solve_point

    def counting(point, full=False):
        calls.append((point, full))
        return real(point, full)

    with pytest.MonkeyPatch.context() as mp, warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        mp.setattr(paper_solves, "solve_point", counting)
        return run(cfg), calls


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory) -> tuple[PaperResult, list, object]:
    store = tmp_path_factory.mktemp("paper-store") / "runs.sqlite"
    res, calls = _counted_run(replace(PaperConfig.smoke_size(), store=store))
    return res, calls, store


@pytest.fixture(scope="module")
def smoke(smoke_run) -> PaperResult:
    return smoke_run[0]


def test_each_point_solved_once(smoke_run):
    """Settings, calibrations and figures share points: none is solved twice in a run."""
    res, calls, _ = smoke_run
    plain = [p for p, full in calls if not full]
    assert len(plain) == len(set(plain)) > 30
    # the deformed-shape solves (full solutions) also give the tables their angles
    full = {p for p, f in calls if f}
    assert len(full) == 2 and not full & set(plain)
    assert res.provenance["solves"]["computed"] == len(set(plain) | full)
    assert res.provenance["timing_kind"] == "cold"


def test_shared_solves_equal_direct_solves(smoke):
    """A looked-up angle is the number a direct from-rest solve of that setting gives."""
    e = smoke.effects.set_index("setting")
    h = {"h_gel": SAMPLES[1][0], "h_pdms": SAMPLES[1][1]}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        closest = FoldModel(warm=None).angle(E_gel=33.0, **dict(CLOSEST_FALLBACK), **h)
        path = PathModel().angle(CoolingPath(E_gel_hot=418.0, n_steps=6), E_gel=33.0, **h)
    assert e.loc["closest: 2-parameter groove calibration", "s2_max"] == closest
    assert e.loc["path (45 C E covary 230/324/418)", "s2_max"] == path
    assert smoke.deformed["sample 2"].angle_deg == e.loc["defaults", "s2_avg"]


def test_warm_rerun_from_the_store_solves_nothing(smoke_run, tmp_path):
    res, _, store = smoke_run
    warm, calls = _counted_run(replace(PaperConfig.smoke_size(), store=store))
    assert warm.provenance["solves"]["computed"] == 0
    assert warm.provenance["timing_kind"] == "warm"
    assert all(full for _, full in calls) and len(calls) == 2  # the deformed shapes only
    # the same numbers, failures and (stored, cold) solve times
    pd.testing.assert_frame_equal(warm.effects, res.effects)
    pd.testing.assert_frame_equal(warm.failures, res.failures)
    assert warm.calibration_hinge.values == res.calibration_hinge.values
    # the warm summary keeps the cold run's timings beside its own
    write(res, tmp_path, figures=False)
    write(warm, tmp_path, figures=False)
    t = json.loads((tmp_path / "summary.json").read_text())["timings"]
    assert set(t) == {"cold", "warm"} and t["cold"]["solves"]["computed"] > 30
    assert t["warm"]["solves"]["computed"] == 0


def test_readings(smoke):
    got = dict(zip(smoke.readings["reading"], smoke.readings["swelling_strain"], strict=True))
    assert got["secant"] == pytest.approx(0.90, abs=0.005)
    assert got["integrated"] == pytest.approx(0.82, abs=0.005)
    assert got["table"] == pytest.approx(0.69, abs=0.005)
    fs = smoke.free_swelling
    assert fs.iloc[0][["secant", "integrated", "table"]].abs().max() < 1e-12  # 0 at 45 C
    assert fs.iloc[-1]["secant"] == pytest.approx(got["secant"])
    assert fs["measured_T"].sum() == 6


def test_summary_rows(smoke):
    rows = smoke.to_dict()["summary"]
    assert rows and all(set(r) == {"quantity", "paper", "foldq", "gap"} for r in rows)
    by = {r["quantity"]: r for r in rows}
    for q in ("theta_t", "sample2_theta_min", "sample2_theta_avg", "sample2_theta_max",
              "ratio_min[2]", "ratio_max[5]", "theta_a[5]"):
        r = by[q]
        assert r["gap"] == pytest.approx(r["foldq"] - r["paper"])
    assert abs(by["theta_t"]["gap"]) < 1.0  # the bar, met by construction
    assert by["theta_a[5]"]["paper"] == THETA_A[4] == 60.0
    assert smoke.provenance["model_version"]
    assert smoke.provenance["git_describe"]
    assert "config" in smoke.provenance


def test_ratios_consistent(smoke):
    t = smoke.table2
    np.testing.assert_allclose(t["ratio_min"], t["theta_min"] / t["theta_avg"])
    np.testing.assert_allclose(t["ratio_max"], t["theta_max"] / t["theta_avg"])
    s2 = t.set_index("sample").loc[2]
    assert s2["theta_exp"] == PAPER["sample2_exp"]
    assert s2["error_avg"] == pytest.approx(s2["theta_avg"] / 48.1 - 1.0)
    e = smoke.effects.set_index("setting").loc["defaults"]
    assert e["ratio_min[2]"] == pytest.approx(e["s2_min"] / e["s2_avg"])
    assert e["ratio_max[2]"] == pytest.approx(e["s2_max"] / e["s2_avg"])


def test_hinge_calibration_reproduces_default(smoke):
    cal = smoke.calibration_hinge
    assert cal.success
    assert cal.values["hinge_width"] == pytest.approx(DEFAULT_HINGE_WIDTH, abs=0.002)
    assert cal.theta_t == pytest.approx(52.0, abs=0.01)
    # only theta_t enters: the validation rows are not part of the calibration
    assert cal.config.names == ("hinge_width",)


def test_calibration_configs():
    c = CalibrationConfig()
    assert c.names == ("hinge_width", "swelling_strain")
    assert c.upper == (9.9, 1.2) and c.lower == (0.5, 0.1)
    assert dict(c.fixed)["variant"] == "groove"
    with pytest.raises(ValueError, match="start"):
        CalibrationConfig(start=(1.0,))


def test_failures_recorded_not_raised(smoke):
    f = smoke.failures
    assert set(f.columns) >= {"setting", "case", "reason", "load_fraction"}
    ov = smoke.effects.set_index("setting").loc["variant overlap"]
    assert ov["n_failed"] == (f["setting"] == "variant overlap").sum()
    if ov["n_failed"]:
        assert (f["load_fraction"] < 1.0).all() and f["reason"].str.len().min() > 0
    # a setting that cannot be solved at all still returns a row
    bad = reproduce(Setting("bad", (("hinge_width", 30.0),)), samples=(2,))
    assert math.isnan(bad.theta_t) and len(bad.failures) == 4


def test_bar(smoke):
    b = smoke.bar.set_index("row")
    assert {"paper", "defaults", "pass", "closest_setting", "closest_value", "reason"} <= set(
        b.columns)
    assert b.loc["theta_t", "pass"]
    # the crown panel folds sample 2 to 45.9 deg (paper 46; the round-1 fixed panel: 37.5)
    assert b.loc["sample2_theta_avg", "pass"]
    assert (b["reason"].str.len() > 0).all()


def test_effects_one_row_per_setting(smoke):
    e = smoke.effects
    assert e["setting"].is_unique
    assert {"theta_t", "s2_min", "s2_avg", "s2_max", "max_ratio_gap", "n_failed"} <= set(e.columns)
    # the temperature path (gel stiff while hot) folds further and depends less on E(22 C)
    d = e.set_index("setting").loc["defaults"]
    path = e.set_index("setting").loc["path (45 C E covary 230/324/418)"]
    assert path["theta_t"] > d["theta_t"]
    assert path["ratio_min[2]"] > d["ratio_min[2]"]


def test_write(smoke, tmp_path):
    out = write(smoke, tmp_path, figures=False)
    assert (out / "summary.json").exists() and (out / "bar.csv").exists()
    assert (out / "table2.csv").read_text().startswith("# provenance:")


def test_path_constant_moduli_is_hyperelastic():
    """With E, nu constant along the path the incremental update telescopes exactly."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        a_h = FoldModel(warm=None).angle()
        a_p = PathModel().angle(CoolingPath(E_gel_hot=22.0, nu_gel_hot=0.28, n_steps=4))
    assert a_p == pytest.approx(a_h, abs=1e-6)


def test_path_validates():
    with pytest.raises(ValueError, match="n_steps"):
        CoolingPath(n_steps=0)
    with pytest.raises(ValueError, match="reading"):
        CoolingPath(reading="nope")
    f = CoolingPath(reading="secant").fraction([45.0, 22.0])
    assert f[0] == 0.0 and math.isclose(f[1], 1.0)


@pytest.mark.slow
def test_solid3d_close_to_plane_strain():
    from foldq.model.solid3d import solve_fold_3d

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        r = solve_fold_3d(n_z=2)
        a2 = FoldModel(warm=None).angle()
    assert abs(r.angle_deg - a2) < 0.1 * a2


def test_solid3d_rows_round_trip_through_the_run_store():
    from foldq import uq
    from foldq.studies.paper_tables import solid3d_from_record, solid3d_record

    store = uq.MemoryStore()
    ok = {"solid3d": 50.007738198663354, "solid3d_mid": 50.2, "solid3d_edge": 49.7,
          "max_penetration": 0.0, "ndof_3d": 10305, "failure": "", "seconds_3d": 25.5}
    bad = {**dict.fromkeys(("solid3d", "solid3d_mid", "solid3d_edge", "max_penetration",
                            "ndof_3d"), float("nan")),
           "failure": "Newton did not converge (converged up to load fraction 0.500)",
           "seconds_3d": 3.0}
    for case, row in (("target", ok), ("sample 2", bad)):
        store.put("m", {"case": case}, **solid3d_record(row))
        got = solid3d_from_record(store.get("m", {"case": case}))
        assert list(got) == list(row)
        assert json.dumps(got) == json.dumps(row)  # same values and types (ndof an int)
