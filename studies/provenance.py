"""Provenance block attached to every file in ``results/``."""

from __future__ import annotations

import datetime as _dt
import platform
import subprocess
from importlib import metadata
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("numpy", "scipy", "scikit-fem", "SALib", "chaospy", "pandas", "matplotlib")


#: The model files that decide ``model.fold_angle``'s numbers (not the 3D or path extensions).
FOLD_SOURCES = ("fold.py", "params.py", "spec.py", "geometry.py", "materials.py", "mechanics.py",
                "mesh.py", "solver.py", "mechanisms.py")


def model_store_id(tag: str = "") -> str:
    """Run-store identity of the fold model: version tag plus a hash of its source files.

    A stored evaluation is reused only while the code that computed it is unchanged.
    """
    import hashlib

    from foldq.model import model_version

    h = hashlib.sha256()
    for name in FOLD_SOURCES:
        h.update((ROOT / "model" / name).read_bytes())
    return f"{model_version()}+{h.hexdigest()[:12]}" + (f":{tag}" if tag else "")


def code_version() -> str:
    """``git describe`` of the checkout (with ``-dirty``), or the package version."""
    try:
        out = subprocess.run(
            ["git", "describe", "--always", "--dirty", "--tags"],
            cwd=ROOT, capture_output=True, text=True, timeout=10, check=True,
        )
        return out.stdout.strip()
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
