"""How studies write result files: atomically, inside their folder, spreadsheet-safe.

Every result file (CSV, JSON, text, figure) goes through :func:`write_bytes`: the content is
written to a temporary file in the same folder, flushed and ``fsync``-ed, then renamed over
the target with :func:`os.replace`. A full disk or a killed process therefore leaves the
previous file (or none), never a truncated one, and the temporary file is removed.

A rename replaces a directory entry: a symbolic link planted at a result's name is replaced
by the new file, never written through. A result whose folder resolves outside ``root`` (a
planted link to a folder elsewhere) is refused with :class:`OutputError`.

CSV cells that a spreadsheet would run as a formula (text starting with ``=``, ``+``, ``-``,
``@``, tab or carriage return that is not a number) are written with a leading ``'``
(:func:`escape_cell`, the OWASP recommendation). :func:`jsonable` is the one converter of
results to strict JSON used by every writer and by ``--json``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import math
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path, PurePath
from typing import Any

import numpy as np
import pandas as pd

__all__ = [
    "OutputError",
    "kept_timings",
    "jsonable",
    "dumps_json",
    "write_bytes",
    "write_text",
    "write_json",
    "write_csv",
    "read_csv",
    "PROVENANCE_PREFIX",
    "save_figure",
    "escape_cell",
    "escape_frame",
]

_FORMULA_START = ("=", "+", "-", "@", "\t", "\r")


class OutputError(ValueError):
    """A result file cannot be written where asked (outside its folder, not a file)."""


def jsonable(o: Any) -> Any:
    """A plain-JSON copy of ``o``: dicts, lists, str, int, float, bool, None.

    numpy arrays and scalars become lists and Python numbers, paths strings, NaN and
    infinities ``None`` (strict JSON), dataclasses their ``to_dict()`` (or fields), sets
    sorted lists, pandas objects their records; anything else its ``str``.
    """
    if o is None or isinstance(o, bool | str):
        return o
    if isinstance(o, int):
        return int(o)
    if isinstance(o, float):
        return o if math.isfinite(o) else None
    if isinstance(o, np.generic):
        return jsonable(o.item())
    if isinstance(o, Mapping):
        return {str(k): jsonable(v) for k, v in o.items()}
    if isinstance(o, list | tuple):
        return [jsonable(v) for v in o]
    if isinstance(o, set | frozenset):
        return sorted((jsonable(v) for v in o), key=repr)
    if isinstance(o, np.ndarray):
        return jsonable(o.tolist())
    if isinstance(o, PurePath):
        return str(o)
    if isinstance(o, pd.DataFrame):
        return jsonable(o.to_dict(orient="records"))
    if isinstance(o, pd.Series):
        return jsonable(o.to_dict())
    if callable(getattr(o, "to_dict", None)) and not isinstance(o, type):
        return jsonable(o.to_dict())
    if dataclasses.is_dataclass(o) and not isinstance(o, type):
        return {f.name: jsonable(getattr(o, f.name)) for f in dataclasses.fields(o)}
    return str(o)


def dumps_json(obj: Any, indent: int | None = 2) -> str:
    """Strict JSON text of :func:`jsonable` ``(obj)`` (ending with a newline when indented)."""
    text = json.dumps(jsonable(obj), indent=indent, allow_nan=False)
    return text + "\n" if indent is not None else text


def _check_inside(path: Path, root: Path | None) -> None:
    if path.is_symlink() and path.is_dir():
        raise OutputError(f"{path}: is a link to a folder, expected a result file")
    if path.exists() and path.is_dir() and not path.is_symlink():
        raise OutputError(f"{path}: is a folder, expected a result file")
    if root is None:
        return
    parent, top = path.parent.resolve(), Path(root).resolve()
    if parent != top and top not in parent.parents:
        raise OutputError(f"{path}: its folder resolves to {parent}, outside the output folder "
                          f"{top} (a planted symbolic link?); nothing written")


def write_bytes(path: str | os.PathLike[str], data: bytes, root: str | os.PathLike[str] | None
                = None, mode: int = 0o644) -> Path:
    """Write ``data`` to ``path`` atomically (temp file in the same folder, fsync, rename).

    Parameters
    ----------
    path : path-like
        The result file; its folder is created if missing.
    data : bytes
    root : path-like, optional
        The output folder: ``path`` must resolve inside it (see module docstring).
    mode : int
        Permission bits of the new file (before the umask).

    Raises
    ------
    OutputError
        ``path`` is a folder or lies outside ``root``.
    OSError
        The write failed (e.g. disk full); the previous file is unchanged.
    """
    path = Path(path)
    _check_inside(path, None if root is None else Path(root))
    path.parent.mkdir(parents=True, exist_ok=True)
    _check_inside(path, None if root is None else Path(root))
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, mode & ~umask)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    with contextlib.suppress(OSError):  # make the rename itself durable
        dfd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    return path


def write_text(path: str | os.PathLike[str], text: str, root: str | os.PathLike[str] | None
               = None) -> Path:
    """:func:`write_bytes` of UTF-8 text."""
    return write_bytes(path, text.encode("utf-8"), root)


def write_json(path: str | os.PathLike[str], obj: Any, root: str | os.PathLike[str] | None
               = None, indent: int | None = 2) -> Path:
    """:func:`write_bytes` of :func:`dumps_json` ``(obj)``."""
    return write_text(path, dumps_json(obj, indent), root)


def kept_timings(path: str | os.PathLike[str], kind: str | None, entry: dict,
                 key: str = "timings") -> dict:
    """The ``key`` block (``{"cold": ..., "warm": ..., "partial": ...}``) of the JSON file
    ``path`` (the summary about to be replaced) with ``entry`` as this run's ``kind``.

    A warm run (nothing computed: everything from the run store or cache) never replaces
    the timing of a cold run (everything computed), and the other way round, as in
    ``results/report_timing.json``; ``kind`` None is recorded as ``"partial"``.
    """
    try:
        old = json.loads(Path(path).read_text()).get(key) or {}
    except (OSError, ValueError, AttributeError):
        old = {}
    kept = {k: v for k, v in old.items() if k in ("cold", "warm", "partial")} \
        if isinstance(old, dict) else {}
    kept[kind or "partial"] = entry
    return kept


def _is_number(text: str) -> bool:
    try:
        float(text.strip())
    except ValueError:
        return False
    return bool(text.strip()) and text.strip() == text


def escape_cell(v: Any) -> Any:
    """``v`` with a leading ``'`` if a spreadsheet would read it as a formula."""
    if isinstance(v, str) and v.startswith(_FORMULA_START) and not _is_number(v):
        return "'" + v
    return v


def escape_frame(df: pd.DataFrame) -> pd.DataFrame:
    """A copy of ``df`` whose text cells, index and column labels are :func:`escape_cell`-ed."""
    out = df.copy()
    for c in out.columns:
        if out[c].dtype == object or pd.api.types.is_string_dtype(out[c]):
            out[c] = out[c].map(escape_cell)
    out.columns = [escape_cell(c) for c in out.columns]
    if out.index.dtype == object:
        out.index = out.index.map(escape_cell)
    return out


#: First line of a CSV that carries its provenance (config, code version, packages) as JSON.
PROVENANCE_PREFIX = "# provenance: "


def write_csv(df: pd.DataFrame, path: str | os.PathLike[str],
              root: str | os.PathLike[str] | None = None, provenance: Any = None,
              **to_csv: Any) -> Path:
    """Write ``df`` as CSV atomically, cells escaped against formula injection.

    ``provenance`` (JSON-able), if given, is written first as one ``# provenance: {...}``
    line (:func:`read_csv` skips it). ``to_csv`` are passed to
    :meth:`pandas.DataFrame.to_csv` (e.g. ``index=False``).
    """
    text = escape_frame(df).to_csv(**to_csv)
    if provenance is not None:
        text = f"{PROVENANCE_PREFIX}{dumps_json(provenance, indent=None)}\n{text}"
    return write_text(path, text, root)


def read_csv(path: str | os.PathLike[str], **read: Any) -> pd.DataFrame:
    """A CSV written by :func:`write_csv`, its provenance line (if any) skipped."""
    with open(path, encoding="utf-8") as fh:
        skip = 1 if fh.readline().startswith(PROVENANCE_PREFIX) else 0
    return pd.read_csv(path, skiprows=skip, **read)


def save_figure(fig: Any, path: str | os.PathLike[str] | Any,
                root: str | os.PathLike[str] | None = None, **savefig: Any) -> Path | None:
    """``fig.savefig`` into memory, then :func:`write_bytes` (format from the suffix).

    ``path`` may also be a binary file object (the report embeds figures from memory): the
    figure is written to it as PNG (or ``format``) and ``None`` is returned.
    """
    if hasattr(path, "write"):
        fig.savefig(path, format=savefig.pop("format", "png"), **savefig)
        return None
    path = Path(path)
    buf = io.BytesIO()
    fig.savefig(buf, format=savefig.pop("format", path.suffix.lstrip(".") or "png"), **savefig)
    return write_bytes(path, buf.getvalue(), root)
