"""Layout rules of the code base (issue 9): small modules, short functions, clean layering.

Every rule is measured from the source text, so a change that breaks one fails here and in
``make lint``.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("model", "uq", "studies")
MAX_MODULE_LINES = 600
MAX_FUNCTION_LINES = 80
# modules that are mostly data (tables of the paper's numbers), exempt from the module size rule
DATA_MODULES = {"studies/data.py"}


def _sources() -> list[Path]:
    return sorted(p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py"))


def _rel(p: Path) -> str:
    return p.relative_to(ROOT).as_posix()


def _body_lines(fn: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    body = fn.body
    first = body[0]
    is_doc = isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant)
    start = body[1].lineno if is_doc and len(body) > 1 else first.lineno
    return fn.end_lineno - start + 1


def test_rules_see_the_sources():
    # the rules below would pass vacuously on an empty list
    names = {_rel(p) for p in _sources()}
    assert {"model/__init__.py", "uq/__init__.py", "studies/cli.py"} <= names


@pytest.mark.parametrize("path", _sources(), ids=_rel)
def test_module_and_function_size(path):
    text = path.read_text()
    if _rel(path) not in DATA_MODULES:
        assert len(text.splitlines()) <= MAX_MODULE_LINES, f"{_rel(path)} over {MAX_MODULE_LINES}"
    long = [
        f"{n.name} ({_body_lines(n)} lines)"
        for n in ast.walk(ast.parse(text))
        if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)
        and _body_lines(n) > MAX_FUNCTION_LINES
    ]
    assert not long, f"{_rel(path)}: function bodies over {MAX_FUNCTION_LINES} lines: {long}"


def test_uq_knows_nothing_of_hinges():
    hits = [
        f"{_rel(p)}:{i}"
        for p in (ROOT / "uq").rglob("*.py")
        for i, line in enumerate(p.read_text().splitlines(), 1)
        if re.search(r"h_gel|h_pdms|angle_deg|hinge_width", line)
    ]
    assert not hits, hits


def test_model_and_uq_never_import_each_other():
    pat = {"model": re.compile(r"^\s*(from|import) foldq(\.uq|\s+import\s+uq)", re.M),
           "uq": re.compile(r"^\s*(from|import) foldq(\.model|\s+import\s+model)", re.M)}
    for pkg, rx in pat.items():
        bad = [_rel(p) for p in (ROOT / pkg).rglob("*.py") if rx.search(p.read_text())]
        assert not bad, f"{pkg}/ imports the other package: {bad}"


def test_no_private_imports_across_modules():
    bad = []
    for p in _sources():
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.ImportFrom):
                bad += [f"{_rel(p)}: from {node.module} import {a.name}"
                        for a in node.names if a.name.startswith("_") and a.name != "__version__"]
    assert not bad, bad


def test_no_bare_top_level_imports():
    # the packages install as foldq.model / foldq.uq / foldq.studies; a bare ``import model``
    # would pick up whatever model.py stands in the working directory
    rx = re.compile(r"^\s*(from|import) (model|uq|studies)\b", re.M)
    bad = [_rel(p) for p in _sources() + sorted((ROOT / "tests").glob("*.py"))
           if rx.search(p.read_text())]
    assert not bad, bad


def test_own_model_py_does_not_shadow_foldq(tmp_path):
    import subprocess
    import sys

    for name in ("model", "uq", "studies"):
        (tmp_path / f"{name}.py").write_text("raise SystemExit('the user module was imported')\n")
    code = ("from foldq import model, uq, studies; import foldq.studies.cli; "
            "print(model.__file__); print(uq.__file__)")
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert str(tmp_path) not in out.stdout
    assert out.stdout.splitlines()[0].endswith("model/__init__.py")
