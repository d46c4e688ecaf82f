"""Orthonormal polynomial bases of the PCE germ: multi-indices, design matrices, Sobol' indices.

The germ of each input is a standard normal (probabilists' Hermite polynomials
``He_k / sqrt(k!)``) or a uniform variable on [-1, 1] (Legendre polynomials
``sqrt(2 k + 1) P_k``); both families are orthonormal under their germ. Values are computed
by the three-term recurrences (stable at high degree, unlike a monomial expansion) and agree
with ``chaospy.generate_expansion(..., normed=True)`` (checked in the tests).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import chaospy
import numpy as np

__all__ = [
    "germ_distribution",
    "germ_kinds",
    "multi_indices",
    "univariate_table",
    "design_matrix",
    "germ_tables",
    "from_tables",
    "sobol_from_coefficients",
]


def germ_kinds(problem: Any) -> tuple[str, ...]:
    """``"normal"`` or ``"uniform"`` per input of ``problem``."""
    return tuple(inp.dist.germ for inp in problem.inputs)


def germ_distribution(problem: Any) -> chaospy.Distribution:
    """Joint chaospy distribution of the germ: ``Normal(0, 1)`` or ``Uniform(-1, 1)`` per input."""
    return chaospy.J(
        *[
            chaospy.Normal(0.0, 1.0) if g == "normal" else chaospy.Uniform(-1.0, 1.0)
            for g in germ_kinds(problem)
        ]
    )


def multi_indices(d: int, order: int, cross_truncation: float) -> np.ndarray:
    """Multi-indices with ``(sum alpha_i**q)**(1/q) <= order``, shape (P, d), graded.

    The first row is the constant term (all zeros).
    """
    idx = chaospy.glexindex(
        start=0, stop=order + 1, dimensions=d, graded=True, cross_truncation=cross_truncation
    )
    return np.asarray(idx, dtype=int).reshape(-1, d)


def univariate_table(kind: str, z: np.ndarray, max_degree: int) -> np.ndarray:
    """Orthonormal polynomials of degree 0..max_degree at ``z``, shape (max_degree + 1, n).

    Parameters
    ----------
    kind : {"normal", "uniform"}
        Hermite (standard normal germ) or Legendre (uniform germ on [-1, 1]).
    z : ndarray, shape (n,)
    max_degree : int
    """
    z = np.asarray(z, dtype=float)
    out = np.empty((max_degree + 1, z.size))
    out[0] = 1.0
    if max_degree == 0:
        return out
    if kind == "normal":
        # He_{k+1} = z He_k - k He_{k-1}; psi_k = He_k / sqrt(k!)
        out[1] = z
        for k in range(1, max_degree):
            out[k + 1] = (z * out[k] - np.sqrt(k) * out[k - 1]) / np.sqrt(k + 1)
        return out
    if kind == "uniform":
        # (k + 1) P_{k+1} = (2k + 1) z P_k - k P_{k-1}; psi_k = sqrt(2k + 1) P_k
        p_prev, p_cur = np.ones_like(z), z.copy()
        out[1] = np.sqrt(3.0) * z
        for k in range(1, max_degree):
            p_prev, p_cur = p_cur, ((2 * k + 1) * z * p_cur - k * p_prev) / (k + 1)
            out[k + 1] = np.sqrt(2 * k + 3) * p_cur
        return out
    raise ValueError(f"kind must be 'normal' or 'uniform', got {kind!r}")


def germ_tables(kinds: Sequence[str], z: np.ndarray, max_degree: int) -> list[np.ndarray]:
    """:func:`univariate_table` of every input (column of ``z``), for :func:`from_tables`."""
    z = np.asarray(z, dtype=float)
    return [univariate_table(kind, z[:, k], max_degree) for k, kind in enumerate(kinds)]


def from_tables(tables: Sequence[np.ndarray], idx: np.ndarray) -> np.ndarray:
    """Design matrix from precomputed univariate tables, shape (n, P)."""
    n = tables[0].shape[1]
    psi = np.ones((n, idx.shape[0]))
    for k, table in enumerate(tables):
        if idx[:, k].any():
            psi *= table[idx[:, k]].T
    return psi


def design_matrix(kinds: Sequence[str], idx: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Product-basis design matrix ``Psi[i, j] = prod_k psi_{idx[j, k]}(z[i, k])``, (n, P)."""
    return from_tables(germ_tables(kinds, z, int(idx.max(initial=0))), idx)


def sobol_from_coefficients(
    coef: np.ndarray, idx: np.ndarray
) -> tuple[np.ndarray, np.ndarray, float]:
    """First-order and total Sobol' indices and the variance from orthonormal coefficients."""
    c2 = np.asarray(coef, dtype=float) ** 2
    nonconst = idx.sum(axis=1) > 0
    var = float(c2[nonconst].sum())
    d = idx.shape[1]
    if var <= 0:
        return np.zeros(d), np.zeros(d), 0.0
    active = idx > 0
    only = active & (active.sum(axis=1) == 1)[:, None]
    s1 = np.array([c2[only[:, i]].sum() for i in range(d)]) / var
    st = np.array([c2[active[:, i]].sum() for i in range(d)]) / var
    return s1, st, var
