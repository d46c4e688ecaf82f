"""evaluate(): executors, store reuse, failures, kill-and-restart, Dask."""

import concurrent.futures as cf
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from foldq.uq import MemoryStore, SQLiteStore, evaluate, random_design, sobol_design
from foldq.uq.benchmarks import ISHIGAMI, ishigami

ROOT = Path(__file__).resolve().parents[1]
PROBLEM = ISHIGAMI.problem


def fragile(x1, x2, x3, a, b):
    """Ishigami, but failing where x1 > 2 (a stand-in for a solver that does not converge)."""
    if x1 > 2.0:
        raise RuntimeError(f"no convergence at x1={x1:.3f}")
    return ishigami(x1, x2, x3, a, b)


def two_outputs(x1, x2, x3, a, b):
    return np.array([ishigami(x1, x2, x3, a, b), x1 + x2])


def inconsistent(x1, x2, x3, a, b):
    return x1 if x2 > 0 else [x1, x2]


EXECUTORS = ["serial", "process", "thread"]


def _executor(name):
    if name == "thread":
        return cf.ThreadPoolExecutor(max_workers=2)
    return name


@pytest.fixture(params=["none", "memory", "sqlite"])
def store(request, tmp_path):
    if request.param == "none":
        return None
    if request.param == "memory":
        return MemoryStore()
    return SQLiteStore(tmp_path / "runs.sqlite")


@pytest.mark.parametrize("executor", EXECUTORS)
def test_results_identical_across_executors_and_stores(executor, store):
    design = sobol_design(PROBLEM, 32, seed=5)
    ref = evaluate(ishigami, design, executor="serial", progress=False)
    ex = _executor(executor)
    ev = evaluate(ishigami, design, executor=ex, store=store, progress=False, chunksize=4)
    np.testing.assert_array_equal(ev.outputs, ref.outputs)  # bitwise
    assert ev.n_computed == 32 and ev.n_from_store == 0
    if store is not None:
        again = evaluate(ishigami, design, executor=ex, store=store, progress=False)
        np.testing.assert_array_equal(again.outputs, ref.outputs)
        assert again.n_computed == 0 and again.n_from_store == 32
    if executor == "thread":
        ex.shutdown()


def test_expected_values_and_frame():
    design = random_design(PROBLEM, 10, seed=1)
    ev = evaluate(ishigami, design, executor="serial", progress=False)
    for row, y in zip(design.as_dicts(), ev.outputs, strict=True):
        assert y == ishigami(**row)
    assert ev.inputs.shape == (10, 3) and ev.names == ("x1", "x2", "x3")
    df = ev.to_frame()
    assert list(df.columns[:4]) == ["x1", "x2", "x3", "output"]
    ev.to_dict()


@pytest.mark.parametrize("executor", ["serial", "process"])
def test_failures_are_caught_stored_and_reported(executor, tmp_path, caplog):
    store = SQLiteStore(tmp_path / "runs.sqlite")
    design = random_design(PROBLEM, 40, seed=2)
    expected_bad = design.values[:, 0] > 2.0
    assert 0 < expected_bad.sum() < 40
    with caplog.at_level("WARNING", logger="foldq.uq.evaluate"):
        ev = evaluate(fragile, design, executor=executor, store=store, progress=False)
    np.testing.assert_array_equal(ev.failed, expected_bad)
    assert np.all(np.isnan(ev.outputs[expected_bad]))
    assert np.all(np.isfinite(ev.outputs[~expected_bad]))
    assert ev.n_failed == expected_bad.sum()
    assert set(t for t in ev.error_types if t) == {"RuntimeError"}
    assert all("no convergence" in m for m in ev.error_messages if m)
    assert "params=" in caplog.text and "no convergence" in caplog.text
    st = store.stats().per_model[ev.model_id]
    assert st == (40 - expected_bad.sum(), expected_bad.sum())
    rec = store.get(ev.model_id, design.as_dicts()[int(np.argmax(expected_bad))])
    assert rec.error_type == "RuntimeError" and "no convergence" in rec.error_message
    # failures are reused by default, recomputed with retry_failed
    again = evaluate(fragile, design, executor="serial", store=store, progress=False)
    assert again.n_computed == 0
    retry = evaluate(fragile, design, executor="serial", store=store, retry_failed=True,
                     progress=False)
    assert retry.n_computed == expected_bad.sum()


def test_vector_outputs_and_output_selection():
    design = random_design(PROBLEM, 8, seed=3)
    ev = evaluate(two_outputs, design, executor="serial", store=MemoryStore(), progress=False)
    assert ev.outputs.shape == (8, 2) and ev.n_outputs == 2
    np.testing.assert_array_equal(ev.output(1), design.values[:, 0] + design.values[:, 1])
    with pytest.raises(ValueError, match="output"):
        ev.output()


def test_inconsistent_output_shapes_raise():
    design = random_design(PROBLEM, 16, seed=4)
    with pytest.raises(ValueError, match="shapes"):
        evaluate(inconsistent, design, executor="serial", progress=False)


def test_dict_samples_model_id_and_duplicates():
    rows = [{"x1": 0.1, "x2": 0.2, "x3": 0.3, "a": 7.0, "b": 0.1}] * 3
    store = MemoryStore()
    ev = evaluate(ishigami, rows, executor="serial", store=store, model_id="ishigami@1",
                  progress=False)
    assert ev.n_computed == 1 and store.stats().per_model == {"ishigami@1": (1, 0)}
    assert ev.names == ("x1", "x2", "x3", "a", "b")
    assert np.all(ev.outputs == ev.outputs[0])


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [({"executor": "gpu"}, "executor"), ({"executor": object()}, "submit"),
     ({"chunksize": 0}, "chunksize"), ({"model_id": ""}, "model_id")],
)
def test_evaluate_validation(kwargs, field):
    with pytest.raises(ValueError, match=field):
        evaluate(ishigami, random_design(PROBLEM, 2, seed=0), progress=False, **kwargs)


def test_unpicklable_model_gives_a_clear_error():
    with pytest.raises(ValueError, match="picklable"):
        evaluate(lambda **p: 1.0, random_design(PROBLEM, 2, seed=0), executor="process",
                 progress=False)


# --- a run killed part-way loses nothing and repeats nothing -----------------------------

RUNNER = textwrap.dedent(
    """
    import sys, time
    from foldq.uq import SQLiteStore, evaluate, random_design
    from foldq.uq.benchmarks import ISHIGAMI, ishigami

    store_path, log_path, tag = sys.argv[1], sys.argv[2], sys.argv[3]

    def slow(**p):
        with open(log_path, "a") as fh:
            fh.write(f"{tag} {p['x1']!r}\\n")
        time.sleep(0.06)
        return ishigami(**p)

    design = random_design(ISHIGAMI.problem, 30, seed=123)
    ev = evaluate(slow, design, executor="serial", store=SQLiteStore(store_path),
                  model_id="slow@1", progress=False)
    print(ev.n_computed, ev.n_from_store)
    """
)


def test_killed_run_loses_no_finished_evaluation_and_rerun_repeats_none(tmp_path):
    store_path, log = tmp_path / "runs.sqlite", tmp_path / "calls.log"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    cmd = [sys.executable, "-c", RUNNER, str(store_path), str(log)]
    proc = subprocess.Popen([*cmd, "first"], env=env)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        if store_path.exists():
            try:
                if SQLiteStore(store_path).stats().n_total >= 8:
                    break
            except Exception:  # schema not created yet
                pass
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    assert proc.returncode == -signal.SIGKILL

    store = SQLiteStore(store_path)
    before = {r.key: r for r in store.records()}
    k = len(before)
    assert 8 <= k < 30, "the run should have been killed part-way"
    done = subprocess.run([*cmd, "second"], env=env, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    n_computed, n_from_store = map(int, done.stdout.split())
    assert (n_computed, n_from_store) == (30 - k, k)

    calls = log.read_text().split("\n")[:-1]
    second = [c.split()[1] for c in calls if c.startswith("second")]
    assert len(second) == 30 - k
    stored_x1 = {repr(r.params["x1"]) for r in before.values()}
    assert not stored_x1 & set(second), "a finished evaluation was recomputed"
    after = {r.key: r for r in store.records()}
    assert len(after) == 30 and store.stats().per_model == {"slow@1": (30, 0)}
    for key, rec in before.items():  # nothing finished was lost or rewritten
        assert after[key] == rec
    # and the outputs equal a fresh serial evaluation
    fresh = evaluate(ishigami, random_design(ISHIGAMI.problem, 30, seed=123), executor="serial",
                     progress=False)
    stored = evaluate(ishigami, random_design(ISHIGAMI.problem, 30, seed=123), executor="serial",
                      store=store, model_id="slow@1", progress=False)
    assert stored.n_computed == 0
    np.testing.assert_array_equal(stored.outputs, fresh.outputs)


# --- Dask ------------------------------------------------------------------------------


def test_dask_local_cluster():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            design = sobol_design(PROBLEM, 16, seed=9)
            store = MemoryStore()
            ev = evaluate(fragile, design, executor=client, store=store, progress=False)
    ref = evaluate(fragile, design, executor="serial", progress=False)
    np.testing.assert_array_equal(ev.outputs, ref.outputs)
    np.testing.assert_array_equal(ev.failed, ref.failed)
    assert store.stats().n_total == 16
    assert not math.isnan(ev.outputs[~ev.failed][0])
