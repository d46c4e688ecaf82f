"""Small array and JSON helpers shared by the modules of :mod:`uq.discrepancy`."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from . import stattests

__all__ = ["fnum", "flist", "as_vector", "m2ll_aicc"]


def fnum(x: Any) -> float | None:
    """Plain float for JSON (NaN and inf become None)."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def flist(a: Any) -> list[float | None]:
    """Flat list of :func:`fnum` values."""
    return [fnum(v) for v in np.asarray(a, dtype=float).ravel()]


def as_vector(name: str, a: Any, n: int | None = None, *, positive: bool = False) -> np.ndarray:
    """Finite 1-D float array (a scalar is broadcast to ``n``).

    Raises
    ------
    ValueError
        Wrong shape or length, a non-finite entry, or (``positive``) an entry <= 0; the
        message names ``name`` and the index.
    """
    v = np.asarray(a, dtype=float)
    if v.ndim == 0 and n is not None:
        v = np.full(n, float(v))
    if v.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional, got shape {v.shape}")
    if n is not None and v.size != n:
        raise ValueError(f"{name} has {v.size} entries, expected {n}")
    bad = np.flatnonzero(~np.isfinite(v))
    if bad.size:
        raise ValueError(f"{name}[{bad[0]}] is not finite ({v[bad[0]]})")
    if positive:
        bad = np.flatnonzero(v <= 0)
        if bad.size:
            raise ValueError(f"{name}[{bad[0]}] must be > 0, got {v[bad[0]]}")
    return v


def m2ll_aicc(
    chi2: float, n: int, k: int, s: np.ndarray, sigma_known: bool
) -> tuple[float, float, int]:
    """``(-2 log L, AICc, n_par)`` of a fit with weighted RSS ``chi2`` and ``k`` parameters."""
    lvs = float(np.sum(np.log(s**2)))
    m2ll = stattests.gaussian_m2ll(chi2, n, lvs, sigma_known=sigma_known)
    n_par = k + (0 if sigma_known else 1)
    return m2ll, stattests.aicc(m2ll, n_par, n), n_par
