"""Vectorised models: :class:`Batch` wraps ``f(samples_array) -> array`` for :func:`uq.evaluate`.

A batch model computes many points in one call (e.g. a fold-model design solved with warm
starts in one process). :func:`uq.evaluate` treats it exactly like a per-point model: points
already in the run store are not recomputed, each finished block of rows is committed, and a
row whose output holds NaN is a failure with a reason (stored as such).

Examples
--------
>>> import numpy as np
>>> from foldq import uq
>>> sq = uq.Batch(lambda X: X[:, 0] ** 2 + X[:, 1], names=("a", "b"), model_id="sq@1")
>>> ev = uq.evaluate(sq, [{"a": 1.0, "b": 2.0}, {"a": 3.0, "b": 0.5}], executor="serial",
...                  progress=False)
>>> ev.outputs.tolist()
[3.0, 9.5]
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Batch", "TRANSIENT"]

#: Exceptions that say something about the machine, not about the model at these inputs:
#: never stored as results (the row is reported failed in this run and recomputed next run).
TRANSIENT: tuple[type[BaseException], ...] = (MemoryError, OSError)

# an outcome: (ok, output, error_type, error_message, duration, transient)
Outcome = tuple[bool, Any, str | None, str | None, float, bool]


@dataclass(frozen=True)
class Batch:
    """A vectorised model for :func:`uq.evaluate`.

    Parameters
    ----------
    fn : callable
        ``fn(X, **fixed) -> Y``: ``X`` of shape ``(m, len(names))`` holds the values of
        ``names`` (columns in that order); ``fixed`` are the other keyword parameters, the same
        for every row of one call. ``Y`` has shape ``(m,)`` or ``(m, k)``; a row with a NaN is a
        failure. ``fn`` may instead return ``(Y, reasons)`` with ``reasons`` a sequence of
        ``m`` failure messages (str, an exception, or None / "" for a good row).
    names : sequence of str
        The parameters that vary row by row (at least one, distinct).
    model_id : str, optional
        Identity and version for the run store (see :func:`uq.default_model_id`).
    max_rows : int, optional
        Rows per call of ``fn`` (default: all of them in serial, split evenly over the workers
        of a pool). Each finished call is committed to the store.
    """

    fn: Callable[..., Any]
    names: tuple[str, ...]
    model_id: str | None = None
    max_rows: int | None = None

    def __post_init__(self) -> None:
        if not callable(self.fn):
            raise ValueError(f"Batch.fn must be callable, got {type(self.fn).__name__}")
        names = (self.names,) if isinstance(self.names, str) else tuple(self.names)
        if not names or not all(isinstance(n, str) and n for n in names):
            raise ValueError(f"Batch.names must be a non-empty sequence of names, got {names!r}")
        if len(set(names)) != len(names):
            raise ValueError(f"Batch.names must be distinct, got {names!r}")
        object.__setattr__(self, "names", names)
        if self.model_id is not None and (not isinstance(self.model_id, str) or not self.model_id):
            raise ValueError(f"Batch.model_id must be a non-empty string, got {self.model_id!r}")
        m = self.max_rows
        if m is not None and (isinstance(m, bool) or not isinstance(m, int) or m < 1):
            raise ValueError(f"Batch.max_rows must be an integer >= 1 or None, got {m!r}")

    def __call__(self, **params: Any) -> Any:
        """Per-point use: one row through ``fn`` (raises if that row failed)."""
        x, fixed = self.split(params)
        out = run_block(self, x[None, :], fixed)[0]
        if not out[0]:
            raise RuntimeError(f"{out[2]}: {out[3]}")
        return out[1]

    def split(self, params: dict[str, Any]) -> tuple[np.ndarray, dict[str, Any]]:
        """The row of ``names`` values and the other (fixed) parameters of one point."""
        missing = [n for n in self.names if n not in params]
        if missing:
            raise ValueError(f"batch model input {missing[0]!r} (of Batch.names) is missing "
                             f"from the point {params!r}")
        try:
            x = np.array([float(params[n]) for n in self.names])
        except (TypeError, ValueError) as exc:
            raise ValueError(f"batch model inputs {self.names} must be numbers: {exc}") from None
        return x, {k: v for k, v in params.items() if k not in self.names}


def _reason(r: Any) -> tuple[str, str]:
    if isinstance(r, BaseException):
        return type(r).__name__, str(r)
    return "BatchFailure", str(r) if r else "the batch model returned NaN for this row"


def run_block(batch: Batch, X: np.ndarray, fixed: dict[str, Any]) -> list[Outcome]:
    """Evaluate one block of rows (runs in the worker); one outcome per row."""
    m = X.shape[0]
    t0 = time.perf_counter()
    try:
        res = batch.fn(X, **fixed)
    except TRANSIENT as exc:
        d = (time.perf_counter() - t0) / max(m, 1)
        return [(False, None, type(exc).__name__, str(exc), d, True)] * m
    except Exception as exc:  # the model's failure is data
        d = (time.perf_counter() - t0) / max(m, 1)
        return [(False, None, type(exc).__name__, str(exc), d, False)] * m
    d = (time.perf_counter() - t0) / max(m, 1)
    reasons: Sequence[Any] | None = None
    if isinstance(res, tuple) and len(res) == 2:
        res, reasons = res
        if len(reasons) != m:
            raise ValueError(f"batch model returned {len(reasons)} reasons for {m} rows")
    Y = np.asarray(res, dtype=float)
    if Y.ndim not in (1, 2) or Y.shape[0] != m:
        raise ValueError(f"batch model must return shape ({m},) or ({m}, k) for {m} rows, "
                         f"got {Y.shape}")
    out: list[Outcome] = []
    for i in range(m):
        row = Y[i]
        # a reason that is None or "" marks a good row (model.solve_batch uses "")
        bad = bool(np.isnan(row).any()) or (reasons is not None and bool(reasons[i]))
        if bad:
            etype, emsg = _reason(None if reasons is None else reasons[i])
            out.append((False, None, etype, emsg, d, False))
        else:
            out.append((True, float(row) if Y.ndim == 1 else [float(v) for v in row], None,
                        None, d, False))
    return out


def blocks(n_rows: int, batch: Batch, n_workers: int) -> list[slice]:
    """Row slices, one per call of ``fn``."""
    size = batch.max_rows or max(1, -(-n_rows // max(n_workers, 1)))
    return [slice(i, min(i + size, n_rows)) for i in range(0, n_rows, size)]
