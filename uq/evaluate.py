"""Evaluate a model on a design, in parallel, through a run store.

:func:`evaluate` is the only place in :mod:`uq` that calls a model. It takes any callable
``f(**params)`` returning a float (or a 1-D array of outputs), asks the store for what is
already known, computes only the rest, and commits every result to the store as soon as it
completes: a killed run loses nothing that finished, and the rerun repeats nothing.

Executors (one vocabulary, :mod:`uq.executors`)
---------
``executor=None`` or ``"local"`` (``"local:<n>"``: n workers)
    A local process pool with ``os.cpu_count()`` workers whose workers die with this process,
    created for the call and shut down afterwards (``f`` must be picklable: a module-level
    function or a picklable callable object).
``executor="serial"``
    In-process loop (no pickling, easiest to debug).
``executor="dask:<address>"``
    A ``distributed.Client`` opened for the call (the scheduler must be trusted).
any object with ``submit(fn, *args)``
    A :class:`concurrent.futures.Executor` (process or thread pool, an MPI pool, ...) or a
    Dask ``distributed.Client`` to go beyond one machine::

        from distributed import Client
        client = Client("tcp://scheduler:8786")   # or Client() for a local cluster
        ev = evaluate(f, design, executor=client, store=store)

    Futures are collected with ``concurrent.futures.as_completed`` when they are standard
    futures, and otherwise with the ``as_completed`` of the package that defines them (so
    ``distributed.as_completed`` for Dask futures): plain duck typing, Dask is not imported
    by :mod:`uq`. The store is only touched by the calling process.

Results are bitwise identical whichever executor is used and whether or not they come from
the store (outputs are stored as ``repr`` floats, which round-trip exactly).

Failures
--------
An exception raised by the model inside an evaluation is caught, logged (warning) with the
parameters, stored as a failure (error type and message) and reported in the
:class:`Evaluation` (``failed`` mask, NaN outputs); the remaining evaluations go on.
``MemoryError`` and ``OSError`` are the machine's trouble, not the model's answer: they fail
the row in this run but are never stored. ``retry_failed=True`` recomputes stored failures.

Vectorised models
-----------------
A :class:`~uq.Batch` wraps ``fn(X, **fixed) -> array`` (rows of inputs in, one output row per
input row out; NaN rows are failures): same store semantics, one call per block of rows.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from .batch import Batch, Outcome
from .executors import parse_executor
from .runner import WorkerLost, compute
from .sampling import Design
from .store import RunStore, record_key

logger = logging.getLogger(__name__)

__all__ = ["Evaluation", "evaluate", "default_model_id", "code_hash", "WorkerLost"]

@dataclass(frozen=True)
class Evaluation:
    """Model outputs on a set of inputs.

    Attributes
    ----------
    inputs : ndarray, shape (n, d)
        Values of the varying inputs (the design's ``values``).
    names : tuple of str
        Input names, one per column of ``inputs``.
    outputs : ndarray, shape (n,) or (n, k)
        Model outputs, ``(n,)`` for a scalar model and ``(n, k)`` for a model returning ``k``
        values; NaN in the rows of failed evaluations.
    failed : ndarray of bool, shape (n,)
        True where the model raised.
    error_types, error_messages : tuple of (str or None)
        Exception class name and message per row (None for successes).
    model_id : str
        Identity/version string used for the store keys.
    n_computed : int
        Number of model calls made by this :func:`evaluate` call.
    n_from_store : int
        Number of rows answered by records already in the store.
    params : tuple of dict
        The full keyword arguments of every row (fixed parameters included).
    durations : tuple of float
        Seconds of each row's model call as first computed (for rows answered by the store,
        the duration stored with the record): the cost of a cold run, also on a warm one.
    """

    inputs: np.ndarray
    names: tuple[str, ...]
    outputs: np.ndarray
    failed: np.ndarray
    error_types: tuple[str | None, ...]
    error_messages: tuple[str | None, ...]
    model_id: str
    n_computed: int
    n_from_store: int
    params: tuple[dict[str, Any], ...] = ()
    durations: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        for name in ("inputs", "outputs", "failed"):
            a = np.asarray(getattr(self, name))
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    @property
    def n(self) -> int:
        """Number of rows."""
        return self.failed.shape[0]

    @property
    def n_failed(self) -> int:
        """Number of failed evaluations."""
        return int(self.failed.sum())

    @property
    def seconds(self) -> float:
        """Sum of :attr:`durations`: model time of the rows as first computed (s)."""
        return float(sum(self.durations))

    @property
    def n_ok(self) -> int:
        """Number of successful evaluations."""
        return self.n - self.n_failed

    @property
    def n_outputs(self) -> int:
        """Number of model outputs ``k`` (1 for a scalar model)."""
        return 1 if self.outputs.ndim == 1 else self.outputs.shape[1]

    def output(self, index: int | None = None) -> np.ndarray:
        """One output column, shape (n,): the outputs themselves for a scalar model."""
        if self.outputs.ndim == 1:
            if index not in (None, 0):
                raise ValueError(f"output index must be 0 or None for a scalar model, got {index}")
            return self.outputs
        if index is None:
            raise ValueError(
                f"the model has {self.n_outputs} outputs: choose one with output=<index>"
            )
        if not 0 <= index < self.n_outputs:
            raise ValueError(f"output index must be in [0, {self.n_outputs}), got {index}")
        return self.outputs[:, index]

    def concat(self, other: Evaluation) -> Evaluation:
        """This evaluation followed by ``other`` (same model, names and output width)."""
        if other.names != self.names or other.model_id != self.model_id:
            raise ValueError("Evaluation.concat: names and model_id must match")
        if self.outputs.shape[1:] != other.outputs.shape[1:]:
            raise ValueError("Evaluation.concat: output widths differ")
        return Evaluation(
            inputs=np.vstack([self.inputs, other.inputs]),
            names=self.names,
            outputs=np.concatenate([self.outputs, other.outputs]),
            failed=np.concatenate([self.failed, other.failed]),
            error_types=self.error_types + other.error_types,
            error_messages=self.error_messages + other.error_messages,
            model_id=self.model_id,
            n_computed=self.n_computed + other.n_computed,
            n_from_store=self.n_from_store + other.n_from_store,
            params=self.params + other.params,
            durations=self.durations + other.durations,
        )

    def errors(self) -> pd.Series:
        """Counts of failures by error type."""
        types = [t for t in self.error_types if t is not None]
        return pd.Series(types, dtype=object).value_counts()

    def to_frame(self) -> pd.DataFrame:
        """One row per evaluation: inputs, output(s), failed, error."""
        df = pd.DataFrame(self.inputs, columns=list(self.names))
        if self.outputs.ndim == 1:
            df["output"] = self.outputs
        else:
            for j in range(self.outputs.shape[1]):
                df[f"output_{j}"] = self.outputs[:, j]
        df["failed"] = self.failed
        df["error_type"] = list(self.error_types)
        df["error_message"] = list(self.error_messages)
        return df

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable content (NaN outputs become None)."""
        outs = np.where(np.isnan(self.outputs), None, self.outputs).tolist()
        return {
            "model_id": self.model_id,
            "names": list(self.names),
            "inputs": self.inputs.tolist(),
            "outputs": outs,
            "failed": self.failed.tolist(),
            "error_types": list(self.error_types),
            "error_messages": list(self.error_messages),
            "n": self.n,
            "n_failed": self.n_failed,
            "n_computed": self.n_computed,
            "n_from_store": self.n_from_store,
            "seconds": self.seconds,
        }


def default_model_id(f: Callable[..., Any]) -> str:
    """``f.model_id`` if defined, else ``"<module>.<qualname>#<code hash>"``.

    The code hash (12 hex digits, :func:`code_hash`) covers the callable's own source (or
    byte code), its default arguments, closure values and, for :func:`functools.partial`, the
    bound arguments: editing the callable changes its store keys, so a store never returns
    numbers of an older version of it. Code that the callable *calls* is not hashed (as in
    ``joblib.Memory``): a model whose internals change should carry a ``model_id`` attribute
    or be evaluated with an explicit ``model_id`` naming its version (foldq's studies use
    :func:`foldq.studies.provenance.model_store_id`, a hash of the fold model's sources).
    """
    mid = getattr(f, "model_id", None)
    if isinstance(mid, str) and mid:
        return mid
    inner = getattr(f, "func", f)  # functools.partial
    module = getattr(inner, "__module__", None) or type(inner).__module__
    qual = getattr(inner, "__qualname__", None) or type(inner).__qualname__
    return f"{module}.{qual}#{code_hash(f)}"


def code_hash(f: Callable[..., Any]) -> str:
    """12 hex digits of SHA-256 over the code of callable ``f`` (see :func:`default_model_id`)."""
    import hashlib
    import inspect

    h = hashlib.sha256()

    def feed(obj: Any, depth: int = 0) -> None:
        if depth > 3:
            return
        if hasattr(obj, "func") and hasattr(obj, "args") and hasattr(obj, "keywords"):
            feed(obj.func, depth + 1)  # functools.partial: function and bound arguments
            h.update(repr((obj.args, sorted(obj.keywords.items()))).encode())
            return
        code = getattr(obj, "__code__", None)
        if code is None and not inspect.isroutine(obj) and callable(obj):
            obj = type(obj)  # a callable object: its class's code
        try:
            h.update(inspect.getsource(obj).encode())
        except (OSError, TypeError):
            if code is not None:
                h.update(code.co_code)
                h.update(repr(code.co_consts).encode())
                h.update(repr(code.co_names).encode())
            else:
                h.update(repr(obj).encode())
        h.update(repr(getattr(obj, "__defaults__", None)).encode())
        h.update(repr(getattr(obj, "__kwdefaults__", None)).encode())
        for cell in getattr(obj, "__closure__", None) or ():
            try:
                value = cell.cell_contents
            except ValueError:  # empty cell
                continue
            if callable(value):
                feed(value, depth + 1)
            else:
                h.update(repr(value).encode())

    feed(f)
    return h.hexdigest()[:12]


def _params_and_inputs(
    samples: Design | Sequence[Mapping[str, Any]],
) -> tuple[list[dict[str, Any]], np.ndarray, tuple[str, ...]]:
    if isinstance(samples, Design):
        return samples.as_dicts(), np.array(samples.values), samples.names
    params = [dict(p) for p in samples]
    if not params:
        return [], np.empty((0, 0)), ()
    names = tuple(
        k
        for k, v in params[0].items()
        if all(
            isinstance(p.get(k), (int, float, np.integer, np.floating))
            and not isinstance(p.get(k), bool)
            for p in params
        )
    )
    inputs = np.array([[float(p[k]) for k in names] for p in params], dtype=float)
    return params, inputs.reshape(len(params), len(names)), names


def _model_id(f: Any, model_id: str | None) -> str:
    if model_id is not None:
        mid = model_id
    elif isinstance(f, Batch):
        mid = f.model_id or default_model_id(f.fn)
    else:
        mid = default_model_id(f)
    if not isinstance(mid, str) or not mid:
        raise ValueError(f"model_id must be a non-empty string, got {mid!r}")
    return mid


def evaluate(
    f: Callable[..., Any] | Batch,
    samples: Design | Sequence[Mapping[str, Any]],
    executor: Any = None,
    store: RunStore | None = None,
    progress: Any = True,
    model_id: str | None = None,
    *,
    retry_failed: bool = False,
    chunksize: int = 1,
    max_workers: int | None = None,
) -> Evaluation:
    """Evaluate ``f(**params)`` (or a :class:`~uq.Batch` model) on every point of ``samples``.

    Parameters
    ----------
    f : callable or Batch
        The model: ``f(**params) -> float`` or a 1-D array of ``k`` outputs; or a
        :class:`~uq.Batch` wrapping a vectorised ``fn(X, **fixed) -> array``.
    samples : Design or sequence of dict
        Points to evaluate; a :class:`~uq.sampling.Design` contributes its fixed parameters.
    executor : None, str or executor-like
        ``"serial"``, ``"local"`` (= None), ``"local:<n>"``, ``"dask:<address>"`` or any
        object with ``submit`` (see :mod:`uq.executors`); a pool or client opened here is
        closed before returning.
    store : RunStore, optional
        Run store; only points it lacks are computed, each committed as it completes.
    progress : bool or tqdm-like
        Show a tqdm progress bar (only when at least 20 evaluations are computed); an object
        with ``update(n)`` (a caller's overall bar) is advanced instead and left open.
        Failures are logged once per call as one summary warning (each at DEBUG).
    model_id : str, optional
        Identity and version of the model for the store keys; default
        :func:`default_model_id` (qualified name plus a hash of the callable's code).
    retry_failed : bool
        Recompute points whose stored record is a failure (default: reuse the failure).
    chunksize : int
        Points per submitted task of a per-point model (> 1 amortises executor overhead for
        cheap models; each finished chunk is committed at once).
    max_workers : int, optional
        Size of the default process pool (default ``os.cpu_count()``).

    Returns
    -------
    Evaluation

    Notes
    -----
    ``MemoryError`` and ``OSError`` raised by the model are transient: the row is failed in
    this :class:`Evaluation` but nothing is stored, so a rerun computes it. A worker that dies
    raises :class:`WorkerLost`; an interrupt (``KeyboardInterrupt``, ``SystemExit`` from a
    signal handler) kills the workers of a pool opened here and propagates.
    """
    spec = parse_executor(executor, "executor")
    if isinstance(chunksize, bool) or not isinstance(chunksize, int) or chunksize < 1:
        raise ValueError(f"chunksize must be an integer >= 1, got {chunksize!r}")
    if not callable(f):
        raise ValueError(f"f must be callable, got {type(f).__name__}")
    mid = _model_id(f, model_id)
    params, inputs, names = _params_and_inputs(samples)
    n = len(params)

    outcomes: list[Outcome | None] = [None] * n
    n_from_store = 0
    if store is not None:
        for i, rec in enumerate(store.get_many(mid, params)):
            if rec is not None and (rec.ok or not retry_failed):
                outcomes[i] = (rec.ok, rec.output, rec.error_type, rec.error_message,
                               float(rec.duration), False)
                n_from_store += 1

    # rows still to compute; with a store, identical points are computed once
    groups: dict[Any, list[int]] = {}
    for i in (i for i in range(n) if outcomes[i] is None):
        groups.setdefault(record_key(mid, params[i]) if store is not None else i, []).append(i)
    rows = list(groups.values())
    logger.info("evaluate %s: %d points, %d from store, %d to compute (executor %s)", mid, n,
                n_from_store, len(rows), spec)
    if rows:
        compute(f, spec, params, rows, outcomes, store, mid, progress, chunksize, max_workers)
    return _assemble(outcomes, params, inputs, names, mid, len(rows), n_from_store)


def _assemble(
    outcomes: list[Outcome | None],
    params: list[dict[str, Any]],
    inputs: np.ndarray,
    names: tuple[str, ...],
    mid: str,
    n_computed: int,
    n_from_store: int,
) -> Evaluation:
    n = len(outcomes)
    widths = {
        (None if not isinstance(o[1], list) else len(o[1])) for o in outcomes if o and o[0]
    }
    if len(widths) > 1:
        raise ValueError(
            f"model {mid} returned outputs of different shapes {sorted(map(str, widths))}; "
            "it must always return a float or always a 1-D array of the same length"
        )
    width = widths.pop() if widths else None
    outputs = np.full((n,) if width is None else (n, width), np.nan)
    failed = np.zeros(n, dtype=bool)
    etypes: list[str | None] = []
    emsgs: list[str | None] = []
    durations: list[float] = []
    for i, o in enumerate(outcomes):
        if o is None:  # pragma: no cover - internal invariant
            raise RuntimeError(f"row {i} was never evaluated")
        ok, y, etype, emsg = o[:4]
        if ok:
            outputs[i] = y
        else:
            failed[i] = True
        etypes.append(etype)
        emsgs.append(emsg)
        durations.append(float(o[4]))
    return Evaluation(
        inputs=inputs,
        names=names,
        outputs=outputs,
        failed=failed,
        error_types=tuple(etypes),
        error_messages=tuple(emsgs),
        model_id=mid,
        n_computed=n_computed,
        n_from_store=n_from_store,
        params=tuple(params),
        durations=tuple(durations),
    )
