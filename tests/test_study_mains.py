"""``python -m foldq.studies.<module>`` writes under the working directory, never into the
checkout's shipped ``results/`` unless asked (``--out results``, as ``make bench`` does)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from foldq.studies.paths import PACKAGE_DIR

ROOT = PACKAGE_DIR.parent
RESULTS = ROOT / "results"
#: Modules run as ``python -m`` and the file each writes.
MAINS = {"bench_model": "bench_model.json", "bench_felupe": "bench_felupe.json",
         "bench_mesh": "mesh_convergence.json", "bench_limits": "timoshenko_limit.json",
         "bench_uq": "bench_uq.json", "hypotheses": "paper/hypotheses.csv"}
#: studies.budget only *reads* the shipped bench_model.json (solve-time estimates).
EXEMPT = {"budget.py"}


def _snapshot() -> dict[str, int]:
    return {str(p): p.stat().st_mtime_ns for p in RESULTS.rglob("*") if p.is_file()}


def _run(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    return subprocess.run([sys.executable, *args], cwd=cwd, capture_output=True, text=True,
                          timeout=600, env=env, check=False)


def test_bench_main_writes_under_the_working_directory(tmp_path):
    before = _snapshot()
    r = _run(["-m", "foldq.studies.bench_limits"], tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    assert (tmp_path / "foldq-results" / "timoshenko_limit.json").is_file()
    assert _snapshot() == before  # nothing in the checkout's results/ changed
    r = _run(["-m", "foldq.studies.bench_limits", "--out", "elsewhere"], tmp_path)
    assert r.returncode == 0 and (tmp_path / "elsewhere" / "timoshenko_limit.json").is_file()


@pytest.mark.parametrize("module", sorted(MAINS))
def test_bench_main_help_names_the_working_directory_default(module, tmp_path):
    r = _run(["-m", f"foldq.studies.{module}", "--help"], tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "--out" in r.stdout and "./foldq-results" in r.stdout
    assert not any(tmp_path.iterdir())  # --help writes nothing


def test_no_study_module_defaults_to_the_checkout_results():
    pat = re.compile(r"""(parent\s*/\s*|ROOT\s*/\s*)["']results["']""")
    bad = [p.name for p in PACKAGE_DIR.glob("*.py")
           if p.name not in EXEMPT and pat.search(p.read_text())]
    assert not bad, f"modules with a default path into the checkout's results/: {bad}"


def test_make_bench_passes_out_results():
    mk = (ROOT / "Makefile").read_text()
    for module in MAINS:
        for line in mk.splitlines():
            if f"foldq.studies.{module}" in line:
                assert "--out results" in line, line


def test_paper_main_stage_lines_by_default_and_quiet(tmp_path):
    """The paper study shows its stages (calibrations, 3D, settings) unless --quiet."""
    args = ["-m", "foldq.studies.paper", "--smoke", "--store", "runs.sqlite", "--out", "p"]
    r = _run(args, tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    assert re.search(r"paper: hinge-width calibration: \d+ evaluations", r.stderr)
    assert re.search(r"paper: 4 settings, \d+ solves computed, 0 from the run store", r.stderr)
    assert (tmp_path / "p" / "effects.csv").is_file()
    q = _run([*args, "--quiet"], tmp_path)  # warm: every point from the store
    assert q.returncode == 0, q.stderr[-2000:]
    assert q.stdout == "" and q.stderr == ""


def test_report_gives_the_paper_study_its_progress(tmp_path):
    from dataclasses import replace

    from foldq.studies.report import ReportConfig, runner

    cfg = ReportConfig(results=tmp_path, store=tmp_path / "s.sqlite")
    assert runner.paper_config(cfg).progress
    assert runner.paper_config(cfg).store == cfg.store
    assert not runner.paper_config(replace(cfg, quiet=True)).progress
