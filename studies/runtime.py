"""Executor specs (``"local"``, ``"serial"``, ``"dask:<address>"``), run stores and
output-folder checks shared by the studies, the TOML configs and the command line."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from .config_fields import ConfigError, Ctx

__all__ = ["parse_executor", "check_writable", "open_executor", "open_store"]


def open_store(store: Any):
    """A run store from a store object (returned as it is), a path (:class:`uq.SQLiteStore`,
    which creates the file and its folder) or None."""
    from foldq import uq

    if store is None or isinstance(store, uq.RunStore):
        return store
    return uq.SQLiteStore(store)


def parse_executor(value: Any, key: str = "executor", source: str = "foldq") -> str:
    """Check an executor spec (:func:`foldq.uq.executors.parse_executor`): ``"local"``,
    ``"local:<n>"``, ``"serial"`` or ``"dask:<address>"``.

    Returns the canonical spec text (a dask address gets its ``tcp://`` scheme); raises
    :class:`ConfigError` naming ``key`` otherwise.
    """
    from foldq.uq.executors import parse_executor as parse

    ctx = Ctx(source, Path.cwd())
    if not isinstance(value, str):
        raise ctx.error(key, "must be 'local', 'local:<n>', 'serial' or "
                             f"'dask:<scheduler address>', got {value!r}")
    try:
        return str(parse(value, key))
    except ValueError as exc:
        raise ctx.error(key, str(exc).removeprefix(f"{key}: ")) from None


def check_writable(path: Path | None, key: str, source: str = "foldq") -> None:
    """Fail early (ConfigError naming ``key``) if folder ``path`` cannot be created/written.

    Side-effect free: walks up to the first existing ancestor, which must be a writable
    folder (so a path under a regular file is rejected).
    """
    if path is None:
        return
    ctx = Ctx(source, Path.cwd())
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise ctx.error(key, f"{p} exists and is not a folder")
    anc = p
    while not anc.exists():
        anc = anc.parent
    if not anc.is_dir():
        raise ctx.error(key, f"cannot create {p}: {anc} is not a folder")
    if not os.access(anc, os.W_OK | os.X_OK):
        raise ctx.error(key, f"cannot write in {anc} (permission denied)")


@contextlib.contextmanager
def open_executor(spec: str) -> Iterator[Any]:
    """The executor object of a spec for :func:`uq.evaluate`, closed on exit.

    ``"local"`` gives None (a process pool per evaluation), ``"serial"`` and ``"local:<n>"``
    the spec itself, ``"dask:<address>"`` a ``distributed.Client`` (with a warning that the
    scheduler must be trusted), see :mod:`foldq.uq.executors`.
    """
    from foldq.uq import executors

    spec = parse_executor(spec)
    if not spec.startswith("dask:"):
        yield None if spec == "local" else spec
        return
    stack = contextlib.ExitStack()
    try:  # only the connection's errors are the config's (the study's own propagate)
        client = stack.enter_context(executors.open_executor(spec, "executor"))
    except ValueError as exc:
        raise ConfigError(" ".join(str(exc).split())) from exc
    with stack:
        yield client
