"""Candidate model extensions: the spec (:class:`Candidate`) and a memoising wrapper.

A candidate is a model extension with 1 or 2 parameters, nested in the baseline: at its
``null`` parameter values it reproduces the baseline prediction. The engine never sees the
physical model, only ``predict(theta) -> y_hat`` for all samples.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Candidate", "MemoModel"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class Candidate:
    """A model extension with 1 or 2 physical parameters, nested in the baseline.

    Parameters
    ----------
    name : str
        Identifier, e.g. ``"gel_modulus_scale"``.
    params : tuple of str
        Parameter names, length ``k``.
    x0 : tuple of float
        Starting values, length ``k``, inside ``bounds``.
    bounds : tuple of (float, float)
        Closed box ``(lo, hi)`` for each parameter (``-inf``/``inf`` allowed).
    null : tuple of float
        Parameter values at which the extension reduces to the baseline. A null
        value equal to a bound makes the LR test one-sided (chi-bar-square).
    predict : callable
        ``predict(theta) -> y_hat`` with ``theta`` of shape (k,) and ``y_hat`` of
        shape (n,) for *all* samples (same units as the data).
    story : str
        One-line physical explanation.
    diff_step : float, optional
        Relative finite-difference step for the Jacobian (``least_squares``
        convention); raise it above the default ``~1.5e-8`` when ``predict`` is a
        noisy surrogate.
    """

    name: str
    params: tuple[str, ...]
    x0: tuple[float, ...]
    bounds: tuple[tuple[float, float], ...]
    null: tuple[float, ...]
    predict: Callable[[np.ndarray], np.ndarray] = field(repr=False, compare=False)
    story: str = ""
    diff_step: float | None = None

    def __post_init__(self) -> None:
        params = tuple(str(p) for p in self.params)
        k = len(params)
        if k < 1:
            raise ValueError(f"candidate {self.name!r}: params must not be empty")
        if len(set(params)) != k:
            raise ValueError(f"candidate {self.name!r}: duplicated parameter names {params}")
        x0 = tuple(float(v) for v in self.x0)
        null = tuple(float(v) for v in self.null)
        bounds = tuple((float(b[0]), float(b[1])) for b in self.bounds)
        for label, seq in (("x0", x0), ("null", null), ("bounds", bounds)):
            if len(seq) != k:
                raise ValueError(
                    f"candidate {self.name!r}: {label} has {len(seq)} entries, expected {k}"
                )
        for p, (lo, hi), a, b in zip(params, bounds, x0, null, strict=True):
            if not lo < hi:
                raise ValueError(f"candidate {self.name!r}: bounds of {p!r} must satisfy lo < hi")
            if not lo <= a <= hi:
                raise ValueError(f"candidate {self.name!r}: x0 of {p!r} = {a} outside bounds")
            if not lo <= b <= hi:
                raise ValueError(f"candidate {self.name!r}: null of {p!r} = {b} outside bounds")
        if not callable(self.predict):
            raise ValueError(f"candidate {self.name!r}: predict must be callable")
        object.__setattr__(self, "params", params)
        object.__setattr__(self, "x0", x0)
        object.__setattr__(self, "null", null)
        object.__setattr__(self, "bounds", bounds)

    @property
    def k(self) -> int:
        """Number of parameters."""
        return len(self.params)

    @property
    def null_on_bound(self) -> tuple[bool, ...]:
        """Whether each null value lies on a bound (one-sided alternative)."""
        return tuple(v in b for v, b in zip(self.null, self.bounds, strict=True))


class MemoModel:
    """Counting, memoising wrapper around ``Candidate.predict`` (outputs shape-checked)."""

    def __init__(self, cand: Candidate, n: int) -> None:
        self.cand = cand
        self.n = n
        self.calls = 0
        self._cache: dict[bytes, np.ndarray] = {}

    def __call__(self, theta: np.ndarray) -> np.ndarray:
        theta = np.ascontiguousarray(theta, dtype=float)
        key = theta.tobytes()
        out = self._cache.get(key)
        if out is not None:
            return out
        try:
            out = np.asarray(self.cand.predict(theta.copy()), dtype=float)
        except Exception:
            logger.error(
                "candidate %r: predict failed at %s",
                self.cand.name,
                dict(zip(self.cand.params, theta.tolist(), strict=True)),
            )
            raise
        self.calls += 1
        if out.shape != (self.n,):
            raise ValueError(
                f"candidate {self.cand.name!r}: predict returned shape {out.shape}, "
                f"expected ({self.n},)"
            )
        out.setflags(write=False)
        self._cache[key] = out
        return out

