"""Run stores: each model evaluation saved once, keyed by model identity and inputs.

A record is keyed by ``sha256(model_id + "\\n" + canonical_json(params))``.

* ``model_id`` names the model *and its version* (e.g. ``"fold_angle@0.3.1+mesh=fine"``):
  change it whenever the model's results may change, and old records are no longer hit.
* :func:`canonical_json` writes the parameter dict with sorted keys, numpy scalars turned into
  Python numbers and every float written by ``repr`` (the shortest string that round-trips to
  the same float64). Floats are deliberately *not* rounded: rounding would let two different
  inputs share one stored output, and results would then depend on which ran first.

Two backends share one interface (:class:`RunStore`): :class:`SQLiteStore` (a file, safe for
several processes at once: WAL journal, busy timeout, one short transaction per record) and
:class:`MemoryStore` (a dict, for tests and throw-away studies).

Outputs are stored as JSON (``repr`` round-trip: bitwise identical to the computed one).
Failed evaluations are stored with the exception type and message, so a deterministic
failure is not recomputed on every rerun (``evaluate(..., retry_failed=True)`` does).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import sqlite3
import threading
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .storefile import (
    APPLICATION,
    APPLICATION_ID,
    SCHEMA_VERSION,
    StoreError,
    StoreUnavailable,
    check_header,
    check_store_file,
    inspect_file,
    numeric,
    translate,
)

logger = logging.getLogger(__name__)

__all__ = [
    "Record",
    "StoreStats",
    "RunStore",
    "MemoryStore",
    "SQLiteStore",
    "StoreError",
    "StoreUnavailable",
    "check_store_file",
    "canonical_json",
    "record_key",
]

Output = float | list[float]


def _canonical(value: Any) -> Any:
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value)  # json writes floats with repr(): exact and deterministic
    if isinstance(value, str) or value is None:
        return value
    if isinstance(value, Mapping):
        return {str(k): _canonical(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_canonical(v) for v in (value.tolist() if isinstance(value, np.ndarray) else value)]
    raise TypeError(
        f"cannot key a parameter of type {type(value).__name__}; use numbers, strings, "
        "booleans, None, or lists/dicts of these"
    )


def canonical_json(params: Mapping[str, Any]) -> str:
    """Deterministic JSON text of a parameter dict (sorted keys, floats by ``repr``).

    ``1`` (int) and ``1.0`` (float) give different texts, as they may give different results.
    """
    return json.dumps(_canonical(dict(params)), sort_keys=True, separators=(",", ":"))


def record_key(model_id: str, params: Mapping[str, Any]) -> str:
    """The store key: hex SHA-256 of ``model_id`` and :func:`canonical_json` of ``params``."""
    if not isinstance(model_id, str) or not model_id:
        raise ValueError(f"model_id must be a non-empty string, got {model_id!r}")
    text = model_id + "\n" + canonical_json(params)
    return hashlib.sha256(text.encode()).hexdigest()


def _jsonable_params(params: Mapping[str, Any]) -> dict[str, Any]:
    out = {}
    for k, v in params.items():
        if isinstance(v, np.generic):
            v = v.item()
        elif isinstance(v, np.ndarray):
            v = v.tolist()
        out[str(k)] = v
    return out


@dataclass(frozen=True)
class Record:
    """One stored evaluation.

    Attributes
    ----------
    key : str
    model_id : str
    params : dict
        The model's keyword arguments.
    ok : bool
        False for an evaluation that raised.
    output : float, list of float or None
        The model output (None when failed).
    error_type, error_message : str or None
        Exception class name and message of a failed evaluation.
    duration : float
        Wall time of the evaluation, s.
    created : float
        Unix time when stored.
    """

    key: str
    model_id: str
    params: dict[str, Any]
    ok: bool
    output: Output | None = None
    error_type: str | None = None
    error_message: str | None = None
    duration: float = 0.0
    created: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable content."""
        return {
            "key": self.key,
            "model_id": self.model_id,
            "params": self.params,
            "ok": self.ok,
            "output": self.output,
            "error_type": self.error_type,
            "error_message": self.error_message,
            "duration": self.duration,
            "created": self.created,
        }


@dataclass(frozen=True)
class StoreStats:
    """Counts of stored evaluations: ``per_model`` maps model_id -> (n_ok, n_failed)."""

    per_model: dict[str, tuple[int, int]]

    @property
    def n_ok(self) -> int:
        return sum(v[0] for v in self.per_model.values())

    @property
    def n_failed(self) -> int:
        return sum(v[1] for v in self.per_model.values())

    @property
    def n_total(self) -> int:
        return self.n_ok + self.n_failed

    def to_frame(self) -> pd.DataFrame:
        """One row per model: n_ok, n_failed, n_total."""
        rows = [
            {"model_id": m, "n_ok": ok, "n_failed": bad, "n_total": ok + bad}
            for m, (ok, bad) in sorted(self.per_model.items())
        ]
        return pd.DataFrame(rows, columns=["model_id", "n_ok", "n_failed", "n_total"]).set_index(
            "model_id"
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable content."""
        return {
            "n_ok": self.n_ok,
            "n_failed": self.n_failed,
            "per_model": {m: {"n_ok": a, "n_failed": b} for m, (a, b) in self.per_model.items()},
        }


def _clean_output(output: Any) -> Output:
    if isinstance(output, (list, tuple, np.ndarray)):
        return [float(v) for v in np.asarray(output, dtype=float).ravel()]
    return float(output)


class RunStore:
    """Interface of the run stores (subclasses implement ``_read``, ``_write``, ``stats``)."""

    def make_record(
        self,
        model_id: str,
        params: Mapping[str, Any],
        *,
        output: Any = None,
        error_type: str | None = None,
        error_message: str | None = None,
        duration: float = 0.0,
    ) -> Record:
        """Build (but do not store) a :class:`Record`; ``ok`` iff no ``error_type`` is given."""
        ok = error_type is None
        return Record(
            key=record_key(model_id, params),
            model_id=model_id,
            params=_jsonable_params(params),
            ok=ok,
            output=_clean_output(output) if ok else None,
            error_type=error_type,
            error_message=None if ok else str(error_message),
            duration=float(duration),
            created=time.time(),
        )

    def put(
        self,
        model_id: str,
        params: Mapping[str, Any],
        *,
        output: Any = None,
        error_type: str | None = None,
        error_message: str | None = None,
        duration: float = 0.0,
    ) -> Record:
        """Store one evaluation (committed before returning) and return its record.

        Give ``output`` for a success, or ``error_type`` and ``error_message`` for a
        failure. An existing record with the same key is replaced.
        """
        rec = self.make_record(
            model_id,
            params,
            output=output,
            error_type=error_type,
            error_message=error_message,
            duration=duration,
        )
        self._write([rec])
        return rec

    def get(self, model_id: str, params: Mapping[str, Any]) -> Record | None:
        """The stored record for ``(model_id, params)``, or None."""
        return self.get_many(model_id, [params])[0]

    def get_many(
        self, model_id: str, params_list: Sequence[Mapping[str, Any]]
    ) -> list[Record | None]:
        """Stored records for many parameter dicts (None where absent), in input order."""
        keys = [record_key(model_id, p) for p in params_list]
        found = self._read(sorted(set(keys)))
        return [found.get(k) for k in keys]

    def __contains__(self, item: tuple[str, Mapping[str, Any]]) -> bool:
        model_id, params = item
        return self.get(model_id, params) is not None

    def records(self, model_id: str | None = None) -> list[Record]:
        """All stored records (of one model if ``model_id`` is given)."""
        raise NotImplementedError

    def forget_failures(self, model_id: str | None = None) -> int:
        """Delete the failed records (of one model if given) so they are recomputed.

        Returns the number deleted. Successes are never touched.
        """
        raise NotImplementedError

    def stats(self) -> StoreStats:
        """Counts of ok and failed records per model."""
        per: dict[str, list[int]] = {}
        for r in self.records():
            per.setdefault(r.model_id, [0, 0])[0 if r.ok else 1] += 1
        return StoreStats({k: (v[0], v[1]) for k, v in per.items()})

    def __len__(self) -> int:
        return self.stats().n_total

    def to_frame(self, model_id: str | None = None) -> pd.DataFrame:
        """All records as a table, parameters expanded into columns."""
        recs = self.records(model_id)
        rows = []
        for r in recs:
            row = {k: v for k, v in r.to_dict().items() if k != "params"}
            row.update({f"param:{k}": v for k, v in r.params.items()})
            rows.append(row)
        return pd.DataFrame(rows)

    def close(self) -> None:
        """Release resources (no-op by default)."""

    def __enter__(self) -> RunStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _read(self, keys: list[str]) -> dict[str, Record]:  # pragma: no cover - abstract
        raise NotImplementedError

    def _write(self, records: list[Record]) -> None:  # pragma: no cover - abstract
        raise NotImplementedError


class MemoryStore(RunStore):
    """A run store in a dict (same interface as :class:`SQLiteStore`, nothing persisted)."""

    def __init__(self) -> None:
        self._data: dict[str, Record] = {}
        self._lock = threading.Lock()

    def _read(self, keys: list[str]) -> dict[str, Record]:
        with self._lock:
            return {k: self._data[k] for k in keys if k in self._data}

    def _write(self, records: list[Record]) -> None:
        with self._lock:
            for r in records:
                self._data[r.key] = r

    def records(self, model_id: str | None = None) -> list[Record]:
        with self._lock:
            recs = list(self._data.values())
        return [r for r in recs if model_id is None or r.model_id == model_id]

    def forget_failures(self, model_id: str | None = None) -> int:
        with self._lock:
            bad = [k for k, r in self._data.items()
                   if not r.ok and (model_id is None or r.model_id == model_id)]
            for k in bad:
                del self._data[k]
        return len(bad)

    def __repr__(self) -> str:
        return f"MemoryStore(n={len(self._data)})"


_SCHEMA = """
CREATE TABLE IF NOT EXISTS evaluations (
    key TEXT PRIMARY KEY,
    model_id TEXT NOT NULL,
    params TEXT NOT NULL,
    ok INTEGER NOT NULL,
    output TEXT,
    error_type TEXT,
    error_message TEXT,
    duration REAL NOT NULL,
    created REAL NOT NULL
);
CREATE INDEX IF NOT EXISTS evaluations_model ON evaluations (model_id, ok);
"""

# run one by one inside the caller's transaction (executescript would commit first)
_SCHEMA_STATEMENTS = (
    *[x.strip() for x in _SCHEMA.split(";") if x.strip()],
    "CREATE TABLE IF NOT EXISTS foldq_meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)",
    f"INSERT OR REPLACE INTO foldq_meta VALUES ('application', '{APPLICATION}')",
    f"INSERT OR REPLACE INTO foldq_meta VALUES ('schema_version', '{SCHEMA_VERSION}')",
    f"PRAGMA application_id = {APPLICATION_ID}",
)

_COLUMNS = "key, model_id, params, ok, output, error_type, error_message, duration, created"


class SQLiteStore(RunStore):
    """A run store in an SQLite file, shareable by several processes.

    Parameters
    ----------
    path : str or Path
        Database file (created with its parent directory if missing).
    timeout : float
        Seconds to wait for another process's write lock (``busy_timeout``) before failing.
    check : bool
        Run SQLite's ``integrity_check`` when opening (reads the whole file).

    Raises
    ------
    StoreError
        ``path`` is not an SQLite file, is truncated or damaged, belongs to another
        application (nothing is written to it) or has a newer schema; one line naming it.
    StoreUnavailable
        Another process holds the lock past ``timeout``, or the disk is full.

    Notes
    -----
    The database uses the WAL journal (readers never block the writer) and every ``put``
    is its own committed transaction, so a process killed mid-study loses only the
    evaluation in flight. The connection is opened lazily per process: a store object
    pickled into another process reconnects there. A stored success whose output is NULL or
    not numeric is reported as damage (:class:`StoreError`), never read as a number.
    """

    def __init__(self, path: str | os.PathLike[str], timeout: float = 60.0,
                 check: bool = False) -> None:
        self.path = Path(path)
        if isinstance(timeout, bool) or not isinstance(timeout, int | float) or not timeout > 0:
            raise ValueError(f"timeout must be > 0 s, got {timeout!r}")
        self.timeout = float(timeout)
        self._conn: sqlite3.Connection | None = None
        self._pid: int | None = None
        self._lock = threading.RLock()
        self._connect()
        if check:
            result = self.integrity_check()
            if result != "ok":
                raise StoreError(f"{self.path}: damaged run store: integrity_check: "
                                 f"{' '.join(result.split())[:200]}")

    # connection handling -------------------------------------------------------------
    def _connect(self) -> sqlite3.Connection:
        if self._conn is not None and self._pid == os.getpid():
            return self._conn
        check_header(self.path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            conn = sqlite3.connect(str(self.path), timeout=self.timeout, isolation_level=None,
                                   check_same_thread=False)
        except sqlite3.Error as exc:
            raise translate(self.path, exc, "opening it") from None
        try:
            self._prepare(conn)
        except BaseException:
            conn.close()
            raise
        self._conn, self._pid = conn, os.getpid()
        return conn

    def _prepare(self, conn: sqlite3.Connection) -> None:
        """Check what the file is (reading only); create or adopt the schema; then WAL."""
        conn.execute(f"PRAGMA busy_timeout = {int(self.timeout * 1000)}")
        if inspect_file(self.path, conn) != "store":
            try:
                conn.execute("BEGIN IMMEDIATE")
                try:  # again inside the write lock: another process may have just created it
                    if inspect_file(self.path, conn) != "store":
                        for stmt in _SCHEMA_STATEMENTS:
                            conn.execute(stmt)
                    conn.execute("COMMIT")
                except BaseException:
                    with contextlib.suppress(sqlite3.Error):
                        conn.execute("ROLLBACK")
                    raise
            except sqlite3.Error as exc:
                raise translate(self.path, exc, "creating its tables") from None
        try:
            conn.execute("PRAGMA journal_mode = WAL")
            conn.execute("PRAGMA synchronous = NORMAL")
        except sqlite3.Error as exc:
            raise translate(self.path, exc, "opening it") from None

    def __getstate__(self) -> dict[str, Any]:
        return {"path": self.path, "timeout": self.timeout}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.path = state["path"]
        self.timeout = state["timeout"]
        self._conn, self._pid = None, None
        self._lock = threading.RLock()

    def close(self) -> None:
        """Close this process's connection (reopened on next use)."""
        with self._lock:
            if self._conn is not None and self._pid == os.getpid():
                self._conn.close()
            self._conn, self._pid = None, None

    def __repr__(self) -> str:
        return f"SQLiteStore({str(self.path)!r})"

    # rows <-> records ----------------------------------------------------------------
    @staticmethod
    def _row(r: Record) -> tuple[Any, ...]:
        return (
            r.key,
            r.model_id,
            json.dumps(r.params, sort_keys=True),
            int(r.ok),
            None if r.output is None else json.dumps(r.output),
            r.error_type,
            r.error_message,
            r.duration,
            r.created,
        )

    def _record(self, row: Sequence[Any]) -> Record:
        """A record from a row, refusing damage (an ok row must hold a numeric output)."""
        key, model_id, params, ok, output, etype, emsg, duration, created = row
        where = f"{self.path}: damaged run store: record {str(key)[:12]} of model {model_id!r}"
        try:
            par = json.loads(params)
        except (TypeError, ValueError):
            raise StoreError(f"{where}: parameters are not JSON") from None
        if ok not in (0, 1):
            raise StoreError(f"{where}: ok flag {ok!r} is not 0 or 1")
        value = None
        if ok:
            if output is None:
                raise StoreError(f"{where}: stored as a success but its output is NULL")
            try:
                value = json.loads(output)
            except (TypeError, ValueError):
                value = None
            if not numeric(value):
                raise StoreError(f"{where}: stored as a success but its output "
                                 f"{str(output)[:40]!r} is not a number or list of numbers")
        return Record(key=key, model_id=model_id, params=par, ok=bool(ok), output=value,
                      error_type=etype, error_message=emsg, duration=duration, created=created)

    @contextlib.contextmanager
    def _guard(self, doing: str) -> Iterator[sqlite3.Connection]:
        """This process's connection, with sqlite3 errors as one-line store errors."""
        with self._lock:
            conn = self._connect()
            try:
                yield conn
            except sqlite3.Error as exc:
                raise translate(self.path, exc, doing) from None

    def _read(self, keys: list[str]) -> dict[str, Record]:
        out: dict[str, Record] = {}
        with self._guard("reading records") as conn:
            for i in range(0, len(keys), 500):
                chunk = keys[i : i + 500]
                marks = ",".join("?" * len(chunk))
                cur = conn.execute(
                    f"SELECT {_COLUMNS} FROM evaluations WHERE key IN ({marks})", chunk
                )
                for row in cur.fetchall():
                    out[row[0]] = self._record(row)
        return out

    def _write(self, records: list[Record]) -> None:
        if not records:
            return
        with self._guard("writing a record") as conn:
            conn.execute("BEGIN IMMEDIATE")
            try:
                conn.executemany(
                    f"INSERT OR REPLACE INTO evaluations ({_COLUMNS}) VALUES "
                    "(?, ?, ?, ?, ?, ?, ?, ?, ?)",
                    [self._row(r) for r in records],
                )
            except BaseException:
                with contextlib.suppress(sqlite3.Error):
                    conn.execute("ROLLBACK")
                raise
            conn.execute("COMMIT")

    def records(self, model_id: str | None = None) -> list[Record]:
        with self._guard("reading records") as conn:
            if model_id is None:
                cur = conn.execute(f"SELECT {_COLUMNS} FROM evaluations ORDER BY created")
            else:
                cur = conn.execute(
                    f"SELECT {_COLUMNS} FROM evaluations WHERE model_id = ? ORDER BY created",
                    (model_id,),
                )
            return [self._record(row) for row in cur.fetchall()]

    def forget_failures(self, model_id: str | None = None) -> int:
        with self._guard("deleting failed records") as conn:
            if model_id is None:
                cur = conn.execute("DELETE FROM evaluations WHERE ok = 0")
            else:
                cur = conn.execute("DELETE FROM evaluations WHERE ok = 0 AND model_id = ?",
                                   (model_id,))
            return int(cur.rowcount)

    def stats(self) -> StoreStats:
        with self._guard("counting records") as conn:
            cur = conn.execute(
                "SELECT model_id, SUM(ok), SUM(1 - ok) FROM evaluations GROUP BY model_id"
            )
            return StoreStats({m: (int(a), int(b)) for m, a, b in cur.fetchall()})

    def integrity_check(self) -> str:
        """SQLite's ``PRAGMA integrity_check`` result (``"ok"`` for a sound file)."""
        try:
            with self._guard("checking integrity") as conn:
                return str(conn.execute("PRAGMA integrity_check").fetchone()[0])
        except StoreError as exc:
            return str(exc)
