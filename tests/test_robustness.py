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

GOOD_CSV = ("sample,h_gel,h_pdms,angle_deg\n1,0.923,0.492,52.4\n2,0.779,0.473,48.1\n"
            "3,0.586,0.369,64.0\n")  # diagnose needs >= 3 samples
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
def work(tmp_path, monkeypatch):
    """A folder with earlier results (a sentinel file), a good CSV and a regular file; the
    working directory (relative paths in configs resolve against it)."""
    monkeypatch.chdir(tmp_path)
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
    ("toml-seed-string", lambda w: _study(w, _toml(TINY, {"seed = 8": 'seed = "abc"'})),
     "study.seed: must be an integer >= 0, got 'abc'"),
    ("toml-seed-negative", lambda w: _study(w, _toml(TINY, {"seed = 8": "seed = -1"})),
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
    (work / "s.toml").write_text(_toml(TINY, {"seed = 8": 'seed = "abc"'}))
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
    ("csv-duplicate-ids", lambda w: discrepancy.read_measurements(pd.DataFrame(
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
FAILING = {"variant": "overlap", "panel": "fixed", "h_gel": 0.45, "h_pdms": 0.4}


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
    rc = main(["angle", "--variant", "overlap", "--panel", "fixed", "--h-gel", "0.45",
               "--h-pdms", "0.4"])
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


N_POINTS = 4 + 4 * 8 + 11 + 2  # distinct evaluations of TINY (MC, Saltelli, PCE, band)


@pytest.mark.slow  # 1-2 min on a loaded 2-core machine (3 tiny studies); the store-level
# version is tests/test_uq_evaluate.py::test_killed_run_loses_no_finished_evaluation...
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


# ==================================================================================
# Issue 13: hostile input, faults and signals (every case: exit status, one line, the field
# named, files unchanged).
# ==================================================================================
import sqlite3  # noqa: E402
import textwrap  # noqa: E402

from foldq.studies import budget, guard  # noqa: E402
from foldq.studies import io as sio  # noqa: E402
from foldq.uq.executors import parse_executor  # noqa: E402

DEEP = '[study]\nkind = "uq_fold"\n[design]\nband_values = ' + "[" * 50_000 + "]" * 50_000 + "\n"
BIG_CSV = "sample,h_gel,h_pdms,angle_deg\n" + "".join(
    f"{i},0.{600 + i % 300},0.4,50\n" for i in range(5000))


def _foreign_db(path: Path) -> None:
    conn = sqlite3.connect(path)
    conn.execute("CREATE TABLE invoices (id INTEGER PRIMARY KEY, total REAL)")
    conn.execute("INSERT INTO invoices VALUES (1, 9.5)")
    conn.commit()
    conn.close()


def _with_store(w: Path, kind: str) -> Path:
    path = w / "store.sqlite"
    if kind == "config":
        return w / "s.toml"
    if kind == "csv":
        path.write_text(GOOD_CSV)
    elif kind == "random":
        path.write_bytes(os.urandom(3000))
    elif kind in ("truncated", "garbled"):
        st = uq.SQLiteStore(path)
        for i in range(300):
            st.put("m", {"i": i, "pad": "x" * 300}, output=1.0)
        st.close()
        conn = sqlite3.connect(path)
        conn.execute("PRAGMA wal_checkpoint(TRUNCATE)")
        conn.execute("PRAGMA journal_mode = DELETE")
        conn.close()
        data = path.read_bytes()
        if kind == "truncated":
            path.write_bytes(data[:20_000])
        else:  # garbled pages after the schema page
            page = int.from_bytes(data[16:18], "big")
            path.write_bytes(data[: 2 * page] + b"\xa5" * (len(data) - 2 * page))
    elif kind == "foreign":
        _foreign_db(path)
    elif kind == "newer":
        conn = sqlite3.connect(path)
        conn.execute("CREATE TABLE foldq_meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)")
        conn.execute("INSERT INTO foldq_meta VALUES ('application', 'foldq.uq.store'), "
                     "('schema_version', '7')")
        conn.commit()
        conn.close()
    return path


def _store_case(kind: str):
    def build(w):
        argv = _study(w, TINY)
        return argv + ["--store", str(_with_store(w, kind))]
    return build


HOSTILE_CASES = [
    # executors and dask
    ("dask-toml-no-port", lambda w: _study(w, _toml(TINY, {'"serial"': '"dask:tcp://10.0.0.5"'})),
     "study.executor: dask address"),
    ("dask-toml-bad-port", lambda w: _study(w, _toml(TINY, {'"serial"': '"dask:h:70000"'})),
     "study.executor"),
    ("dask-toml-scheme", lambda w: _study(w, _toml(TINY, {'"serial"': '"dask:http://h:1"'})),
     "study.executor: unknown dask address scheme"),
    ("dask-toml-unconfirmed", lambda w: _study(w, _toml(TINY, {'"serial"': '"dask:h.lan:8786"'})),
     "--allow-remote-executor"),
    ("dask-toml-tls-unconfirmed",
     lambda w: _study(w, _toml(TINY, {'"serial"': '"dask:tls://h.lan:8786"'})),
     "study.executor: 'dask:tls://h.lan:8786'"),
    ("executor-toml-int", lambda w: _study(w, _toml(TINY, {'"serial"': "4"})), "study.executor"),
    ("executor-local-zero", lambda w: _study(w, TINY) + ["--executor", "local:0"], "--executor"),
    ("executor-local-word", lambda w: _study(w, TINY) + ["--executor", "local:many"],
     "--executor"),
    ("executor-cli-no-port", lambda w: _study(w, TINY) + ["--executor", "dask:tcp://h"],
     "--executor: dask address"),
    ("executor-diag-bad-host",
     lambda w: _diag(w, GOOD_CSV, "--executor", "dask:tcp://bad host:1"), "--executor"),
    # run store files
    ("store-is-config", _store_case("config"), "--store"),
    ("store-is-csv", _store_case("csv"), "not an SQLite database"),
    ("store-random-bytes", _store_case("random"), "not an SQLite database"),
    ("store-truncated", _store_case("truncated"), "truncated"),
    ("store-garbled-pages", _store_case("garbled"), "damaged run store"),
    ("store-foreign", _store_case("foreign"), "another application"),
    ("store-newer-schema", _store_case("newer"), "newer"),
    ("store-is-device", lambda w: _study(w, TINY) + ["--store", os.devnull], "not a regular file"),
    # sizes past caps and the cost threshold
    ("cap-n-mc", lambda w: _study(w, _toml(TINY, {"n_mc = 4": "n_mc = 1000000000"})),
     "design.n_mc: must be <= 1,000,000"),
    ("cost-n-mc", lambda w: _study(w, _toml(TINY, {"n_mc = 4": "n_mc = 1000000"})),
     "design.n_mc: about"),
    ("cap-pce-order", lambda w: _study(w, _toml(TINY, {"pce_max_order = 1":
                                                       "pce_max_order = 1000"})),
     "design.pce_max_order: must be <= 20"),
    ("cap-saltelli", lambda w: _study(w, _toml(TINY, {"saltelli_max_n = 4":
                                                      "saltelli_max_n = 100000000"})),
     "design.saltelli_max_n"),
    ("cost-band", lambda w: _study(w, _toml(TINY, {"band_n = 2": "band_n = 200000"})),
     "design.band_n: about"),
    ("cap-grid-points", lambda w: _diag(w, GOOD_CSV, "--grid-points", "1000000"),
     "--grid-points: must be <= 1,000"),
    ("cap-n-perm", lambda w: _diag(w, GOOD_CSV, "--n-perm", "1000000000"), "--n-perm"),
    ("cap-n-boot", lambda w: _diag(w, GOOD_CSV, "--n-boot", "1000000000"), "--n-boot"),
    ("cost-csv-rows", lambda w: _diag(w, BIG_CSV), "about"),
    # parser limits and empty selections
    ("toml-deeply-nested", lambda w: _study(w, DEEP), "nested too deeply"),
    ("report-sections-empty", lambda w: ["report", "--sections", ""], "--sections: empty"),
    ("report-sections-commas", lambda w: ["report", "--sections", " , "], "--sections"),
]


@pytest.mark.parametrize("build, expected", [c[1:] for c in HOSTILE_CASES],
                         ids=[c[0] for c in HOSTILE_CASES])
def test_hostile_input_cli(capsys, work, build, expected):
    argv = build(work)
    before = {p: p.read_bytes() for p in work.rglob("*") if p.is_file()}
    rc = main(argv)
    out, err = capsys.readouterr()
    assert rc == 2, err
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("error: ") and expected in lines[0], lines[0]
    # every file as it was (store files included), nothing new
    after = {p: p.read_bytes() for p in work.rglob("*") if p.is_file()}
    assert after == before


def test_foreign_database_as_store_keeps_its_journal_mode(capsys, work):
    path = work / "app.db"
    _foreign_db(path)
    rc = main(_study(work, TINY) + ["--store", str(path)])
    assert rc == 2 and "another application" in capsys.readouterr().err
    conn = sqlite3.connect(path)
    assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "delete"
    assert [r[0] for r in conn.execute("SELECT name FROM sqlite_master")] == ["invoices"]
    conn.close()
    assert not (work / "app.db-wal").exists()


def test_remote_executor_from_toml_confirmed_by_flag_reaches_the_connection(capsys, work):
    """With --allow-remote-executor the address is used (here: nobody listens -> exit 2)."""
    pytest.importorskip("distributed")
    from foldq.uq import executors

    argv = _study(work, _toml(TINY, {'"serial"': '"dask:tcp://127.0.0.1:9"'}))
    executors._warned_trust = False  # the trust warning, said once, first; then the error
    rc = main([*argv, "--allow-remote-executor"])
    lines = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(lines) == 2, lines
    assert "cannot connect to dask scheduler tcp://127.0.0.1:9" in lines[1]
    assert lines[0].startswith("warning: dask scheduler tcp://127.0.0.1:9") and "trust" in lines[0]


@pytest.mark.parametrize("spec, field", [("dask:", "executor"), ("local:-1", "executor"),
                                         ("dask:tcp://h:x", "executor"), ("threads", "executor")])
def test_executor_api_value_errors(spec, field):
    with pytest.raises(ValueError, match=f"^{field}: "):
        parse_executor(spec)


def test_budget_api_refuses_without_allow_large_and_names_the_field():
    cfg = uq_fold.UQFoldConfig(n_mc=2_000_000 // 2, store=None)
    with pytest.raises(budget.BudgetError, match="design.n_mc: about"):
        budget.check("uq_fold", cfg, "serial")
    est = budget.check("uq_fold", cfg, "serial", allow_large=True)
    assert est.runs > 1_000_000 and est.hours > budget.MAX_HOURS
    with pytest.raises(budget.BudgetError, match="must be <= 20"):
        budget.check("uq_fold", uq_fold.UQFoldConfig(pce_max_order=21), allow_large=True)


def test_bundled_full_study_is_within_the_budget():
    est = budget.check("uq_fold", uq_fold.UQFoldConfig(), "serial")
    # MC 512 + PCE 150 + Saltelli check up to N = 256 x 8 + band 448 = 3158 runs at most
    assert 1000 < est.runs < 10_000 and est.hours < budget.MAX_HOURS


# ------------------------------------------------------------------ files
@pytest.mark.parametrize("cell, escaped", [
    ("=HYPERLINK(A1)", True), ("=2+3", True), ("+1+2", True), ("-1+cmd", True),
    ("@SUM(A1:A2)", True),
    ("\t=1", True), ("\r=1", True), ("-1.5", False), ("+2", False), ("-inf", False),
    ("sample 1", False), ("", False),
])
def test_csv_cells_escaped_against_formula_injection(tmp_path, cell, escaped):
    import csv

    df = pd.DataFrame({"sample": [cell], "angle_deg": [-1.25]})
    sio.write_csv(df, tmp_path / "t.csv", root=tmp_path, index=False)
    want = "'" + cell if escaped else cell
    assert sio.escape_cell(cell) == want
    raw = (tmp_path / "t.csv").read_bytes().decode()
    assert raw.startswith("sample,angle_deg\n") and want in raw
    if "\r" not in cell:  # (pandas does not quote a bare CR; the cell still starts with ')
        with open(tmp_path / "t.csv", newline="") as fh:
            rows = list(csv.reader(fh))
        assert rows[1] == [want, "-1.25"]  # numbers untouched


def test_sample_id_formula_written_escaped_by_study_writer(tmp_path):
    """A study writer (paper-style table through studies.io) never writes a live formula."""
    df = pd.DataFrame({"sample": ["=1+1", "2"], "h_gel": [0.6, 0.7]})
    sio.write_csv(df, tmp_path / "samples.csv", root=tmp_path, index=False)
    first = (tmp_path / "samples.csv").read_text().splitlines()[1]
    assert first.startswith("'=1+1,")


def test_planted_symlink_is_replaced_not_followed(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    (out / "summary.json").symlink_to(victim)
    sio.write_json(out / "summary.json", {"x": 1}, root=out)
    assert victim.read_text() == "precious\n"
    assert not (out / "summary.json").is_symlink()
    assert json.loads((out / "summary.json").read_text()) == {"x": 1}


def test_planted_symlinked_folder_is_refused(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (out / "figures").symlink_to(elsewhere, target_is_directory=True)
    with pytest.raises(sio.OutputError, match="outside the output folder"):
        sio.write_text(out / "figures" / "a.txt", "x", root=out)
    assert list(elsewhere.iterdir()) == []


def test_write_failure_leaves_previous_file_and_no_temp(tmp_path, monkeypatch):
    """Fault injection (always runs): fsync fails with ENOSPC mid-write."""
    import errno

    target = tmp_path / "summary.json"
    target.write_bytes(SENTINEL)

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(sio.os, "fsync", full)
    with pytest.raises(OSError, match="No space"):
        sio.write_json(target, {"big": list(range(1000))}, root=tmp_path)
    assert target.read_bytes() == SENTINEL
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]


@pytest.fixture
def tiny_disk(tmp_path):
    """A 64 KiB tmpfs (root only; skipped where mounting is not allowed)."""
    mnt = tmp_path / "disk"
    mnt.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs",
                                            str(mnt)], capture_output=True).returncode != 0:
        pytest.skip("cannot mount a small tmpfs here")
    yield mnt
    subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


def test_full_disk_keeps_previous_results_and_cli_says_one_line(tiny_disk, capsys):
    target = tiny_disk / "summary.json"
    target.write_bytes(SENTINEL)
    big = {"rows": ["x" * 1000] * 200}  # ~200 kB > 64 KiB
    with pytest.raises(OSError) as info:
        sio.write_json(target, big, root=tiny_disk)
    assert info.value.errno == 28  # ENOSPC
    assert target.read_bytes() == SENTINEL
    assert [p.name for p in tiny_disk.iterdir()] == ["summary.json"]  # no temp file left

    class Args:
        verbose = quiet = False

    rc = guard.run_command(lambda a: sio.write_json(target, big, root=tiny_disk), Args())
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and len(err) == 1 and "No space left on device" in err[0]
    assert str(target.parent) in err[0] or "summary.json" in err[0] or "cannot" in err[0]
    assert target.read_bytes() == SENTINEL


def test_truncated_summary_from_a_killed_run_does_not_break_the_writer(tmp_path):
    """Writers never read previous outputs: a cut summary.json is simply replaced."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.json").write_text('{"wall_s_cold": 12.5, "timing": {"a"')  # cut
    sio.write_json(out / "summary.json", {"n": 1}, root=out)
    assert json.loads((out / "summary.json").read_text()) == {"n": 1}


def test_jsonable_is_strict_json():
    d = {"nan": float("nan"), "inf": np.float64("inf"), "arr": np.arange(2),
         "path": Path("/x"), "b": np.bool_(True), 3: (1, 2)}
    text = sio.dumps_json(d, indent=None)
    assert json.loads(text) == {"nan": None, "inf": None, "arr": [0, 1], "path": "/x",
                                "b": True, "3": [1, 2]}
    assert "NaN" not in text and "Infinity" not in text


# ------------------------------------------------------------------ the CLI's outer layer
class _Args:
    def __init__(self, verbose=False, quiet=False):
        self.verbose, self.quiet = verbose, quiet


def _warns(n):
    import warnings

    def cmd(args):
        for _ in range(n):
            warnings.warn("Ill-conditioned matrix (rcond=1e-18)", RuntimeWarning, stacklevel=1)
        print("result")
        return 0
    return cmd


@pytest.mark.parametrize("quiet, verbose, n_lines", [(False, False, 1), (True, False, 0),
                                                     (False, True, 1)])
def test_warnings_summarised_once(capsys, caplog, quiet, verbose, n_lines):
    rc = guard.run_command(_warns(31), _Args(verbose, quiet))
    out, err = capsys.readouterr()
    assert rc == 0 and out == "result\n"
    lines = err.strip().splitlines()
    assert len(lines) == n_lines, err
    if n_lines:
        assert "31 warning(s)" in lines[0] and "RuntimeWarning" in lines[0]
    if verbose:  # each one logged
        assert sum("Ill-conditioned" in r.message for r in caplog.records) >= 31


@pytest.mark.parametrize("exc, status, text", [
    (MemoryError("cannot allocate 8 TiB"), 1, "out of memory"),
    (RecursionError("maximum recursion depth exceeded"), 2, "nested too deeply"),
    (OSError(28, "No space left on device", "/x/summary.json"), 1, "/x/summary.json"),
    (uq.StoreUnavailable("/x/r.sqlite: run store locked by another process"), 1, "locked"),
    (uq.StoreError("/x/r.sqlite: damaged run store"), 2, "/x/r.sqlite"),
    (model.FoldSolveError("did not converge", 0.44), 1, "solve failed"),
    (KeyError("surprise"), 1, "KeyError"),
])
def test_every_ending_is_one_line_with_its_status(capsys, exc, status, text):
    def cmd(args):
        import warnings

        warnings.warn("noise before the failure", RuntimeWarning, stacklevel=1)
        raise exc

    rc = guard.run_command(cmd, _Args())
    err = capsys.readouterr().err
    assert rc == status
    lines = err.strip().splitlines()
    assert len(lines) == 1 and text in lines[0] and "Traceback" not in err, err


def test_closed_pipe_is_quiet(tmp_path):
    p = subprocess.Popen([*FOLDQ, "angle", "--json"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE)
    p.stdout.close()  # the reader went away (foldq angle --json | true)
    err = p.stderr.read().decode()
    p.wait(timeout=120)
    assert err == "" and p.returncode == guard.EXIT_PIPE


# ------------------------------------------------------------------ signals and workers
_SLOW_SCRIPT = textwrap.dedent("""
    import os, sys, time
    from foldq import uq
    from foldq.studies import guard

    def slow(x):
        if x >= 2:  # the first two points finish at once, the others run on
            time.sleep(30)
        return x

    class Args:
        verbose = quiet = True

    def cmd(args):
        store = uq.SQLiteStore(sys.argv[1])
        uq.evaluate(slow, [{"x": float(i)} for i in range(4)], executor="local:2",
                    store=store, progress=False, model_id="slow")
        return 0

    sys.exit(guard.run_command(cmd, Args()))
""")


def _children(pid: int) -> list[int]:
    out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True,
                         text=True).stdout
    return [int(x) for x in out.split()]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    stat = Path(f"/proc/{pid}/stat")
    return not (stat.exists() and stat.read_text().split()[2] == "Z")


def _default_sigint() -> None:
    """Child of the test: SIGINT as at a terminal. A job started in the background by a
    non-interactive shell (``cmd &``, as some CI runners do) inherits SIGINT ignored, and
    Python then, rightly, keeps ignoring it: foldq's Ctrl-C handling is not tested that way."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start_slow(tmp_path):
    script = tmp_path / "slow.py"
    script.write_text(_SLOW_SCRIPT)
    p = subprocess.Popen([sys.executable, str(script), str(tmp_path / "s.sqlite")],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=_default_sigint)
    t0 = time.monotonic()
    while len(_children(p.pid)) < 2 and time.monotonic() - t0 < 60:
        time.sleep(0.1)
    workers = _children(p.pid)
    assert len(workers) >= 2, p.stderr.read() if p.poll() is not None else "no workers"
    store = tmp_path / "s.sqlite"
    while time.monotonic() - t0 < 60:  # the two quick points are committed
        if store.exists() and len(uq.SQLiteStore(store)) == 2:
            break
        time.sleep(0.1)
    time.sleep(0.3)
    return p, workers


def _gone(pids, timeout=10.0):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if not any(_alive(w) for w in pids):
            return True
        time.sleep(0.1)
    return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="uses ps/proc")
@pytest.mark.parametrize("sig, status, word", [(signal.SIGTERM, 143, "terminated"),
                                               (signal.SIGINT, 130, "interrupted")])
def test_signal_stops_pool_and_workers_one_line(tmp_path, sig, status, word):
    p, workers = _start_slow(tmp_path)
    p.send_signal(sig)
    out, err = p.communicate(timeout=60)
    assert p.returncode == status, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"error: {word}") and "resume" in lines[0]
    assert _gone(workers), "pool workers survived their parent's signal"
    st = uq.SQLiteStore(tmp_path / "s.sqlite")
    # the finished evaluations are kept, nothing half-written, the interrupted ones absent
    assert st.integrity_check() == "ok"
    assert sorted(r.output for r in st.records()) == [0.0, 1.0] and st.stats().n_failed == 0


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="uses ps/proc")
def test_sigkill_leaves_no_orphaned_worker(tmp_path):
    p, workers = _start_slow(tmp_path)
    p.kill()
    p.communicate(timeout=60)
    assert _gone(workers), "orphaned pool workers still running after SIGKILL of the parent"


@pytest.mark.parametrize("fail, quiet", [(False, False), (False, True), (True, False)])
def test_log_warnings_held_until_the_end(capsys, fail, quiet):
    """A study's WARNING logs: after a success printed (not under --quiet), after an error
    dropped: the error is one line."""
    import logging

    def cmd(args):
        logging.getLogger("foldq.uq.evaluate").warning("3 of 50 computed evaluations failed")
        if fail:
            raise uq.StoreUnavailable("/x/r.sqlite: run store locked by another process")
        print("result")
        return 0

    root = logging.getLogger()
    handler = logging.StreamHandler(sys.stderr)
    root.addHandler(handler)
    try:
        rc = guard.run_command(cmd, _Args(quiet=quiet))
    finally:
        root.removeHandler(handler)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == (1 if fail else 0)
    assert len(err) == (1 if fail else (0 if quiet else 1)), err
    if fail:
        assert err[0].startswith("error: ") and "locked" in err[0]
    elif not quiet:
        assert "3 of 50" in err[0]


_WARN_SCRIPT = textwrap.dedent("""
    import logging, sys, warnings
    logging.basicConfig(level=logging.WARNING)  # as foldq's main() does, before any import
    from foldq import uq
    from foldq.studies import guard

    def noisy(x):
        warnings.warn("Ill-conditioned matrix (rcond=1e-19)", RuntimeWarning, stacklevel=1)
        return x

    class Args:
        verbose = sys.argv[1] == "-v"
        quiet = sys.argv[1] == "-q"

    def cmd(args):
        ev = uq.evaluate(noisy, [{"x": float(i)} for i in range(6)], executor="local:2",
                         progress=False, model_id="noisy")
        print(ev.n_ok)

    sys.exit(guard.run_command(cmd, Args()))
""")


@pytest.mark.parametrize("flag", ["-q", "none", "-v"])
def test_pool_worker_warnings_never_bare_unless_verbose(tmp_path, flag):
    script = tmp_path / "warn.py"
    script.write_text(_WARN_SCRIPT)
    p = subprocess.run([sys.executable, str(script), flag], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 0 and p.stdout == "6\n", p.stderr
    if flag == "-v":
        assert "Ill-conditioned" in p.stderr
    else:
        assert p.stderr == ""


def test_retry_failed_flag_forgets_stored_failures_before_the_run(capsys, work, monkeypatch):
    store_path = work / "r.sqlite"
    st = uq.SQLiteStore(store_path)
    st.put("m", {"x": 1.0}, output=2.0)
    st.put("m", {"x": 2.0}, error_type="MemoryError", error_message="transient, stored by an "
                                                                     "older foldq")
    st.close()
    seen = {}

    def fake_run(spec, **kw):
        seen["stats"] = uq.SQLiteStore(store_path).stats().per_model
        raise RuntimeError("stop here")

    monkeypatch.setattr(config, "run", fake_run)
    argv = _study(work, TINY) + ["--store", str(store_path)]
    assert main(argv) == 1
    assert seen["stats"] == {"m": (1, 1)}  # without the flag the failure is kept
    assert main([*argv, "--retry-failed"]) == 1
    assert seen["stats"] == {"m": (1, 0)}  # forgotten: the study recomputes it
    capsys.readouterr()


def test_yes_passes_the_cost_threshold_but_not_the_caps(capsys, work, monkeypatch):
    def reached(cfg):
        raise RuntimeError("reached the study")

    monkeypatch.setattr(uq_fold, "run", reached)
    big = _study(work, _toml(TINY, {"n_mc = 4": "n_mc = 1000000"})) + ["--store", "none"]
    assert main(big) == 2 and "--yes" in capsys.readouterr().err
    assert main([*big, "--yes"]) == 1 and "reached the study" in capsys.readouterr().err
    capped = _study(work, _toml(TINY, {"n_mc = 4": "n_mc = 2000000"})) + ["--yes"]
    err = (main(capped), capsys.readouterr().err)
    assert err[0] == 2 and "design.n_mc: must be <= 1,000,000" in err[1]


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write any file")
def test_read_only_store_refused_before_any_solve(capsys, work):
    path = work / "ro.sqlite"
    uq.SQLiteStore(path).close()
    path.chmod(0o444)
    rc = main(_study(work, TINY) + ["--store", str(path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "--store" in err[0] and "writable" in err[0]
