"""Provenance block attached to every file foldq writes, and the one model identity.

:func:`model_store_id` is the identity of the fold model used by **both** the run store (keys
of stored FE evaluations) and the report cache (:mod:`studies.report.cache`): the model's
version tag plus a SHA-256 over every ``model/*.py`` source file. Any edit of the model
package gives new keys, so neither the store nor the cache can return numbers of older code.
"""

from __future__ import annotations

import datetime as _dt
import functools
import hashlib
import platform
import subprocess
from importlib import metadata
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MODEL_DIR = ROOT / "model"
PACKAGES = ("numpy", "scipy", "scikit-fem", "SALib", "chaospy", "pandas", "matplotlib")
#: Folders whose changes do not make the checkout "dirty" (outputs, not code).
OUTPUT_DIRS = ("results",)


def model_sources() -> list[Path]:
    """The files of the model identity: every ``model/*.py``, sorted."""
    return sorted(MODEL_DIR.glob("*.py"))


@functools.cache
def _model_hash() -> str:
    h = hashlib.sha256()
    for p in model_sources():
        h.update(p.name.encode())
        h.update(hashlib.sha256(p.read_bytes()).digest())
    return h.hexdigest()[:12]


def model_store_id(tag: str = "") -> str:
    """Identity of the fold model: ``<model_version>+<hash of model/*.py>[:tag]``.

    A stored evaluation (run store) or a cached study (report cache) is reused only while the
    code that computed it is unchanged.
    """
    from foldq.model import model_version

    return f"{model_version()}+{_model_hash()}" + (f":{tag}" if tag else "")


def _git(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=10, check=False)


@functools.cache
def code_version() -> str:
    """``git describe`` of the checkout, ``-dirty`` when *code* differs from the commit.

    Changes under :data:`OUTPUT_DIRS` (``results/``, which the report itself rewrites) do not
    count, so a clean clone's report is stamped with the clean commit. Cached per process:
    every file of one run carries the same stamp. Outside a git checkout: the package version.
    """
    try:
        d = _git("describe", "--always", "--tags")
        if d.returncode != 0:
            raise OSError(d.stderr)
        excl = [f":(exclude){x}" for x in OUTPUT_DIRS]
        dirty = _git("diff", "--quiet", "HEAD", "--", ".", *excl).returncode != 0
        return d.stdout.strip() + ("-dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return metadata.version("foldq")


def package_versions() -> dict:
    out = {}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def provenance(config: dict | None = None, seed: int | None = None) -> dict:
    """Config, seed, code and package versions, machine and time of a result."""
    return {
        "config": config or {},
        "seed": seed,
        "code_version": code_version(),
        "foldq_version": metadata.version("foldq"),
        "packages": package_versions(),
        "python": platform.python_version(),
        "machine": platform.machine(),
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
    }
