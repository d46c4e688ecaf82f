"""Running the work of one :func:`uq.evaluate` call: work units, executors, recording.

:func:`compute` splits the points still to compute into work units (chunks of points for a
per-point model, blocks of rows for a :class:`~uq.Batch`), runs them serially or on a pool,
client or executor, and records every outcome (in the store unless it is transient) as it
completes.
"""

from __future__ import annotations

import concurrent.futures as cf
import importlib
import logging
import os
import pickle
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from .batch import TRANSIENT, Batch, Outcome, blocks, run_block
from .executors import ExecutorSpec, open_executor, process_pool, shutdown_pool
from .store import RunStore, canonical_json

logger = logging.getLogger("foldq.uq.evaluate")

__all__ = ["WorkerLost", "compute", "run_one", "run_chunk", "check_picklable"]

_PROGRESS_MIN = 20  # no progress bar for fewer evaluations than this



class WorkerLost(RuntimeError):
    """A worker process died (killed, out of memory) or the pool broke; nothing was stored
    for the points in flight, and a rerun computes them."""


def _clean(y: Any) -> float | list[float]:
    a = np.asarray(y, dtype=float)
    if a.ndim == 0:
        return float(a)
    if a.ndim == 1:
        return [float(v) for v in a]
    raise TypeError(f"model output must be a float or a 1-D array, got shape {a.shape}")


def run_one(f: Callable[..., Any], params: Mapping[str, Any]) -> Outcome:
    t0 = time.perf_counter()
    try:
        y = _clean(f(**params))
    except TRANSIENT as exc:  # the machine's trouble, not the model's answer: never stored
        return (False, None, type(exc).__name__, str(exc), time.perf_counter() - t0, True)
    except Exception as exc:  # the model's failure is data, not a crash of the study
        return (False, None, type(exc).__name__, str(exc), time.perf_counter() - t0, False)
    return (True, y, None, None, time.perf_counter() - t0, False)


def run_chunk(f: Callable[..., Any], chunk: Sequence[Mapping[str, Any]]) -> list[Outcome]:
    """Evaluate ``f`` on every parameter dict of ``chunk`` (runs in the worker)."""
    return [run_one(f, p) for p in chunk]


def as_completed_any(futures: list[Any]) -> Iterable[Any]:
    if all(isinstance(fu, cf.Future) for fu in futures):
        return cf.as_completed(futures)
    # Duck typing for other future types (e.g. distributed.Future): use the as_completed
    # of the package that defines the future class.
    package = type(futures[0]).__module__.split(".")[0]
    try:
        return importlib.import_module(package).as_completed(futures)
    except (ImportError, AttributeError):
        raise ValueError(
            f"executor returned {type(futures[0]).__name__} futures and package {package!r} "
            "has no as_completed(); use a concurrent.futures.Executor or a Dask Client"
        ) from None


_PICKLE_HINT = ("a process pool needs a picklable f (a module-level function or a picklable "
                "callable object), or use executor='serial'")


def check_picklable(f: Callable[..., Any]) -> None:
    # Checked up front: a pickling failure inside ProcessPoolExecutor's feeder thread can
    # deadlock on some Python versions instead of failing the future.
    try:
        pickle.dumps(f)
    except Exception as exc:
        raise ValueError(f"could not send the model to the process pool ({exc}); "
                         f"{_PICKLE_HINT}") from exc


def make_tasks(f: Any, params: list[dict[str, Any]], rows: list[list[int]], n_workers: int,
           chunksize: int) -> list[tuple[Callable[..., Any], tuple[Any, ...], list[list[int]]]]:
    """Work units ``(worker function, its arguments, the row groups it answers)``."""
    if not isinstance(f, Batch):
        chunks = [rows[i: i + chunksize] for i in range(0, len(rows), chunksize)]
        return [(run_chunk, (f, [params[g[0]] for g in c]), c) for c in chunks]
    groups: dict[str, list[list[int]]] = {}
    split = {}
    for g in rows:
        x, fixed = f.split(params[g[0]])
        key = canonical_json(fixed)
        split[g[0]] = x, fixed
        groups.setdefault(key, []).append(g)
    out = []
    for members in groups.values():
        fixed = split[members[0][0]][1]
        X = np.array([split[g[0]][0] for g in members]).reshape(len(members), len(f.names))
        for sl in blocks(len(members), f, n_workers):
            out.append((run_block, (f, X[sl], fixed), members[sl]))
    return out


class Runner:
    """Runs the work units of one :func:`evaluate` call and records each outcome."""

    def __init__(self, mid: str, params: list[dict[str, Any]], store: RunStore | None,
                 outcomes: list[Outcome | None], bar: Any) -> None:
        self.mid, self.params, self.store = mid, params, store
        self.outcomes, self.bar = outcomes, bar
        self.failed: list[tuple[str | None, str | None, Any]] = []

    def record(self, rows: list[int], out: Outcome) -> None:
        ok, y, etype, emsg, duration, transient = out
        p = self.params[rows[0]]
        if self.store is not None and not transient:
            self.store.put(self.mid, p, output=y, error_type=etype, error_message=emsg,
                           duration=duration)
        if not ok:  # summarised once by summarise(); each failure only at DEBUG
            logger.debug("model %s failed with %s%s: %s; params=%r", self.mid, etype,
                         " (transient: not stored)" if transient else "", emsg, p)
            self.failed.append((f"{etype} (transient, not stored)" if transient else etype,
                                emsg, p))
        for i in rows:
            self.outcomes[i] = out

    def summarise(self, n_computed: int) -> None:
        """One warning for all failures of this call (count by type, the first one)."""
        if not self.failed:
            return
        kinds: dict[str, int] = {}
        for etype, _, _ in self.failed:
            kinds[str(etype)] = kinds.get(str(etype), 0) + 1
        etype, emsg, p0 = self.failed[0]
        logger.warning("model %s: %d of %d computed evaluations failed (%s); first: %s; "
                       "params=%r", self.mid, len(self.failed), n_computed,
                       ", ".join(f"{c} x {k}" for k, c in sorted(kinds.items())),
                       " ".join(str(emsg).split())[:160], p0)

    def serial(self, tasks: list) -> None:
        for fn, args, groups in tasks:
            for g, out in zip(groups, fn(*args), strict=True):
                self.record(g, out)
            self.bar.update(len(groups))

    def _lost(self, exc: BaseException) -> WorkerLost:
        done = sum(o is not None for o in self.outcomes)
        return WorkerLost(
            f"model {self.mid}: a worker process died (killed, or out of memory) with points "
            f"in flight ({type(exc).__name__}); {done} of {len(self.outcomes)} points are done "
            "(stored if a store is used), rerun to compute the rest")

    def pool(self, pool: Any, tasks: list, cancel: bool = True) -> None:
        """Submit every task and record results as they complete (``cancel``: cancel the
        futures left when interrupted; not for a pool whose workers are killed instead)."""
        futures: dict = {}
        try:
            for fn, args, groups in tasks:
                # a worker that dies while tasks are still being submitted breaks the pool
                # here already: the same WorkerLost as when a result is collected
                try:
                    futures[pool.submit(fn, *args)] = groups
                except cf.BrokenExecutor as exc:
                    raise self._lost(exc) from None
            for fu in as_completed_any(list(futures)):
                groups = futures[fu]
                try:
                    results = fu.result()
                except (pickle.PicklingError, AttributeError) as exc:
                    raise ValueError(f"could not send the model to the executor ({exc}); "
                                     f"{_PICKLE_HINT}") from exc
                except cf.BrokenExecutor as exc:
                    raise self._lost(exc) from None
                for g, out in zip(groups, results, strict=True):
                    self.record(g, out)
                self.bar.update(len(groups))
        except BaseException:
            if cancel:
                for fu in futures:
                    fu.cancel()
            raise


def compute(f: Any, spec: ExecutorSpec, params: list[dict[str, Any]], rows: list[list[int]],
             outcomes: list[Outcome | None], store: RunStore | None, mid: str, progress: Any,
             chunksize: int, max_workers: int | None) -> None:
    outer = progress if hasattr(progress, "update") else None  # a caller's bar
    bar = outer or tqdm(total=len(rows), disable=not progress or len(rows) < _PROGRESS_MIN,
                        desc=f"evaluate {mid}"[:40], unit="eval")
    runner = Runner(mid, params, store, outcomes, bar)
    try:
        dispatch(f, spec, params, rows, runner, chunksize, max_workers)
    finally:
        if outer is None:
            bar.close()
    runner.summarise(len(rows))


def dispatch(f: Any, spec: ExecutorSpec, params: list[dict[str, Any]], rows: list[list[int]],
              runner: Runner, chunksize: int, max_workers: int | None) -> None:
    if spec.kind == "serial":
        runner.serial(make_tasks(f, params, rows, 1, chunksize))
        return
    if spec.kind == "local" or isinstance(spec.obj, cf.ProcessPoolExecutor):
        check_picklable(f)
    if spec.kind == "object":
        workers = getattr(spec.obj, "_max_workers", None) or os.cpu_count() or 1
        runner.pool(spec.obj, make_tasks(f, params, rows, workers, chunksize))
        return
    if spec.kind == "local":
        workers = spec.workers or max_workers or os.cpu_count() or 1
        pool = process_pool(workers)
        try:  # interrupted: the workers are killed, futures left to the pool
            runner.pool(pool, make_tasks(f, params, rows, workers, chunksize), cancel=False)
        except BaseException:
            shutdown_pool(pool, interrupted=True)
            raise
        shutdown_pool(pool)
        return
    with open_executor(spec) as client:
        workers = len(getattr(client, "nthreads", dict)() or {}) or 1
        runner.pool(client, make_tasks(f, params, rows, workers, chunksize))


