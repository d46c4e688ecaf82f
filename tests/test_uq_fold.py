"""The fold-angle UQ study at smoke size: wiring, result object, store reuse, determinism,
TOML input tables, run() never writes and write() never merges what was on disk."""

import json

import numpy as np
import pytest
from foldq.studies import config, uq_fold


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("uqfold")
    cfg = uq_fold.UQFoldConfig.smoke(executor="serial", store=tmp / "runs.sqlite")
    res = uq_fold.run(cfg)
    assert not (tmp / "out").exists()  # run() writes nothing
    uq_fold.write(res, tmp / "out")
    return cfg, res, tmp / "out"


def test_summary_has_the_issue_keys(smoke_run):
    cfg, res, out = smoke_run
    summ = json.loads((out / "summary.json").read_text())
    for key in ("pce_runs", "saltelli_runs", "pce_loo_error", "wall_s_cold", "wall_s_warm",
                "indices", "provenance", "mc", "inputs"):
        assert key in summ
    assert summ["wall_s_cold"] == pytest.approx(res.wall_s) and summ["wall_s_warm"] is None
    assert set(summ["indices"]) == {"h_gel", "h_pdms", "E_gel", "E_pdms", "nu_gel",
                                    "swelling_strain"}
    for v in summ["indices"].values():
        assert {"pce_S1", "pce_ST", "saltelli_S1", "saltelli_ST", "saltelli_S1_ci",
                "saltelli_ST_ci"} <= set(v)
    assert summ["pce_runs"] == cfg.pce_runs
    assert summ["saltelli_runs"] == cfg.saltelli_n * (6 + 2)
    for name in ("sobol.csv", "band.csv", "mc.csv", "inputs.csv", "sobol.png", "band.png",
                 "dependence.csv"):
        assert (out / name).exists()
    # the thickness correlation of the prints, and Shapley effects that sum to one either way
    dep = summ["dependence"]
    assert dep["thickness_correlation"] > 0.9
    for law in ("shapley_independent", "shapley_correlated"):
        total = sum(v[law] for v in dep["shapley"].values())
        assert total == pytest.approx(1.0, abs=1e-9)
    # independent inputs: S1 <= Shapley <= ST of the same surrogate (Owen 2014), within the
    # Monte Carlo error; a Shapley stage run on another model or law breaks this
    for name, s1, st in zip(res.pce.names, res.pce.S1, res.pce.ST, strict=True):
        sh = dep["shapley"][name]
        tol = 4 * sh["shapley_independent_se"] + 0.01
        assert s1 - tol <= sh["shapley_independent"] <= st + tol, (name, s1, sh, st)


def test_inputs_frame_moments_match_the_distributions(smoke_run):
    _, res, _ = smoke_run
    f = res.inputs_frame().set_index("input")
    # truncation at +/- 3.6 sd barely moves the moments of E_gel? no: low = 2 is 1.8 sd below
    # the mean, so the truncated mean exceeds 22 kPa; E_pdms is an untruncated normal
    assert f.loc["E_pdms", "mean"] == pytest.approx(2000.0, rel=1e-3)
    assert f.loc["E_pdms", "sd"] == pytest.approx(188.0, rel=1e-2)
    assert f.loc["E_gel", "mean"] > 22.0
    assert f.loc["h_gel", "units"] == "mm"
    assert f.loc["h_gel", "mean"] == pytest.approx(np.mean(uq_fold.PRINTED_H_GEL), rel=0.02)


def test_angles_are_physical_and_match_the_model(smoke_run):
    _, res, _ = smoke_run
    y = np.asarray(res.mc_eval.outputs, dtype=float)
    assert np.all(np.isfinite(y)) and np.all((y > 0) & (y < 180))
    assert res.mc.mean[0] == pytest.approx(y.mean())
    # the stored outputs are the model at those inputs (from-rest solves by default)
    params = dict(zip(res.mc_eval.names, res.mc_eval.inputs[0], strict=True))
    assert uq_fold.fold(**params) == pytest.approx(y[0], abs=1e-9)


def test_rerun_from_store_computes_nothing_and_keeps_the_cold_time(smoke_run):
    cfg, res, out = smoke_run
    again = uq_fold.run(cfg)
    assert again.store_stats["n_ok"] == res.store_stats["n_ok"]
    assert again.mc_eval.n_computed == 0
    assert again.timing_kind == "warm"
    np.testing.assert_array_equal(again.mc_eval.outputs, res.mc_eval.outputs)
    np.testing.assert_array_equal(again.pce.S1, res.pce.S1)
    # the warm summary says what this run was and keeps (only) the earlier cold time apart
    (out / "summary.json").write_text(json.dumps({"wall_s_cold": 123.0, "junk": 1}))
    uq_fold.write(again, out, figures=False)
    summ = json.loads((out / "summary.json").read_text())
    assert "junk" not in summ and summ["wall_s_cold"] == 123.0
    assert summ["timing"]["kind"] == "warm" and summ["timings"]["cold"]["wall_s"] == 123.0
    assert summ["wall_s_warm"] == pytest.approx(again.wall_s)


def _toml(tmp_path, body):
    p = tmp_path / "s.toml"
    p.write_text('[study]\nkind = "uq_fold"\nstore = false\n' + body)
    return p


def test_toml_input_tables_build_the_distributions(tmp_path):
    body = """
[inputs.h_gel]
kind = "uniform"
low = 0.5
high = 0.7
units = "mm"

[inputs.E_gel]
kind = "lognormal"
mean = 22.0
sd = 5.0

[design]
pce_runs = 20
"""
    spec = config.load(_toml(tmp_path, body))
    specs = {s.name: s for s in spec.config.inputs}
    assert set(specs) == {"h_gel", "E_gel"}  # tables alone: only these inputs
    prob = uq_fold.problem(spec.config.inputs)
    h = prob.inputs[prob.index("h_gel")].dist
    assert float(h.ppf(np.array([0.0]))[0]) == pytest.approx(0.5)
    assert float(h.ppf(np.array([1.0]))[0]) == pytest.approx(0.7)
    # a preset with one input replaced
    spec = config.load(_toml(tmp_path, '[inputs]\nset = "target"\n[inputs.E_pdms]\n'
                                       'kind = "normal"\nmean = 1500.0\nsd = 100.0\n'))
    specs = {s.name: s for s in spec.config.inputs}
    assert len(specs) == 6 and dict(specs["E_pdms"].params) == {"mean": 1500.0, "sd": 100.0}
    assert dict(specs["h_gel"].params)["mean"] == 0.6


@pytest.mark.parametrize("body, key", [
    ('[inputs.E_gel]\nkind = "gamma"\nmean = 1.0\n', "inputs.E_gel.kind"),
    ('[inputs.E_gel]\nkind = "normal"\nmean = 22.0\nsigma = 1.0\n', "inputs.E_gel.sigma"),
    ('[inputs.E_gel]\nkind = "normal"\nmean = 22.0\n', "inputs.E_gel.sd"),
    ('[inputs.E_gel]\nkind = "normal"\nmean = "x"\nsd = 1.0\n', "inputs.E_gel"),
    ('[inputs.E_gel]\nkind = "normal"\nmean = 22.0\nsd = -1.0\n', "inputs.E_gel"),
    ('[inputs.E_gel]\nkind = "uniform"\nlow = 3.0\nhigh = [1]\n', "inputs.E_gel.high"),
    ('[inputs]\nset = "printed"\n[correlation]\npairs = [["h_gel", "h_glass", 0.5]]\n',
     "correlation"),
])
def test_toml_input_errors_name_the_key(tmp_path, body, key):
    with pytest.raises(config.ConfigError) as info:
        config.load(_toml(tmp_path, body))
    msg = str(info.value)
    assert msg.startswith("s.toml: ") and key in msg and "\n" not in msg


def test_correlation_builds_a_copula_and_the_sobol_study_refuses_it(tmp_path):
    from foldq import uq

    prob = uq_fold.problem("printed", (("h_gel", "h_pdms", 0.8),))
    x = uq.make_design(prob, 4000, design="random", seed=3).values
    r = np.corrcoef(x[:, prob.index("h_gel")], x[:, prob.index("h_pdms")])[0, 1]
    assert abs(r - 0.8) < 0.03  # normal-score correlation of near-normal marginals
    with pytest.raises(config.ConfigError, match=r"correlation: .*independent inputs"):
        config.load(_toml(tmp_path, '[inputs]\nset = "printed"\n[correlation]\n'
                                    'pairs = [["h_gel", "h_pdms", 0.5]]\n'))


def test_stage_lines_and_quiet(smoke_run, capsys):
    from foldq.studies.progress import StudyProgress

    _, res, _ = smoke_run
    labels = " | ".join(res.stages)
    assert "Monte Carlo 16 runs" in labels and "PCE fitted on the 16 Monte Carlo runs" in labels
    assert "(PCE control variate)" in labels
    assert "Saltelli N=4..4" in labels and "band 2 x 3 runs" in labels
    # a second run from the store says so, per stage
    bar = StudyProgress("x", 10, enabled=True)
    with bar.stage("stage A", 10) as st:
        bar.update(4)
        st.update(from_store=6, failed=2)
    bar.close()
    err = capsys.readouterr().err
    assert "x: stage A: 10 runs, 4 computed, 6 from the run store, 2 failed" in err
    quiet = StudyProgress("y", 5, enabled=False)
    with quiet.stage("stage B", 5):
        quiet.update(5)
    quiet.close()
    assert capsys.readouterr().err == "" and quiet.lines  # recorded, not printed
