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


# ------------------------------------------------------------------ one executor vocabulary
@pytest.mark.parametrize("spec", ["serial", "local", "local:2", "process", None])
def test_every_executor_word_gives_the_same_numbers(spec):
    design = random_design(PROBLEM, 12, seed=3)
    ref = evaluate(ishigami, design, executor="serial", progress=False)
    ev = evaluate(ishigami, design, executor=spec, progress=False)
    assert np.array_equal(ev.outputs, ref.outputs)


@pytest.mark.parametrize("spec, text", [
    ("local:0", "1..1024"), ("local:x", "local:<n>"), ("dask:", "scheduler address"),
    ("dask:tcp://host", "no port"), ("dask:tcp://host:0", "port"),
    ("dask:http://host:8786", "scheme"), ("dask:tcp://bad host:1", "host"), ("mpi", "serial"),
])
def test_malformed_executor_is_a_value_error_naming_the_field(spec, text):
    from foldq.uq.executors import parse_executor

    with pytest.raises(ValueError, match="^executor: ") as info:
        evaluate(ishigami, [{"x1": 0.0, "x2": 0.0, "x3": 0.0, "a": 7.0, "b": 0.1}],
                 executor=spec, progress=False)
    assert text in str(info.value)
    with pytest.raises(ValueError, match="^--executor: "):
        parse_executor(spec, "--executor")


def test_dask_addresses_normalised_tls_accepted():
    from foldq.uq.executors import parse_executor

    assert str(parse_executor("dask:10.0.0.5:8786")) == "dask:tcp://10.0.0.5:8786"
    assert parse_executor("dask:tls://sched.lan:8786").address == "tls://sched.lan:8786"
    assert parse_executor("dask:tcp://[::1]:8786").remote


def test_dask_trust_warning_once(monkeypatch):
    from foldq.uq import executors

    monkeypatch.setattr(executors, "_warned_trust", False)
    with pytest.warns(executors.SchedulerTrustWarning, match="trust"):
        executors.warn_trust("tcp://10.0.0.5:8786")
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        executors.warn_trust("tcp://10.0.0.5:8786")  # second time: silent


# ------------------------------------------------------------------ transient errors
class Flaky:
    """Raises MemoryError the first ``n`` calls in this process (a transient fault)."""

    def __init__(self, n):
        self.n = n

    def __call__(self, x1, x2, x3, a, b):
        if self.n > 0:
            self.n -= 1
            raise MemoryError("cannot allocate")
        return ishigami(x1, x2, x3, a, b)


@pytest.mark.parametrize("exc", [MemoryError, OSError])
def test_transient_errors_are_never_stored(exc, tmp_path):
    def boom(x1, x2, x3, a, b):
        raise exc("machine trouble")

    store = SQLiteStore(tmp_path / "runs.sqlite")
    design = random_design(PROBLEM, 3, seed=1)
    ev = evaluate(boom, design, executor="serial", store=store, progress=False, model_id="m")
    assert ev.n_failed == 3 and set(ev.error_types) == {exc.__name__}
    assert len(store) == 0  # nothing stored: a rerun computes them
    again = evaluate(ishigami, design, executor="serial", store=store, progress=False,
                     model_id="m")
    assert again.n_computed == 3 and again.n_failed == 0


def test_keyboard_interrupt_in_the_model_propagates_and_is_not_stored():
    def interrupted(x1, x2, x3, a, b):
        raise KeyboardInterrupt

    store = MemoryStore()
    with pytest.raises(KeyboardInterrupt):
        evaluate(interrupted, random_design(PROBLEM, 2, seed=1), executor="serial",
                 store=store, progress=False, model_id="m")
    assert len(store) == 0


def test_transient_then_rerun_recomputes_only_those(tmp_path):
    store = MemoryStore()
    design = random_design(PROBLEM, 5, seed=2)
    ev = evaluate(Flaky(2), design, executor="serial", store=store, progress=False,
                  model_id="flaky")
    assert ev.n_failed == 2 and len(store) == 3
    again = evaluate(Flaky(0), design, executor="serial", store=store, progress=False,
                     model_id="flaky")
    assert again.n_computed == 2 and again.n_failed == 0


def test_retry_failed_recomputes_stored_failures():
    store = MemoryStore()
    design = random_design(PROBLEM, 20, seed=4)
    ev = evaluate(fragile, design, executor="serial", store=store, progress=False, model_id="m")
    assert ev.n_failed > 0
    keep = evaluate(fragile, design, executor="serial", store=store, progress=False,
                    model_id="m")
    assert keep.n_computed == 0
    retry = evaluate(ishigami, design, executor="serial", store=store, progress=False,
                     model_id="m", retry_failed=True)
    assert retry.n_computed == ev.n_failed and retry.n_failed == 0
    assert store.stats().n_failed == 0


def _die(x1, x2, x3, a, b):
    os._exit(3)  # a worker killed mid-solve (e.g. by the OOM killer)


def test_dead_worker_is_worker_lost_and_nothing_stored(tmp_path):
    from foldq.uq.evaluate import WorkerLost

    store = SQLiteStore(tmp_path / "runs.sqlite")
    with pytest.raises(WorkerLost, match="worker process died"):
        evaluate(_die, random_design(PROBLEM, 4, seed=1), executor="local:2", store=store,
                 progress=False, model_id="die")
    assert len(store) == 0


def test_worker_dying_while_tasks_are_submitted_is_worker_lost_too():
    """A worker that dies before every task is submitted makes ``submit`` itself raise
    BrokenProcessPool (a race: about 1 in 20 runs of 200 one-point tasks came out as that raw
    exception); the runner turns it into the same WorkerLost. Forced here with a pool whose
    second ``submit`` finds it broken."""
    import concurrent.futures.process as cfp

    from foldq.uq.evaluate import WorkerLost
    from foldq.uq.runner import Runner

    class BreaksOnSecondSubmit:
        calls = 0

        def submit(self, fn, *args):
            self.calls += 1
            if self.calls == 2:
                raise cfp.BrokenProcessPool("A child process terminated abruptly")
            fu = cf.Future()
            fu.set_result(fn(*args))
            return fu

    runner = Runner("m", [{"x": 0.0}, {"x": 1.0}], None, [None, None], _NoBar())
    tasks = [(lambda: [None], (), [[0]]), (lambda: [None], (), [[1]])]
    with pytest.raises(WorkerLost, match="worker process died .* 0 of 2 points are done"):
        runner.pool(BreaksOnSecondSubmit(), tasks, cancel=False)


class _NoBar:
    def update(self, n):
        pass


# ------------------------------------------------------------------ batch models
def ishigami_batch(X, a=7.0, b=0.1):
    """Vectorised Ishigami; NaN where x1 > 2 with a reason."""
    y = np.sin(X[:, 0]) + a * np.sin(X[:, 1]) ** 2 + b * X[:, 2] ** 4 * np.sin(X[:, 0])
    bad = X[:, 0] > 2.0
    y = np.where(bad, np.nan, y)
    return y, [f"no convergence at x1={x:.3f}" if b_ else None for x, b_ in zip(X[:, 0], bad,
                                                                                strict=True)]


CALLS = []


def counted_batch(X, a=7.0, b=0.1):
    CALLS.append(len(X))
    return ishigami_batch(X, a, b)[0]


@pytest.mark.parametrize("executor", ["serial", "local:2"])
def test_batch_equals_per_point_and_failures_carry_reasons(executor):
    from foldq.uq import Batch

    design = random_design(PROBLEM, 40, seed=7)
    ref = evaluate(fragile, design, executor="serial", progress=False)
    ev = evaluate(Batch(ishigami_batch, ("x1", "x2", "x3"), model_id="ish@1"), design,
                  executor=executor, progress=False)
    np.testing.assert_allclose(ev.outputs, ref.outputs, rtol=1e-12, atol=1e-12)
    assert np.array_equal(ev.failed, ref.failed) and ev.n_failed > 0
    i = int(np.flatnonzero(ev.failed)[0])
    assert ev.error_types[i] == "BatchFailure" and "no convergence" in ev.error_messages[i]


def test_batch_store_semantics_cached_rows_not_recomputed(tmp_path):
    from foldq.uq import Batch

    CALLS.clear()
    store = SQLiteStore(tmp_path / "runs.sqlite")
    bm = Batch(counted_batch, ("x1", "x2", "x3"), model_id="ish@1", max_rows=8)
    d1 = random_design(PROBLEM, 20, seed=1)
    ev1 = evaluate(bm, d1, executor="serial", store=store, progress=False)
    assert sum(CALLS) == 20 and max(CALLS) == 8
    nan_rows = int(np.isnan(ev1.outputs).sum())
    assert store.stats().n_failed == nan_rows  # NaN rows stored as failures
    CALLS.clear()
    ev2 = evaluate(bm, d1, executor="serial", store=store, progress=False)
    assert CALLS == [] and ev2.n_computed == 0
    np.testing.assert_array_equal(ev2.outputs, ev1.outputs)


def test_batch_bad_shape_and_missing_name_raise():
    from foldq.uq import Batch

    with pytest.raises(ValueError, match="shape"):
        evaluate(Batch(lambda X: np.zeros(len(X) + 1), ("x1",)), [{"x1": 1.0}],
                 executor="serial", progress=False)
    with pytest.raises(ValueError, match="'x9'"):
        evaluate(Batch(lambda X: X[:, 0], ("x9",)), [{"x1": 1.0}], executor="serial",
                 progress=False)
    with pytest.raises(ValueError, match="Batch.names"):
        Batch(lambda X: X, ())


class FoldBatch:
    """The fold model's batch solver as a ``uq.Batch`` function (picklable)."""

    def __init__(self, names, warm):
        self.names, self.warm = tuple(names), warm

    def __call__(self, X, **fixed):
        from foldq import model

        r = model.solve_batch(X, self.names, fixed or None, warm=self.warm)
        return r.angle_deg, list(r.reason)


def test_fold_model_batch_through_evaluate_matches_per_point_and_is_stored(tmp_path):
    from foldq import model
    from foldq.uq import Batch

    names = ("h_gel", "h_pdms")
    pts = [{"h_gel": g, "h_pdms": p} for g, p in [(0.6, 0.4), (0.7, 0.45), (0.8, 0.4)]]
    # does not converge (thin cap on the fixed 0.8 mm panel)
    pts.append({"h_gel": 0.45, "h_pdms": 0.4, "variant": "overlap", "panel": "fixed"})
    store = SQLiteStore(tmp_path / "runs.sqlite")
    bm = Batch(FoldBatch(names, warm=False), names, model_id="fold-batch-test")
    ev = evaluate(bm, pts, executor="serial", store=store, progress=False)
    cold = [model.fold_angle(**p) for p in pts[:3]]
    assert ev.outputs[:3].tolist() == cold  # warm=False: bit for bit the per-point solves
    assert ev.failed.tolist() == [False, False, False, True]
    assert "converge" in ev.error_messages[3]
    again = evaluate(bm, pts, executor="serial", store=store, progress=False)
    assert again.n_computed == 0 and again.outputs[:3].tolist() == cold
