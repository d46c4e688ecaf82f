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
