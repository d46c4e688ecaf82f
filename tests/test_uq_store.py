"""Run stores: one contract for both backends, plus SQLite persistence and concurrency."""

import json
import os
import pickle
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from foldq.uq import MemoryStore, SQLiteStore
from foldq.uq.store import canonical_json, record_key

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(params=["memory", "sqlite"])
def store(request, tmp_path):
    if request.param == "memory":
        s = MemoryStore()
    else:
        s = SQLiteStore(tmp_path / "runs.sqlite")
    yield s
    s.close()


def test_put_get_roundtrip_is_bitwise(store):
    y = 0.1 + 0.2  # not representable in short decimal
    store.put("m@1", {"x": 1.0 / 3.0, "n": 2}, output=y, duration=0.5)
    rec = store.get("m@1", {"n": 2, "x": 1.0 / 3.0})  # key order irrelevant
    assert rec is not None and rec.ok
    assert rec.output == y  # exact float round trip
    assert rec.params == {"x": 1.0 / 3.0, "n": 2}
    assert store.get("m@2", {"x": 1.0 / 3.0, "n": 2}) is None  # other model version
    assert store.get("m@1", {"x": 1.0 / 3.0 + 1e-16, "n": 2}) is None


def test_vector_output_and_numpy_scalars(store):
    store.put("m", {"x": np.float64(0.5)}, output=np.array([1.5, np.pi]))
    rec = store.get("m", {"x": 0.5})
    assert rec.output == [1.5, np.pi]


def test_failed_records_keep_type_and_message(store):
    store.put("m", {"x": 1.0}, error_type="ValueError", error_message="no convergence")
    rec = store.get("m", {"x": 1.0})
    assert not rec.ok and rec.output is None
    assert (rec.error_type, rec.error_message) == ("ValueError", "no convergence")


def test_get_many_keeps_order_and_gaps(store):
    for i in range(5):
        store.put("m", {"i": i}, output=float(i))
    got = store.get_many("m", [{"i": 3}, {"i": 9}, {"i": 0}, {"i": 3}])
    assert [None if r is None else r.output for r in got] == [3.0, None, 0.0, 3.0]


def test_stats_per_model(store):
    for i in range(3):
        store.put("a", {"i": i}, output=1.0)
    store.put("a", {"i": 99}, error_type="RuntimeError", error_message="boom")
    store.put("b", {"i": 0}, output=2.0)
    st = store.stats()
    assert st.per_model == {"a": (3, 1), "b": (1, 0)}
    assert (st.n_ok, st.n_failed, st.n_total) == (4, 1, 5)
    assert len(store) == 5
    assert st.to_frame().loc["a", "n_failed"] == 1
    json.dumps(st.to_dict())
    assert len(store.records("b")) == 1
    assert len(store.to_frame()) == 5


def test_put_replaces_same_key(store):
    store.put("m", {"x": 1.0}, error_type="E", error_message="first try")
    store.put("m", {"x": 1.0}, output=3.0)
    assert store.stats().per_model == {"m": (1, 0)}


def test_keys_are_canonical():
    assert canonical_json({"b": 1, "a": 0.1}) == canonical_json({"a": 0.1, "b": 1})
    assert canonical_json({"a": np.float64(0.1)}) == canonical_json({"a": 0.1})
    assert canonical_json({"a": 1}) != canonical_json({"a": 1.0})
    assert record_key("m", {"a": 1.0}) != record_key("n", {"a": 1.0})
    with pytest.raises(ValueError, match="model_id"):
        record_key("", {"a": 1.0})
    with pytest.raises(TypeError):
        canonical_json({"a": object()})


def test_sqlite_persists_and_pickles(tmp_path):
    path = tmp_path / "sub" / "runs.sqlite"
    s = SQLiteStore(path)
    s.put("m", {"x": 2.0}, output=4.0)
    s.close()
    s2 = SQLiteStore(path)
    assert s2.get("m", {"x": 2.0}).output == 4.0
    s3 = pickle.loads(pickle.dumps(s2))
    assert s3.get("m", {"x": 2.0}).output == 4.0
    assert s3.integrity_check() == "ok"
    mode = s3._connect().execute("PRAGMA journal_mode").fetchone()[0]
    assert mode.lower() == "wal"


WRITER = textwrap.dedent(
    """
    import sys, time
    from pathlib import Path
    from foldq.uq.store import SQLiteStore
    path, tag, go = sys.argv[1], sys.argv[2], Path(sys.argv[3])
    store = SQLiteStore(path)
    while not go.exists():
        time.sleep(0.005)
    for i in range(300):
        store.put("model-" + tag, {"i": i}, output=float(i))
        store.put("shared", {"i": i % 50}, output=float(i % 50))
    """
)


def test_two_processes_write_one_store(tmp_path):
    path = tmp_path / "shared.sqlite"
    go = tmp_path / "go"
    SQLiteStore(path).close()  # create the schema first
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    procs = [
        subprocess.Popen([sys.executable, "-c", WRITER, str(path), tag, str(go)], env=env)
        for tag in ("A", "B")
    ]
    go.touch()
    for p in procs:
        assert p.wait(timeout=60) == 0
    s = SQLiteStore(path)
    assert s.stats().per_model == {"model-A": (300, 0), "model-B": (300, 0), "shared": (50, 0)}
    assert s.integrity_check() == "ok"
    assert sorted(r.output for r in s.records("model-A")) == [float(i) for i in range(300)]


# ------------------------------------------------------------------ hostile files
import sqlite3  # noqa: E402

from foldq.uq import StoreError, StoreUnavailable, evaluate  # noqa: E402
from foldq.uq.store import check_store_file  # noqa: E402


def _snapshot(folder: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def _one_line_naming(exc, path):
    msg = str(exc.value)
    assert "\n" not in msg and str(path) in msg, msg
    return msg


@pytest.mark.parametrize("content, text", [
    (b'[study]\nkind = "uq_fold"\n', "not an SQLite database"),
    (b"sample,h_gel\n1,0.6\n", "not an SQLite database"),
    (bytes(range(256)) * 8, "not an SQLite database"),
    (b"SQLite format 3\x00" + b"\x10\x00", "truncated"),
])
def test_non_sqlite_or_short_file_is_refused_unchanged(tmp_path, content, text):
    path = tmp_path / "runs.sqlite"
    path.write_bytes(content)
    for opener in (SQLiteStore, check_store_file):
        with pytest.raises(StoreError) as info:
            opener(path)
        assert text in _one_line_naming(info, path)
    assert _snapshot(tmp_path) == {"runs.sqlite": content}


def _filled(path: Path, n: int = 400) -> None:
    st = SQLiteStore(path)
    for i in range(n):
        st.put("m@1", {"i": i, "pad": "x" * 200}, output=float(i))
    st.close()
    conn = sqlite3.connect(path)
    conn.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    conn.execute("PRAGMA journal_mode = DELETE")
    conn.close()


def test_truncated_store_is_refused(tmp_path):
    path = tmp_path / "runs.sqlite"
    _filled(path)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(StoreError) as info:
        SQLiteStore(path)
    assert "truncated" in _one_line_naming(info, path)


def test_corrupted_pages_are_damage_naming_the_file(tmp_path):
    path = tmp_path / "runs.sqlite"
    _filled(path)
    data = bytearray(path.read_bytes())
    page = int.from_bytes(data[16:18], "big")
    for p in range(2, len(data) // page):  # garble every page after the schema page
        data[p * page : p * page + 64] = b"\xff" * 64
    path.write_bytes(bytes(data))
    with pytest.raises(StoreError) as info:
        SQLiteStore(path, check=True)
    assert "damaged" in _one_line_naming(info, path)
    with pytest.raises(StoreError) as info:
        SQLiteStore(path).records()
    assert "damaged" in _one_line_naming(info, path)


def _foreign(path: Path) -> None:
    conn = sqlite3.connect(path)
    conn.execute("CREATE TABLE users (id INTEGER PRIMARY KEY, name TEXT)")
    conn.execute("INSERT INTO users VALUES (1, 'ada')")
    conn.commit()
    conn.close()


@pytest.mark.parametrize("make", ["foreign", "foreign-evaluations", "newer", "app-id"])
def test_foreign_database_gets_no_tables_and_keeps_its_journal(tmp_path, make):
    path = tmp_path / "app.db"
    if make == "foreign":
        _foreign(path)
    else:
        conn = sqlite3.connect(path)
        if make == "foreign-evaluations":  # same table name, another schema
            conn.execute("CREATE TABLE evaluations (id INTEGER, score REAL)")
        elif make == "newer":
            conn.execute("CREATE TABLE foldq_meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)")
            conn.execute("INSERT INTO foldq_meta VALUES ('application', 'foldq.uq.store'), "
                         "('schema_version', '9')")
        else:
            conn.execute("PRAGMA application_id = 1234")
        conn.commit()
        conn.close()
    before = _snapshot(tmp_path)
    with pytest.raises(StoreError) as info:
        SQLiteStore(path)
    msg = _one_line_naming(info, path)
    assert ("newer" in msg) if make == "newer" else ("another application" in msg)
    assert _snapshot(tmp_path) == before  # no table added, no -wal/-shm files left
    conn = sqlite3.connect(path)
    assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "delete"
    conn.close()


def test_store_of_the_first_layout_is_adopted(tmp_path):
    path = tmp_path / "old.sqlite"
    conn = sqlite3.connect(path)
    conn.executescript("""CREATE TABLE evaluations (key TEXT PRIMARY KEY, model_id TEXT NOT NULL,
        params TEXT NOT NULL, ok INTEGER NOT NULL, output TEXT, error_type TEXT,
        error_message TEXT, duration REAL NOT NULL, created REAL NOT NULL);""")
    conn.close()
    st = SQLiteStore(path)
    st.put("m@1", {"x": 1.0}, output=2.5)
    assert st.get("m@1", {"x": 1.0}).output == 2.5
    st.close()
    conn = sqlite3.connect(path)
    meta = dict(conn.execute("SELECT key, value FROM foldq_meta"))
    assert meta == {"application": "foldq.uq.store", "schema_version": "1"}


def test_new_store_records_schema_version_and_application_id(tmp_path):
    path = tmp_path / "new.sqlite"
    SQLiteStore(path).close()
    conn = sqlite3.connect(path)
    assert conn.execute("PRAGMA application_id").fetchone()[0] == 0x666F6C64
    assert dict(conn.execute("SELECT key, value FROM foldq_meta"))["schema_version"] == "1"


def test_check_store_file_creates_nothing(tmp_path):
    check_store_file(tmp_path / "absent.sqlite")
    assert list(tmp_path.iterdir()) == []


def test_lock_held_by_another_process_is_a_clear_busy_error(tmp_path):
    path = tmp_path / "runs.sqlite"
    SQLiteStore(path).close()
    holder = sqlite3.connect(path, isolation_level=None)
    holder.execute("BEGIN EXCLUSIVE")
    try:
        st = SQLiteStore(path, timeout=0.2)
        with pytest.raises(StoreUnavailable) as info:
            st.put("m@1", {"x": 1.0}, output=1.0)
        assert "locked by another process" in _one_line_naming(info, path)
    finally:
        holder.execute("ROLLBACK")
        holder.close()


@pytest.mark.parametrize("output", [None, "'abc'", "[1, \"x\"]", "true"])
def test_ok_row_with_null_or_non_numeric_output_is_damage(tmp_path, output):
    path = tmp_path / "runs.sqlite"
    st = SQLiteStore(path)
    st.put("m@1", {"x": 1.0}, output=1.0)
    st.close()
    conn = sqlite3.connect(path)
    conn.execute("UPDATE evaluations SET output = ?", (output,))
    conn.commit()
    conn.close()
    st = SQLiteStore(path)
    with pytest.raises(StoreError) as info:
        evaluate(lambda x: x, [{"x": 1.0}], executor="serial", store=st, progress=False,
                 model_id="m@1")
    assert "stored as a success" in _one_line_naming(info, path)


def test_forget_failures_deletes_only_failures(store):
    store.put("m@1", {"x": 1.0}, output=1.0)
    store.put("m@1", {"x": 2.0}, error_type="FoldSolveError", error_message="no")
    store.put("m@2", {"x": 2.0}, error_type="MemoryError", error_message="transient")
    assert store.forget_failures("m@1") == 1
    assert store.stats().per_model == {"m@1": (1, 0), "m@2": (0, 1)}
    assert store.forget_failures() == 1
    assert store.stats().per_model == {"m@1": (1, 0)}
