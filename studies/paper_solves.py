"""The FE solves of the paper study: each distinct point solved once, spread over the cores.

Every 2D angle of the reproduction is a :class:`Point`: the full, checked fold parameter dict
(:func:`foldq.model.check_params`) and, for the temperature-path settings, the cooling path.
Settings, re-calibrated settings, calibrations, the 3D rows and the sweeps share points: both
temperature-path settings solve the same average-E path for every sample, their two hinge
re-calibrations are the same calibration, the closest setting's target and sample-2 angles are
its calibration's last evaluation, the 3D rows' 2D angles are those of the defaults and of the
generalised-plane-strain setting. :class:`Solves` keeps one :class:`Outcome` per point (the
angle, or the failure with its reason and load fraction) and, given a run store, keeps them
across runs under ``model_store_id("paper-fold")`` / ``model_store_id("paper-path")``: a cold
run never solves a point twice, a warm rerun solves only what needs a full solution.

Every solve starts from rest (``FoldModel(warm=None)``), so an outcome does not depend on
which task or process computed it: the numbers are those of solving each setting on its own.

:class:`Scheduler` runs point solves and whole tasks (calibrations, 3D solves) on an executor
(a process pool, or one thread) and calls back when they finish, so that work which depends on
a calibration is queued as soon as the calibration is done.
"""

from __future__ import annotations

import concurrent.futures as cf
import functools
import json
import logging
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np
from foldq.model import FoldModel, FoldSolveError, check_params
from foldq.model.path import CoolingPath, PathModel

from .provenance import model_store_id

__all__ = ["Point", "Outcome", "Solves", "MemoAngle", "Scheduler", "solve_point",
           "calibration_task"]

log = logging.getLogger(__name__)

_PATH_KEYS = ("path_E_gel_hot", "path_reading", "path_n_steps")


@functools.lru_cache(maxsize=4)
def _model_id(kind: str) -> str:
    return model_store_id(f"paper-{kind}")


@dataclass(frozen=True)
class Point:
    """One 2D solve: ``kind`` ``"fold"`` (hyperelastic) or ``"path"`` (cooling path).

    Attributes
    ----------
    kind : {"fold", "path"}
    params : tuple of (str, object)
        Every fold parameter (defaults filled in and converted), sorted by name; the raw
        parameters when they do not pass the model's checks (the solve then raises the
        same ValueError).
    path : tuple
        ``(E_gel_hot, reading, n_steps)`` of the cooling path (``"path"`` only).
    """

    kind: str
    params: tuple[tuple[str, object], ...]
    path: tuple = ()

    @classmethod
    def of(cls, params: dict, path: CoolingPath | None = None) -> Point:
        """The point of fold ``params`` (and cooling ``path``)."""
        p = {"gel_model": "thermal", **params} if path is not None else dict(params)
        try:
            full = check_params(p)
        except ValueError:
            full = p
        spec = () if path is None else (float(path.E_gel_hot), path.reading, int(path.n_steps))
        return cls("fold" if path is None else "path", tuple(sorted(full.items())), spec)

    @property
    def model_id(self) -> str:
        """Run-store model id of the point's kind."""
        return _model_id(self.kind)

    def store_params(self) -> dict:
        """The point as the run store's parameter dict."""
        return {**dict(self.params), **dict(zip(_PATH_KEYS, self.path, strict=False))}

    @classmethod
    def from_store(cls, kind: str, params: dict) -> Point:
        p = dict(params)
        path = tuple(p.pop(k) for k in _PATH_KEYS if k in p)
        return cls(kind, tuple(sorted(p.items())), path)

    def cooling_path(self) -> CoolingPath:
        E_hot, reading, steps = self.path
        return CoolingPath(E_gel_hot=E_hot, reading=reading, n_steps=steps)


@dataclass(frozen=True)
class Outcome:
    """The result of one point: an angle (deg) or a failure, and the solve time (s)."""

    ok: bool
    angle: float = float("nan")
    error_type: str = ""
    reason: str = ""
    load_fraction: float = float("nan")
    iterations: int = 0
    message: str = ""
    seconds: float = 0.0

    @classmethod
    def failed(cls, err: Exception, seconds: float) -> Outcome:
        return cls(False, error_type=type(err).__name__,
                   reason=str(getattr(err, "reason", err)),
                   load_fraction=float(getattr(err, "load_fraction", np.nan)),
                   iterations=int(getattr(err, "iterations", 0)), message=str(err),
                   seconds=seconds)

    def error(self) -> Exception:
        """The exception of a failed solve (the same type and message as raised)."""
        if self.error_type == "FoldSolveError":
            return FoldSolveError(self.reason, self.load_fraction, self.iterations)
        return ValueError(self.message)

    def value(self) -> float:
        """The angle, or raise the failure."""
        if not self.ok:
            raise self.error()
        return self.angle

    def store_kwargs(self) -> dict:
        if self.ok:
            return {"output": self.angle, "duration": self.seconds}
        info = {"reason": self.reason, "load_fraction": self.load_fraction,
                "iterations": self.iterations, "message": self.message}
        return {"error_type": self.error_type, "error_message": json.dumps(info),
                "duration": self.seconds}

    @classmethod
    def from_record(cls, rec) -> Outcome:
        if rec.ok:
            return cls(True, float(rec.output), seconds=float(rec.duration))
        info = json.loads(rec.error_message)
        return cls(False, error_type=rec.error_type, reason=info["reason"],
                   load_fraction=float(info["load_fraction"]),
                   iterations=int(info["iterations"]), message=info["message"],
                   seconds=float(rec.duration))


@functools.lru_cache(maxsize=1)
def _models() -> tuple[FoldModel, PathModel]:
    """This process's solvers (from rest: reusing them does not change any number)."""
    return FoldModel(warm=None), PathModel()


def solve_point(point: Point, full: bool = False):
    """Solve ``point`` (runs in a worker): ``(Outcome, FoldResult or None)``.

    ``full`` also returns the solved hinge (for the deformed-shape figure).
    """
    fm, pm = _models()
    t0 = time.perf_counter()
    try:
        if point.kind == "path":
            res = pm.solve(point.cooling_path(), **dict(point.params))
        else:
            res = fm.solve(**dict(point.params))
    except (FoldSolveError, ValueError) as err:
        return Outcome.failed(err, time.perf_counter() - t0), None
    return Outcome(True, res.angle_deg, seconds=time.perf_counter() - t0), (res if full else None)


class MemoAngle:
    """``angle(**params)`` for :func:`studies.calibrate.calibrate`: known points are looked
    up, new ones solved (and kept in :attr:`new`); a failure is raised as it was.

    Parameters
    ----------
    known : dict of Point to Outcome
    path : CoolingPath, optional
        Solve the cooling path instead of the hyperelastic fold.
    """

    def __init__(self, known: dict | None = None, path: CoolingPath | None = None):
        self.known = dict(known or {})
        self.path = path
        self.new: dict[Point, Outcome] = {}

    def angle(self, **params) -> float:
        p = Point.of(params, self.path)
        out = self.known.get(p)
        if out is None:
            out, _ = solve_point(p)
            self.known[p] = self.new[p] = out
        return out.value()


def calibration_task(cfg, path: CoolingPath | None, known: dict):
    """Run one calibration on memoised solves (a worker task).

    Returns ``(CalibrationResult or the exception it raised, new outcomes, seconds)``.
    """
    from .calibrate import calibrate

    t0 = time.perf_counter()
    memo = MemoAngle(known, path)
    try:
        res = calibrate(cfg, model=memo)
    except (FoldSolveError, ValueError) as err:
        res = err
    return res, memo.new, time.perf_counter() - t0


@dataclass
class Solves:
    """Outcomes of the points of one run, backed by an optional run store.

    Attributes
    ----------
    outcomes : dict of Point to Outcome
    results : dict of Point to FoldResult
        Full solutions asked for (``full=True``).
    stored : frozenset of Point
        The points read from the run store by :meth:`preload` (before this run solved any).
    """

    store: object = None
    outcomes: dict = field(default_factory=dict)
    results: dict = field(default_factory=dict)
    stored: frozenset = frozenset()

    @property
    def computed(self) -> int:
        """Points solved in this run."""
        return len(self.outcomes) - len(self.stored)

    def preload(self) -> None:
        """Read every stored point of this model version (a warm run solves nothing)."""
        if self.store is None:
            return
        for kind in ("fold", "path"):
            for rec in self.store.records(_model_id(kind)):
                self.outcomes[Point.from_store(kind, rec.params)] = Outcome.from_record(rec)
        self.stored = frozenset(self.outcomes)

    def add(self, point: Point, outcome: Outcome) -> None:
        if point in self.outcomes:
            return
        self.outcomes[point] = outcome
        if self.store is not None:
            self.store.put(point.model_id, point.store_params(), **outcome.store_kwargs())

    def record(self, tag: str, params: dict):
        """The store's record of a whole task ``tag`` (e.g. a 3D solve), or None."""
        return None if self.store is None else self.store.get(_model_id(tag), params)

    def put_record(self, tag: str, params: dict, **kw) -> None:
        """Store a whole task's result (``RunStore.put`` keywords) under ``tag``."""
        if self.store is not None:
            self.store.put(_model_id(tag), params, **kw)

    def close(self) -> None:
        """Close the run store (if any)."""
        if self.store is not None:
            self.store.close()

    def __getitem__(self, point: Point) -> Outcome:
        return self.outcomes[point]

    def __contains__(self, point: Point) -> bool:
        return point in self.outcomes


class Scheduler:
    """Point solves and tasks on ``executor``, with callbacks when they finish.

    ``need(points)`` queues the points not yet known or queued; ``task(fn, ..., then=cb)``
    queues a whole task and calls ``cb(result)`` in this thread when it is done (``cb`` may
    queue more); :meth:`run` waits until nothing is left. ``progress`` (a
    :class:`studies.progress.StudyProgress` or None) advances by one per point and by
    ``weight`` per task.
    """

    def __init__(self, executor, solves: Solves, progress=None):
        self.ex, self.solves, self.bar = executor, solves, progress
        self._pending: dict[cf.Future, Callable] = {}
        self._queued: set = set()

    def _grow(self, n: int) -> None:
        if self.bar is not None and n:
            self.bar.grow(n)

    def need(self, points: Iterable[Point], full: bool = False) -> int:
        """Queue the solves of ``points`` not known yet; returns how many were queued."""
        n = 0
        for p in dict.fromkeys(points):
            if (p in self.solves and not full) or (p, full) in self._queued or \
                    (not full and (p, True) in self._queued):
                continue
            if full and p in self.solves.results:
                continue
            self._queued.add((p, full))
            fut = self.ex.submit(solve_point, p, full)
            self._pending[fut] = functools.partial(self._point_done, p, full)
            n += 1
        self._grow(n)
        return n

    def _point_done(self, point: Point, full: bool, result) -> None:
        outcome, res = result
        self.solves.add(point, outcome)
        if res is not None:
            self.solves.results[point] = res
        if self.bar is not None:
            self.bar.update(1)

    def task(self, fn, *args, then: Callable | None = None, weight: int = 1) -> None:
        """Queue ``fn(*args)``; ``then(result)`` runs here when it finishes."""
        fut = self.ex.submit(fn, *args)
        self._grow(weight)

        def done(result):
            if self.bar is not None:
                self.bar.update(weight)
            if then is not None:
                then(result)

        self._pending[fut] = done

    def run(self) -> None:
        """Wait for every queued solve and task (and what their callbacks queue)."""
        while self._pending:
            done, _ = cf.wait(list(self._pending), return_when=cf.FIRST_COMPLETED)
            for fut in done:
                callback = self._pending.pop(fut)
                callback(fut.result())
