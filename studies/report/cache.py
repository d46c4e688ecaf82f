"""The report's study cache: a study's *result object* pickled under a content key.

``key(section, config, files)`` is a SHA-256 over

* :func:`studies.provenance.model_store_id` (the same model identity as the run store: the
  model's version tag and a hash of every ``model/*.py``),
* the sources of the study's own modules (``studies/<name>.py``) and of ``uq/*.py`` when
  the study uses the UQ engine,
* the study configuration (``repr`` of the frozen config without executor / store / output
  fields), extra input files (e.g. the measured CSV) and the versions of numpy, scipy and
  scikit-fem.

``load`` returns the stored object only when the key matches; ``save`` writes atomically.
The cache lives beside the run store (``<store folder>/report-cache/``), never in
``results/``: a clean clone has no cache, so its first report is a cold run.
"""

from __future__ import annotations

import dataclasses
import hashlib
import logging
import os
import pickle
import tempfile

try:  # dill pickles closures (the discrepancy candidates' predictors); SALib installs it
    import dill as _pickler
except ImportError:  # pragma: no cover - plain pickle then; unpicklable results are not cached
    _pickler = pickle
from importlib import metadata
from pathlib import Path
from typing import Any

from ..provenance import ROOT, model_store_id

__all__ = ["STUDY_SOURCES", "key", "load", "save"]

log = logging.getLogger(__name__)

#: Source files (relative to the checkout) whose content enters each section's key, beside
#: the model identity.
STUDY_SOURCES = {
    "paper": ("studies/paper.py", "studies/paper_settings.py", "studies/paper_solves.py",
              "studies/paper_tables.py", "studies/calibrate.py", "studies/data.py"),
    "discrepancy": ("studies/discrepancy.py", "studies/measured.py", "studies/mechanism_fe.py",
                    "studies/data.py", "uq/*.py", "uq/*/*.py"),
    "bench": ("studies/bench_model.py",),
    "dependence": ("studies/dependence.py", "uq/*.py", "uq/*/*.py"),
}
_PACKAGES = ("numpy", "scipy", "scikit-fem")
_SKIP = ("executor", "store", "out", "progress")


def _config_text(config: Any) -> str:
    if dataclasses.is_dataclass(config):
        d = {f.name: getattr(config, f.name) for f in dataclasses.fields(config)
             if f.name not in _SKIP}
        return repr(sorted(d.items()))
    return repr(config)


def key(section: str, config: Any, files: tuple[Path, ...] = ()) -> str:
    """The cache key of ``section`` run with ``config`` (64 hex digits)."""
    h = hashlib.sha256(model_store_id().encode())
    paths = sorted({p for g in STUDY_SOURCES[section] for p in ROOT.glob(g)})
    for p in (*paths, *files):
        h.update(str(p.name).encode())
        h.update(hashlib.sha256(Path(p).read_bytes()).digest())
    h.update(_config_text(config).encode())
    for pkg in _PACKAGES:
        try:
            h.update(f"{pkg}={metadata.version(pkg)}".encode())
        except metadata.PackageNotFoundError:
            h.update(f"{pkg}=none".encode())
    return h.hexdigest()


def _file(folder: Path, section: str) -> Path:
    return Path(folder) / f"{section}.pickle"


def load(folder: Path | None, section: str, k: str) -> Any | None:
    """The cached result of ``section`` if its key is ``k``, else None."""
    if folder is None or not _file(folder, section).is_file():
        return None
    try:
        with open(_file(folder, section), "rb") as fh:
            stored_key, result = _pickler.load(fh)
    except Exception as err:  # noqa: BLE001 - a broken cache file is a cache miss
        log.warning("report cache %s unreadable (%s): recomputing", section, err)
        return None
    return result if stored_key == k else None


def save(folder: Path | None, section: str, k: str, result: Any) -> None:
    """Store ``result`` under key ``k`` (atomic replace; a failure only logs a warning)."""
    if folder is None:
        return
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{section}-")
        with os.fdopen(fd, "wb") as fh:
            _pickler.dump((k, result), fh, protocol=pickle.HIGHEST_PROTOCOL)
        os.replace(tmp, _file(folder, section))
    except Exception as err:  # noqa: BLE001 - the report goes on without a cache
        log.warning("report cache %s not saved: %s", section, err)


def dumps(result: Any) -> bytes:
    """``result`` as bytes with the cache's pickler (closures too): to pass a study's result
    from a worker process, whose own pickling cannot send closures."""
    return _pickler.dumps(result, protocol=pickle.HIGHEST_PROTOCOL)


def loads(data: bytes) -> Any:
    """Inverse of :func:`dumps`."""
    return _pickler.loads(data)
