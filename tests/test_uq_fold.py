"""The fold-angle UQ study at smoke size: wiring, result object, store reuse, determinism."""

import json

import numpy as np
import pytest
from foldq.studies import uq_fold


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("uqfold")
    cfg = uq_fold.UQFoldConfig.smoke(executor="serial", store=tmp / "runs.sqlite",
                                     out=tmp / "out")
    return cfg, uq_fold.run(cfg)


def test_summary_has_the_issue_keys(smoke_run):
    cfg, res = smoke_run
    summ = json.loads((cfg.out / "summary.json").read_text())
    for key in ("pce_runs", "saltelli_runs", "pce_loo_error", "wall_s_cold", "wall_s_warm",
                "indices", "provenance"):
        assert key in summ
    assert set(summ["indices"]) == {"h_gel", "h_pdms", "E_gel", "E_pdms", "nu_gel",
                                    "swelling_strain"}
    for v in summ["indices"].values():
        assert {"pce_S1", "pce_ST", "saltelli_S1", "saltelli_ST", "saltelli_S1_ci",
                "saltelli_ST_ci"} <= set(v)
    assert summ["pce_runs"] == cfg.pce_runs
    assert summ["saltelli_runs"] == cfg.saltelli_n * (6 + 2)
    for name in ("sobol.csv", "band.csv", "mc.csv", "sobol.png", "band.png"):
        assert (cfg.out / name).exists()


def test_angles_are_physical_and_match_the_model(smoke_run):
    _, res = smoke_run
    y = np.asarray(res.mc_eval.outputs, dtype=float)
    assert np.all(np.isfinite(y)) and np.all((y > 0) & (y < 180))
    assert res.mc.mean[0] == pytest.approx(y.mean())
    # the stored outputs are the model at those inputs
    params = dict(zip(res.mc_eval.names, res.mc_eval.inputs[0], strict=True))
    assert uq_fold.fold(**params) == pytest.approx(y[0], abs=1e-9)


def test_rerun_from_store_computes_nothing_and_gives_same_numbers(smoke_run):
    cfg, res = smoke_run
    again = uq_fold.run(cfg)
    assert again.store_stats["n_ok"] == res.store_stats["n_ok"]
    assert again.mc_eval.n_computed == 0
    np.testing.assert_array_equal(again.mc_eval.outputs, res.mc_eval.outputs)
    np.testing.assert_array_equal(again.pce.S1, res.pce.S1)
