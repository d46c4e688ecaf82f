"""Checks of a run-store file before foldq writes to it (used by :class:`uq.SQLiteStore`).

A foldq run store is an SQLite file whose ``foldq_meta`` table says
``application = foldq.uq.store`` and ``schema_version = 1`` (and whose ``PRAGMA
application_id`` is :data:`APPLICATION_ID`). Before any write, :func:`inspect_file` checks

* the 16-byte SQLite header (a TOML file, a CSV or random bytes are refused),
* the size the header records against the file's size (a truncated copy is refused),
* the tables: an empty database becomes a store, a store of this schema is used, a store of
  the first foldq layout (one ``evaluations`` table, no ``foldq_meta``) is adopted, and
  anything else -- another application's database -- is refused *without writing to it*
  (no table added, journal mode left alone).

Every refusal is a :class:`StoreError` (a ``ValueError``) whose one-line message names the
file and the damage; a lock held by another process past the busy timeout and a full disk
are :class:`StoreUnavailable` (a ``RuntimeError``): the file is fine, the moment is not.
"""

from __future__ import annotations

import os
import sqlite3
import urllib.request
from pathlib import Path
from typing import Any

__all__ = [
    "APPLICATION",
    "APPLICATION_ID",
    "SCHEMA_VERSION",
    "StoreError",
    "StoreUnavailable",
    "check_header",
    "check_store_file",
    "numeric",
    "inspect_file",
    "translate",
]

APPLICATION = "foldq.uq.store"
APPLICATION_ID = 0x666F6C64  # b"fold"
SCHEMA_VERSION = 1
_MAGIC = b"SQLite format 3\x00"
_COLUMNS = {"key", "model_id", "params", "ok", "output", "error_type", "error_message",
            "duration", "created"}


class StoreError(ValueError):
    """The run-store file is not usable (not SQLite, damaged, foreign, newer schema)."""


class StoreUnavailable(RuntimeError):
    """The run store is fine but cannot be used now (locked by another process, disk full)."""


def check_header(path: Path) -> bool:
    """Check the SQLite header of an existing file; False if the file is absent or empty.

    Raises
    ------
    StoreError
        A folder, a file that is not SQLite, or one shorter than its header says.
    """
    if not path.exists():
        return False
    if path.is_dir():
        raise StoreError(f"{path}: is a folder, expected an SQLite run-store file")
    if not path.is_file():
        raise StoreError(f"{path}: not a regular file (a device, pipe or socket), expected an "
                         "SQLite run-store file")
    try:
        size = path.stat().st_size
        with open(path, "rb") as fh:
            head = fh.read(100)
    except OSError as exc:
        raise StoreError(f"{path}: cannot read the run store: {exc.strerror or exc}") from None
    if size == 0:
        return False
    if not head.startswith(_MAGIC):
        raise StoreError(f"{path}: not an SQLite database (starts with {head[:12]!r}); the "
                         "run store must be an SQLite file written by foldq")
    if len(head) < 100:
        raise StoreError(f"{path}: truncated SQLite file ({size} bytes, less than its "
                         "100-byte header)")
    page = int.from_bytes(head[16:18], "big")
    page = 65536 if page == 1 else page
    pages = int.from_bytes(head[28:32], "big")
    # the in-header page count is valid when the change counter matches version-valid-for
    if pages and head[24:28] == head[92:96] and size < pages * page:
        raise StoreError(f"{path}: truncated or damaged run store: {size} bytes, but its "
                         f"header records {pages} pages of {page} bytes")
    return True


def translate(path: Path, exc: sqlite3.Error, doing: str) -> Exception:
    """A one-line :class:`StoreError`/:class:`StoreUnavailable` for an sqlite3 error."""
    msg = " ".join(str(exc).split())
    low = msg.lower()
    if "locked" in low or "busy" in low:
        return StoreUnavailable(f"{path}: run store locked by another process past the busy "
                                f"timeout while {doing}; wait for it to finish or choose "
                                "another store")
    if "full" in low:
        return StoreUnavailable(f"{path}: cannot write the run store while {doing}: disk or "
                                "database full")
    if isinstance(exc, sqlite3.OperationalError) and ("readonly" in low or "unable" in low
                                                      or "i/o" in low):
        return StoreUnavailable(f"{path}: cannot use the run store while {doing}: {msg}")
    return StoreError(f"{path}: damaged run store ({msg}) while {doing}")


def _tables(conn: sqlite3.Connection) -> set[str]:
    rows = conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'").fetchall()
    return {r[0] for r in rows if not r[0].startswith("sqlite_")}


def _columns(conn: sqlite3.Connection, table: str) -> set[str]:
    return {r[1] for r in conn.execute(f"PRAGMA table_info({table})").fetchall()}


def inspect_file(path: Path, conn: sqlite3.Connection) -> str:
    """What the open database ``conn`` of ``path`` is: ``"new"``, ``"store"`` or ``"legacy"``.

    Reads only. Raises :class:`StoreError` for a foreign or newer database.
    """
    try:
        tables = _tables(conn)
        app_id = conn.execute("PRAGMA application_id").fetchone()[0]
        if not tables:
            if app_id not in (0, APPLICATION_ID):
                raise StoreError(f"{path}: SQLite database of another application "
                                 f"(application_id {app_id:#x}); not a foldq run store")
            return "new"
        if "foldq_meta" in tables:
            meta = dict(conn.execute("SELECT key, value FROM foldq_meta").fetchall())
            if meta.get("application") != APPLICATION:
                raise StoreError(f"{path}: foldq_meta table does not name {APPLICATION!r}; "
                                 "not a foldq run store")
            version = meta.get("schema_version", "")
            if not version.isdigit():
                raise StoreError(f"{path}: damaged run store: schema_version {version!r}")
            if int(version) > SCHEMA_VERSION:
                raise StoreError(f"{path}: run store of schema version {version}, newer than "
                                 f"this foldq reads ({SCHEMA_VERSION}); upgrade foldq")
            if "evaluations" not in tables or not _COLUMNS <= _columns(conn, "evaluations"):
                raise StoreError(f"{path}: damaged run store: table 'evaluations' missing or "
                                 "lacking columns")
            return "store"
        if (tables == {"evaluations"} and app_id in (0, APPLICATION_ID)
                and _columns(conn, "evaluations") == _COLUMNS):
            return "legacy"
    except sqlite3.Error as exc:
        raise translate(path, exc, "opening it") from None
    shown = ", ".join(sorted(tables)[:5]) + (", ..." if len(tables) > 5 else "")
    raise StoreError(f"{path}: not a foldq run store: an SQLite database of another "
                     f"application (tables {shown}); foldq leaves it unchanged, choose another "
                     "store file")


def numeric(v: Any) -> bool:
    """True for a number or a list of numbers (a stored output)."""
    if isinstance(v, bool):
        return False
    if isinstance(v, int | float):
        return True
    return isinstance(v, list) and all(isinstance(x, int | float) and not isinstance(x, bool)
                                       for x in v)


def check_store_file(path: str | os.PathLike[str], timeout: float = 5.0) -> None:
    """Check that ``path`` is absent, empty or a usable foldq run store, changing nothing.

    Raises :class:`StoreError` (one line naming the file and the damage) otherwise; used
    before a study starts computing. Reads the whole file (``PRAGMA quick_check``: measured
    0.12 s for a 100,000-record, 32 MB store), so damaged pages are found before anything
    is written to it.
    """
    p = Path(path)
    if not check_header(p):
        return
    try:
        uri = "file:" + urllib.request.pathname2url(str(p.resolve())) + "?mode=ro"
        conn = sqlite3.connect(uri, uri=True, timeout=timeout)
    except sqlite3.Error as exc:
        raise translate(p, exc, "opening it") from None
    try:
        inspect_file(p, conn)
        try:
            result = str(conn.execute("PRAGMA quick_check(1)").fetchone()[0])
        except sqlite3.Error as exc:
            raise translate(p, exc, "checking it") from None
        if result != "ok":
            raise StoreError(f"{p}: damaged run store: quick_check: "
                             f"{' '.join(result.split())[:200]}")
    finally:
        conn.close()
