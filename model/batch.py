"""A whole design of fold solves in one process: ``fold_angles(samples, names) -> angles``.

Every row is checked before any solve (one ValueError naming the row and the field). Rows are
then solved one at a time, each Newton solve starting from the solution of the *nearest
already solved row* on the same mesh topology (distance in the varied columns, each scaled by
its range over the design); a row whose warm start fails is stepped from rest, and a row that
still fails gets NaN and its reason.

Reproducibility of warm starts
------------------------------
* The order of the solves is a function of the *set* of rows, not of their order: rows are
  sorted by value (``np.lexsort``), the first solve of a topology is the row nearest the
  column medians, each next one is the unsolved row nearest to the rows before it (Prim's
  order on the design, ties broken by the sorted position), and it starts from the nearest
  row that converged. Permuting the rows of ``samples``
  therefore gives bit-identical results (checked in ``tests/test_model_batch.py``).
* A warm-started row converges to the same equilibrium as a cold solve, to Newton's tolerance
  (residual below ``SolverOptions.rtol = 1e-8`` of the swelling force), so its angle differs
  from the cold solve's in the last digits: measured 1.6e-7 deg at most on a 40-row random
  design over the paper's ranges (h_gel 0.55-0.95, h_pdms 0.35-0.5 mm, E_gel 22 +/- 4 kPa,
  swelling 0.9016 +/- 0.02), where the warm batch took 12 instead of 30 Newton iterations
  per row (median) and 2.4-2.8x less wall time (two runs on a shared machine). At that
  level a row's angle depends on the other rows of the design (adding a row may change its
  neighbours' angles by ~1e-7 deg).
  ``warm=False`` solves every row from rest: each angle then equals ``model.fold_angle``
  bit for bit.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from . import params as _params
from .fold import FoldModel
from .solver import FoldSolveError
from .spec import FoldSpec

__all__ = ["BatchResult", "FoldAngles", "fold_angles", "solve_batch"]

log = logging.getLogger(__name__)

#: Newton iterations allowed from a neighbour's solution before stepping from rest
#: (``SolverOptions.warm_max_iter``; the measured damped phase is 10-15 iterations).
WARM_MAX_ITER = 40


@dataclass(frozen=True)
class BatchResult:
    """Fold angles of a design, one entry per row of ``samples``.

    Attributes
    ----------
    names : tuple of str
        The varied parameters (columns of ``samples``).
    samples : ndarray, shape (n, len(names))
    angle_deg : ndarray, shape (n,)
        Fold angle (deg); NaN where the solve failed.
    reason : tuple of str
        Empty for a converged row, else the :class:`FoldSolveError` message.
    load_fraction : ndarray, shape (n,)
        1 for a converged row, else the fraction of the load reached.
    iterations : ndarray of int, shape (n,)
        Newton iterations.
    seconds : ndarray, shape (n,)
        Wall time of each solve (s).
    start : ndarray of int, shape (n,)
        Row whose solution was the initial guess (-1: stepped from rest).
    """

    names: tuple[str, ...]
    samples: np.ndarray
    angle_deg: np.ndarray
    reason: tuple[str, ...]
    load_fraction: np.ndarray
    iterations: np.ndarray
    seconds: np.ndarray
    start: np.ndarray

    @property
    def ok(self) -> np.ndarray:
        """Boolean mask of the converged rows."""
        return np.isfinite(self.angle_deg)

    def to_frame(self) -> pd.DataFrame:
        """One row per sample: the varied parameters, the angle and the solve's record."""
        df = pd.DataFrame(self.samples, columns=list(self.names))
        df["angle_deg"] = self.angle_deg
        df["reason"] = list(self.reason)
        df["load_fraction"] = self.load_fraction
        df["iterations"] = self.iterations
        df["seconds"] = self.seconds
        df["start"] = self.start
        return df


def _check(samples, names, fixed, invalid: str):
    """``(x, names, specs, reasons)``: rows as FoldSpecs (None and a reason for a bad row when
    ``invalid="nan"``)."""
    if invalid not in ("raise", "nan"):
        raise ValueError(f"invalid must be 'raise' or 'nan', got {invalid!r}")
    names = tuple(names)
    floats = _params.numeric_names()
    bad = [n for n in names if n not in floats]
    if bad:
        raise ValueError(f"names must be numeric fold parameters {list(floats)}, got {bad}")
    if len(set(names)) != len(names):
        raise ValueError(f"names must be distinct, got {list(names)}")
    fixed = dict(fixed or {})
    both = sorted(set(names) & set(fixed))
    if both:
        raise ValueError(f"fixed must not repeat the varied names, got {both}")
    x = np.asarray(samples, dtype=float)
    if x.ndim != 2 or x.shape[1] != len(names):
        raise ValueError(f"samples must have shape (n, {len(names)}) for names {list(names)}, "
                         f"got {np.shape(samples)}")
    specs: list[FoldSpec | None] = []
    reasons = [""] * x.shape[0]
    for i, row in enumerate(x):
        try:
            specs.append(FoldSpec.from_params({**fixed, **dict(zip(names, row.tolist(),
                                                                   strict=True))}))
        except ValueError as err:
            if invalid == "raise":
                raise ValueError(f"samples row {i}: {err}") from None
            specs.append(None)
            reasons[i] = f"invalid input: {err}"
    return x, names, specs, reasons


def _prim_order(z: np.ndarray) -> list[int]:
    """Solve order of the rows of ``z`` (rows already sorted): the row nearest the medians,
    then repeatedly the unsolved row nearest to any row already in the order."""
    n = z.shape[0]
    first = int(np.argmin(np.sum((z - np.median(z, axis=0)) ** 2, axis=1)))
    order = [first]
    best = np.sum((z - z[first]) ** 2, axis=1)
    done = np.zeros(n, dtype=bool)
    done[first] = True
    for _ in range(n - 1):
        j = int(np.argmin(np.where(done, np.inf, best)))
        order.append(j)
        done[j] = True
        best = np.minimum(best, np.sum((z - z[j]) ** 2, axis=1))
    return order


def _nearest(z: np.ndarray, k: int, solved: list[int]) -> int:
    """The solved row nearest to row ``k`` (-1 if none; ties: the earliest solved)."""
    if not solved:
        return -1
    d = np.sum((z[solved] - z[k]) ** 2, axis=1)
    return solved[int(np.argmin(d))]


def solve_batch(
    samples: np.ndarray,
    names: Sequence[str],
    fixed: Mapping | None = None,
    warm: bool = True,
    model: FoldModel | None = None,
    invalid: str = "raise",
) -> BatchResult:
    """Fold angles of every row of ``samples`` in this process (see the module docstring).

    Parameters
    ----------
    samples : array_like, shape (n, len(names))
        Values of the varied parameters (their units: ``model.params``).
    names : sequence of str
        Numeric fold parameters, one per column.
    fixed : mapping, optional
        Other fold parameters, the same for every row (defaults: ``model.defaults()``).
    warm : bool
        Start each solve from the nearest solved row's solution (True) or from rest (False).
    model : FoldModel, optional
        Solver cache to use (default: a new one); its own ``warm`` policy is not used.
    invalid : {"raise", "nan"}
        A row outside the parameter ranges raises before any solve (``"raise"``), or is a NaN
        row with the ValueError's message as its reason, never solved (``"nan"``: for sampled
        designs whose distribution tails leave the model's range).

    Returns
    -------
    BatchResult

    Raises
    ------
    ValueError
        Before any solve: bad names, shape, or (``invalid="raise"``) a row outside the
        parameter ranges, naming the row and the field. Solve failures are never raised: they
        are NaN rows with a reason.
    """
    x, names, specs, reason = _check(samples, names, fixed, invalid)
    n = x.shape[0]
    if warm:  # give Newton room to turn quadratic from a neighbour's solution
        specs = [None if s is None else
                 replace(s, options=replace(s.options, warm_max_iter=WARM_MAX_ITER))
                 for s in specs]
    fm = model or FoldModel(warm=None)
    out = {"angle": np.full(n, np.nan), "frac": np.zeros(n), "iters": np.zeros(n, dtype=int),
           "secs": np.zeros(n), "start": np.full(n, -1), "reason": reason}
    ok = np.array([s is not None for s in specs], dtype=bool)
    valid = np.flatnonzero(ok)
    xv = x[valid]
    sort = valid[np.lexsort(xv.T[::-1])]  # numbering by value: the row order does not matter
    span = np.ptp(xv, axis=0) if valid.size else np.ones(len(names))
    lo = xv.min(axis=0) if valid.size else np.zeros(len(names))
    z = (x[sort] - lo) / np.where(span > 0, span, 1.0)
    groups: dict = {}
    for k, i in enumerate(sort):
        groups.setdefault(fm.topology(specs[i]), []).append(k)
    for group in groups.values():
        order = [group[o] for o in _prim_order(z[group])] if warm else group
        _solve_group(fm, order, sort, z, specs, warm, out)
    return BatchResult(names=names, samples=x, angle_deg=out["angle"],
                       reason=tuple(out["reason"]), load_fraction=out["frac"],
                       iterations=out["iters"], seconds=out["secs"], start=out["start"])


def _solve_group(fm, order, sort, z, specs, warm, out) -> None:
    """Solve the rows ``sort[k]`` for ``k`` in ``order`` (one topology), filling ``out``."""
    solved: list[int] = []  # positions (in sorted numbering) with a converged state
    states: dict[int, np.ndarray] = {}
    for k in order:
        i = int(sort[k])
        pk = _nearest(z, k, solved) if warm else -1
        t0 = time.perf_counter()
        try:
            res = fm.solve_spec(specs[i], u0=states.get(pk))
        except FoldSolveError as err:
            out["reason"][i] = str(err)
            out["frac"][i], out["iters"][i] = err.load_fraction, err.iterations
            log.debug("batch row %d failed: %s", i, err)
        else:
            out["angle"][i], out["frac"][i] = res.angle_deg, 1.0
            out["iters"][i] = res.stats.iterations
            out["start"][i] = int(sort[pk]) if pk >= 0 else -1
            solved.append(k)
            states[k] = res.state
        out["secs"][i] = time.perf_counter() - t0


@dataclass(frozen=True)
class FoldAngles:
    """The fold model as a vectorised model: ``FoldAngles(names)(X, **fixed) -> (Y, reasons)``.

    The shape ``uq.Batch`` expects (``model`` does not import ``uq``): ``X`` of shape
    ``(m, len(names))``, ``Y`` the angles (deg, NaN for failed or invalid rows), ``reasons``
    None for a good row, else the failure message. Picklable (process pools).

    Attributes
    ----------
    names : tuple of str
    warm : bool
    invalid : {"nan", "raise"}
        Rows outside the parameter ranges (default: NaN with a reason, see :func:`solve_batch`).
    """

    names: tuple[str, ...]
    warm: bool = True
    invalid: str = "nan"

    def __call__(self, X, **fixed):
        r = solve_batch(X, self.names, fixed, self.warm, invalid=self.invalid)
        return r.angle_deg, [m or None for m in r.reason]


def fold_angles(
    samples: np.ndarray,
    names: Sequence[str],
    fixed: Mapping | None = None,
    warm: bool = True,
    invalid: str = "raise",
) -> np.ndarray:
    """Fold angles (deg) of every row of ``samples``; NaN where the solve failed.

    The vectorised form of :func:`model.fold_angle` for a whole design in one process, with
    warm starts from the nearest solved row (see the module docstring for what that does to
    reproducibility). :func:`solve_batch` returns the same angles with the failure reasons.

    Parameters
    ----------
    samples : array_like, shape (n, len(names))
    names : sequence of str
        Numeric fold parameters, one per column (e.g. ``("h_gel", "h_pdms")``).
    fixed : mapping, optional
        Other fold parameters shared by every row.
    warm : bool
    invalid : {"raise", "nan"}
        See :func:`solve_batch`.

    Returns
    -------
    ndarray, shape (n,)
    """
    return solve_batch(samples, names, fixed, warm, invalid=invalid).angle_deg
