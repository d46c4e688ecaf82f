"""Robustness: bad inputs, killed and concurrent studies, FE solves that do not converge.

Every bad input, through the CLI or the Python API, gives a one-line error naming the field
(exit status 2 for the CLI, ``ValueError`` for the API), no traceback, and leaves the results
already on disk untouched.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import tiny_uq_fold_toml
from foldq import model, uq
from foldq.studies import config, discrepancy, uq_fold
from foldq.studies.cli import main

ROOT = Path(__file__).resolve().parent.parent
_SCRIPT = Path(sys.executable).parent / "foldq"  # the console script of the venv
FOLDQ = [str(_SCRIPT)] if _SCRIPT.exists() else [sys.executable, "-m", "foldq.studies.cli"]

GOOD_CSV = "sample,h_gel,h_pdms,angle_deg\n1,0.923,0.492,52.4\n2,0.779,0.473,48.1\n"
SENTINEL = b'{"earlier": "results"}\n'

TINY = tiny_uq_fold_toml("results")

DISC = """
[study]
kind = "discrepancy"
out = "results"

[data]
measured = "good.csv"
"""


@pytest.fixture
def work(tmp_path):
    """A folder with earlier results (a sentinel file), a good CSV and a regular file."""
    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "summary.json").write_bytes(SENTINEL)
    (tmp_path / "good.csv").write_text(GOOD_CSV)
    (tmp_path / "afile").write_text("not a folder\n")
    return tmp_path


def _toml(base: str, replace: dict[str, str] | None = None, extra: str = "") -> str:
    text = base
    for old, new in (replace or {}).items():
        assert old in text, old
        text = text.replace(old, new)
    return text + extra


def _study(work: Path, text: str) -> list[str]:
    (work / "s.toml").write_text(text)
    return ["study", str(work / "s.toml")]


def _diag(work: Path, csv: str | None, *flags: str) -> list[str]:
    path = work / "m.csv"
    if csv is not None:
        path.write_text(csv)
    return ["diagnose", str(path), "--executor", "serial", *flags]


# (id, argv builder, text expected in the one-line error)
CLI_CASES = [
    ("toml-malformed", lambda w: _study(w, '[study]\nkind = "uq_fold"\nseed = = 3\n'),
     "line 3"),
    ("toml-unknown-key", lambda w: _study(w, _toml(TINY, {"n_mc = 4": "n_mcc = 4"})),
     "design.n_mcc: unknown key; allowed"),
    ("toml-unknown-table", lambda w: _study(w, _toml(TINY, extra="[solver]\ntol = 1\n")),
     "solver: unknown table"),
    ("toml-seed-string", lambda w: _study(w, _toml(TINY, {"seed = 7": 'seed = "abc"'})),
     "study.seed: must be an integer >= 0, got 'abc'"),
    ("toml-seed-negative", lambda w: _study(w, _toml(TINY, {"seed = 7": "seed = -1"})),
     "study.seed"),
    ("toml-n-mc-float", lambda w: _study(w, _toml(TINY, {"n_mc = 4": "n_mc = 4.5"})),
     "design.n_mc"),
    ("toml-band-negative", lambda w: _study(w, _toml(TINY, {"[0.6]": "[0.6, -0.1]"})),
     "design.band_values[1]"),
    ("toml-pce-too-small", lambda w: _study(w, _toml(TINY, {"pce_runs = 11": "pce_runs = 5"})),
     "design.pce_runs"),
    ("toml-inputs-set", lambda w: _study(w, _toml(TINY, extra='[inputs]\nset = "measured"\n')),
     "inputs.set"),
    ("toml-no-kind", lambda w: _study(w, _toml(TINY, {'kind = "uq_fold"': ""})), "study.kind"),
    ("toml-bad-kind", lambda w: _study(w, _toml(TINY, {'"uq_fold"': '"fold"'})), "study.kind"),
    ("toml-empty-file", lambda w: _study(w, ""), "missing [study] table"),
    ("toml-executor", lambda w: _study(w, _toml(TINY, {'"serial"': '"threads"'})),
     "study.executor"),
    ("toml-dask-no-address", lambda w: _study(w, _toml(TINY, {'"serial"': '"dask:"'})),
     "study.executor"),
    ("toml-out-under-file", lambda w: _study(w, _toml(TINY, {'out = "results"':
                                                             'out = "afile/results"'})),
     "study.out"),
    ("toml-nonexistent", lambda w: ["study", str(w / "nothing.toml")], "file not found"),
    ("cli-executor", lambda w: _study(w, TINY) + ["--executor", "mpi"], "--executor"),
    ("cli-seed", lambda w: _study(w, TINY) + ["--seed", "abc"], "--seed"),
    ("cli-out-under-file", lambda w: _study(w, TINY) + ["--out", str(w / "afile" / "x")],
     "--out"),
    ("cli-store-is-folder", lambda w: _study(w, TINY) + ["--store", str(w / "results")],
     "--store"),
    ("disc-mechanism", lambda w: _study(w, _toml(DISC, extra='[candidates]\nmechanisms = '
                                                             '["gel_creep"]\n')),
     "candidates.mechanisms[0]"),
    ("disc-grid-points", lambda w: _study(w, _toml(DISC, extra="[candidates]\ngrid_points = 3\n")),
     "candidates.grid_points"),
    ("disc-E-gel-zero", lambda w: _study(w, _toml(DISC, extra="[model]\nE_gel = 0.0\n")),
     "E_gel"),
    ("disc-nu-half", lambda w: _study(w, _toml(DISC, extra="[model]\nnu_gel = 0.5\n")),
     "nu_gel"),
    ("disc-nan", lambda w: _study(w, _toml(DISC, extra="[model]\nE_pdms = nan\n")), "E_pdms"),
    ("disc-unknown-param", lambda w: _study(w, _toml(DISC, extra="[model]\nE_glass = 3.0\n")),
     "E_glass"),
    ("disc-csv-missing", lambda w: _study(w, _toml(DISC, {"good.csv": "none.csv"})),
     "data.measured: file not found"),
    ("paper-executor", lambda w: _study(w, '[study]\nkind = "paper"\nexecutor = "serial"\n'),
     "study.executor: unknown key"),
    ("paper-samples", lambda w: _study(w, '[study]\nkind = "paper"\n[paper]\nsamples = [1, 3]\n'),
     "sample 2"),
    ("csv-nonexistent", lambda w: ["diagnose", str(w / "none.csv")], "file not found"),
    ("csv-is-folder", lambda w: ["diagnose", str(w / "results")], "not a file"),
    ("csv-empty", lambda w: _diag(w, ""), "file is empty"),
    ("csv-header-only", lambda w: _diag(w, "sample,h_gel,h_pdms,angle_deg\n"), "no data rows"),
    ("csv-missing-column", lambda w: _diag(w, "sample,h_gel,angle_deg\n1,0.6,50\n"), "h_pdms"),
    ("csv-non-numeric", lambda w: _diag(w, GOOD_CSV.replace("0.473", "thick")), "h_pdms"),
    ("csv-duplicate-id", lambda w: _diag(w, GOOD_CSV.replace("\n2,", "\n1,")),
     "duplicated sample id"),
    ("csv-negative-thickness", lambda w: _diag(w, GOOD_CSV.replace("0.923", "-0.1")), "h_gel"),
    ("csv-zero-thickness", lambda w: _diag(w, GOOD_CSV.replace("0.492", "0")), "h_pdms"),
    ("csv-nan-angle", lambda w: _diag(w, GOOD_CSV.replace("48.1", "nan")), "angle_deg"),
    ("csv-hinge-wider-than-strip",
     lambda w: _diag(w, "sample,h_gel,h_pdms,hinge_width,angle_deg\n1,0.6,0.4,25,50\n"
                        "2,0.7,0.4,2,48\n"), "hinge_width"),
    ("csv-out-under-file", lambda w: _diag(w, GOOD_CSV, "--out", str(w / "afile" / "d")),
     "--out"),
    ("csv-mechanism", lambda w: _diag(w, GOOD_CSV, "--mechanisms", "swelling_scale,magic"),
     "--mechanisms[1]"),
    ("csv-grid-points", lambda w: _diag(w, GOOD_CSV, "--grid-points", "2"), "--grid-points"),
    ("csv-angle-sd", lambda w: _diag(w, GOOD_CSV, "--angle-sd", "-1"), "--angle-sd"),
    ("csv-executor", lambda w: _diag(w, GOOD_CSV, "--executor", "dask:"), "--executor"),
    ("angle-nu-pdms-half", lambda w: ["angle", "--nu-pdms", "0.5"], "nu_pdms"),
]


@pytest.mark.parametrize("build, expected", [c[1:] for c in CLI_CASES],
                         ids=[c[0] for c in CLI_CASES])
def test_bad_input_cli(capsys, work, build, expected):
    argv = build(work)
    before = sorted(p.relative_to(work) for p in (work / "results").rglob("*"))
    rc = main(argv)
    out, err = capsys.readouterr()
    assert rc == 2, err
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("error: ") and expected in lines[0], lines[0]
    assert "Traceback" not in err
    # earlier results intact, nothing new written
    assert (work / "results" / "summary.json").read_bytes() == SENTINEL
    assert sorted(p.relative_to(work) for p in (work / "results").rglob("*")) == before
    assert not (work / "runs.sqlite").exists()


def test_bad_input_console_script_subprocess(work):
    """The installed entry point: exit status 2, one line, no traceback."""
    (work / "s.toml").write_text(_toml(TINY, {"seed = 7": 'seed = "abc"'}))
    p = subprocess.run([*FOLDQ, "study", str(work / "s.toml")], capture_output=True, text=True,
                       cwd=work, timeout=120)
    assert p.returncode == 2
    assert p.stderr.strip() == "error: s.toml: study.seed: must be an integer >= 0, got 'abc'"
    assert p.stdout == ""


# (id, call, text expected in the ValueError)
API_CASES = [
    ("negative-thickness", lambda w: model.fold_angle(h_gel=-0.1), "h_gel"),
    ("zero-thickness", lambda w: model.fold_angle(h_pdms=0.0), "h_pdms"),
    ("nan", lambda w: model.fold_angle(E_gel=math.nan), "E_gel"),
    ("E-nonpositive", lambda w: model.fold_angle(E_pdms=-1.0), "E_pdms"),
    ("nu-half", lambda w: model.fold_angle(nu_gel=0.5), "nu_gel"),
    ("hinge-wider-than-strip", lambda w: model.fold_angle(hinge_width=25.0), "hinge_width"),
    ("unknown-parameter", lambda w: model.fold_angle(E_glass=3.0), "E_glass"),
    ("config-malformed", lambda w: (w / "x.toml").write_text("[study\n") and config.load(
        w / "x.toml"), "line 1"),
    ("config-wrong-type", lambda w: config.from_dict(
        {"study": {"kind": "uq_fold", "progress": "yes"}}), "study.progress"),
    ("config-executor", lambda w: config.parse_executor("gpu"), "executor"),
    ("uq-fold-inputs", lambda w: uq_fold.problem("measured"), "inputs"),
    ("discrepancy-mechanism", lambda w: discrepancy.run(
        discrepancy.DiscrepancyConfig(data=w / "good.csv", mechanisms=("gel_creep",))),
     "mechanisms"),
    ("csv-duplicate-ids", lambda w: uq.discrepancy.read_measurements(pd.DataFrame(
        {"sample": ["a", "a"], "h_gel": [0.6, 0.7], "h_pdms": [0.4, 0.4],
         "angle_deg": [50.0, 48.0]})), "duplicated sample id"),
    ("evaluate-executor", lambda w: uq.evaluate(uq_fold.fold, [{"h_gel": 0.6}],
                                                executor="threads"), "executor"),
]


@pytest.mark.parametrize("call, expected", [c[1:] for c in API_CASES],
                         ids=[c[0] for c in API_CASES])
def test_bad_input_python_api(work, call, expected):
    with pytest.raises(ValueError) as info:
        call(work)
    msg = str(info.value)
    assert expected in msg and "\n" not in msg.strip()
    assert (work / "results" / "summary.json").read_bytes() == SENTINEL


# ------------------------------------------------------------------ FE non-convergence
#: Valid but extreme: the overlap cross-section with a 0.05 mm cap over the panel; Newton
#: stalls at load fraction ~0.44 (FoldSolveError).
FAILING = {"variant": "overlap", "h_gel": 0.45, "h_pdms": 0.4}


def test_non_converging_solves_are_recorded_counted_and_reported(tmp_path):
    store = uq.SQLiteStore(tmp_path / "runs.sqlite")
    points = [{"h_gel": 0.6, "h_pdms": 0.4}, FAILING]
    ev = uq.evaluate(uq_fold.fold, points, executor="serial", store=store, progress=False,
                     model_id="fold-test")
    assert ev.n_failed == 1 and ev.failed.tolist() == [False, True]
    assert ev.error_types[1] == "FoldSolveError"
    assert "did not converge" in ev.error_messages[1]
    assert np.isnan(ev.outputs[1]) and np.isfinite(ev.outputs[0])
    summary = uq.summarize(ev)
    assert summary.n_failed == 1
    assert summary.mean[0] == pytest.approx(ev.outputs[0])
    # the failure and its reason are in the store, and a rerun does not retry it
    rec = store.get("fold-test", FAILING)
    assert rec is not None and not rec.ok and rec.error_type == "FoldSolveError"
    assert store.stats().per_model == {"fold-test": (1, 1)}
    again = uq.evaluate(uq_fold.fold, points, executor="serial", store=store, progress=False,
                        model_id="fold-test")
    assert again.n_computed == 0 and again.n_failed == 1
    assert again.error_messages[1] == ev.error_messages[1]


def test_cli_angle_non_convergence_is_exit_1_one_line(capsys):
    rc = main(["angle", "--variant", "overlap", "--h-gel", "0.45", "--h-pdms", "0.4"])
    out, err = capsys.readouterr()
    assert rc == 1 and out == ""
    assert err.startswith("error: solve failed: ") and "did not converge" in err
    assert len(err.strip().splitlines()) == 1


# ------------------------------------------------------------------ killed / concurrent
def _summary_numbers(stdout: str) -> dict:
    s = json.loads(stdout)["summary"]
    return {k: v for k, v in s.items() if k not in ("wall_s", "store")}


def _records(path: Path) -> dict:
    return {r.key: (r.created, r.output, r.ok) for r in uq.SQLiteStore(path).records()}


def _foldq_study(cfg: Path, *argv: str) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen([*FOLDQ, "study", str(cfg), "--quiet", *argv], cwd=cfg.parent,
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


N_POINTS = 4 + 2 * 8 + 11 + 2  # distinct evaluations of TINY (MC, Saltelli, PCE, band)


def test_killed_study_resumes_losing_and_repeating_nothing(tmp_path, capsys):
    """SIGKILL mid-run, rerun: every finished evaluation kept, each point computed once."""
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY)
    store = tmp_path / "killed.sqlite"
    p = _foldq_study(cfg, "--store", str(store), "--out", str(tmp_path / "outk"))
    t0 = time.monotonic()
    while time.monotonic() - t0 < 300:
        if store.exists() and len(_records(store)) >= 6:
            break
        if p.poll() is not None:
            pytest.fail(f"study ended before it was killed: {p.communicate()[1]}")
        time.sleep(0.1)
    p.send_signal(signal.SIGKILL)
    p.communicate(timeout=60)
    assert p.returncode == -signal.SIGKILL
    before = _records(store)
    assert 6 <= len(before) < N_POINTS
    assert uq.SQLiteStore(store).integrity_check() == "ok"
    assert not (tmp_path / "outk" / "summary.json").exists()

    p = _foldq_study(cfg, "--json", "--store", str(store), "--out", str(tmp_path / "outk"))
    out, err = p.communicate(timeout=600)
    assert p.returncode == 0, err
    after = _records(store)
    assert len(after) == N_POINTS == uq.SQLiteStore(store).stats().n_ok
    assert all(after[k] == v for k, v in before.items())  # kept, not recomputed
    assert (tmp_path / "outk" / "summary.json").exists()

    # the same numbers as an uninterrupted run (in-process, process pool, fresh store)
    ref_store = tmp_path / "ref.sqlite"
    rc = main(["study", str(cfg), "--json", "--quiet", "--executor", "local",
               "--store", str(ref_store), "--out", str(tmp_path / "outref")])
    ref_out, ref_err = capsys.readouterr()
    assert rc == 0, ref_err
    assert set(_records(ref_store)) == set(after)
    assert _summary_numbers(out) == _summary_numbers(ref_out)


@pytest.mark.slow
def test_two_studies_write_one_store_at_once(tmp_path):
    """Two ``foldq study`` processes on one run store: no lost or corrupted rows.

    (The store-level version with 600 interleaved writes is in ``tests/test_uq_store.py``.)
    """
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY)
    shared = tmp_path / "shared.sqlite"
    procs = [_foldq_study(cfg, "--json", "--store", str(shared), "--out",
                          str(tmp_path / f"out{i}")) for i in (1, 2)]
    outs = [p.communicate(timeout=600) for p in procs]
    for p, (_, err) in zip(procs, outs, strict=True):
        assert p.returncode == 0, err
    st = uq.SQLiteStore(shared)
    assert st.integrity_check() == "ok"
    assert st.stats().n_ok == N_POINTS and st.stats().n_failed == 0
    assert _summary_numbers(outs[0][0]) == _summary_numbers(outs[1][0])
    for i in (1, 2):
        assert json.loads((tmp_path / f"out{i}" / "summary.json").read_text())["pce_runs"] == 11
