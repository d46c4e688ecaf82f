"""A warm rerun (everything from the run store or cache) never replaces a cold run's timings."""

from __future__ import annotations

import json
import time
import warnings
from types import SimpleNamespace

import numpy as np
from foldq.model.mechanisms import MECHANISMS
from foldq.studies import discrepancy as sd
from foldq.studies import io, uq_fold
from foldq.studies.discrepancy import DiscrepancyConfig, synthetic_campaign


def test_kept_timings_keeps_the_other_kind(tmp_path):
    path = tmp_path / "summary.json"
    assert io.kept_timings(path, "cold", {"total": 55.7}) == {"cold": {"total": 55.7}}
    path.write_text(json.dumps({"timings": {"cold": {"total": 55.7}}}))
    assert io.kept_timings(path, "warm", {"total": 0.1}) == {"cold": {"total": 55.7},
                                                             "warm": {"total": 0.1}}
    assert io.kept_timings(path, None, {"total": 3.0})["partial"] == {"total": 3.0}


def test_uq_summary_keeps_the_cold_wall_time(tmp_path):
    path = tmp_path / "summary.json"
    cold = SimpleNamespace(wall_s=467.0, stages=("MC",), provenance={"created": "t0"},
                           timing_kind="cold")
    path.write_text(json.dumps(uq_fold.kept_wall_times(path, cold)))
    warm = SimpleNamespace(**{**vars(cold), "wall_s": 4.5, "timing_kind": "warm"})
    got = uq_fold.kept_wall_times(path, warm)
    assert got["wall_s_cold"] == 467.0 and got["wall_s_warm"] == 4.5
    assert set(got["timings"]) == {"cold", "warm"}


def _slow_baseline(**sample):
    time.sleep(0.01)
    a = 40.0 + 30.0 * (0.9 - sample["h_gel"])
    return np.array([a] + [a + s for _ in sd.MATERIAL_SD for s in (1.0, -1.0)])


def _slow_grid(name, values, **sample):
    time.sleep(0.01)
    m = MECHANISMS[name]
    v = np.asarray(values, dtype=float)
    return 40.0 + 30.0 * (0.9 - sample["h_gel"]) + 5.0 * sample["h_gel"] * (v - m.null)


def test_discrepancy_warm_rerun_keeps_the_cold_fe_timings(monkeypatch, tmp_path):
    monkeypatch.setattr(sd, "baseline_sensitivity", _slow_baseline)
    monkeypatch.setattr(sd, "mechanism_grid", _slow_grid)
    camp = synthetic_campaign(6, rng=3)
    y = 40.0 + 30.0 * (0.9 - camp["h_gel"].to_numpy())
    cfg = DiscrepancyConfig(data=camp.assign(angle_deg=y), grid_points=5, executor="serial",
                            n_check=0, seed=0, n_perm=199, n_boot=100,
                            mechanisms=("gel_modulus_scale", "swelling_scale"),
                            store=tmp_path / "runs.sqlite")
    out = tmp_path / "disc"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cold = sd.run(cfg)
        sd.write(cold, out)
        first = json.loads((out / "summary.json").read_text())
        warm = sd.run(cfg)
        sd.write(warm, out)
    second = json.loads((out / "summary.json").read_text())
    assert cold.fe_solves["timing_kind"] == "cold" and warm.fe_solves["timing_kind"] == "warm"
    assert second["seconds"]["cold"] == first["seconds"]["cold"]
    assert second["seconds"]["cold"]["baseline_fe"] > 0.05  # 6 solves of >= 0.01 s
    assert "warm" in second["seconds"]
    # the FE cost as first computed is read back from the store on the warm run
    assert warm.fe_solves["seconds_as_computed"] == cold.fe_solves["seconds_as_computed"]
    assert cold.fe_solves["seconds_as_computed"]["grids"] > 0.1
