"""Sensitivity indices for dependent inputs: Shapley effects and grouped Sobol' indices.

Both work from the cost ``c(u) = E[Var(Y | X_{-u})]`` (the variance left when all inputs but
those in ``u`` are known), estimated by double-loop Monte Carlo with exact conditional sampling
under the problem's Gaussian copula (in normal scores, ``Z_u | Z_{-u}`` is normal with the
Schur-complement covariance), with the same outer sample for every subset.

Shapley effects (Owen 2014, "Sobol' indices and Shapley value", SIAM/ASA J. Uncertain.
Quantif. 2, 245-251; Song, Nelson & Staum 2016, SIAM/ASA JUQ 4, 1060-1083) share the output
variance among the inputs, also under dependence::

    Sh_i = sum_{u not containing i} |u|! (d - |u| - 1)! / d! * (c(u + i) - c(u)) / Var(Y)

They are non-negative and sum to 1. Here every subset is enumerated (exact permutation
weights, ``d <= 12``). Under independence ``Sh_i = sum_{u containing i} S_u / |u|``.

Grouped Sobol' indices treat a group of inputs as one input: ``first = Var(E[Y | X_g]) / V =
1 - c(-g) / V`` and ``total = c(g) / V``. They keep the meaning of Sobol' indices as long as
the groups are independent of each other, whatever the dependence inside a group (e.g. a
"printing" group of two thicknesses printed together); :func:`grouped_sobol` checks that.

The model is a *vectorised* callable ``f(x) -> y`` on physical values of shape (m, d): a
surrogate such as :meth:`uq.pce.PCEResult.predict` (fitted on ``problem.independent()``,
which covers the same marginal ranges), since the double loop needs ``(2**d - 2) n_outer
n_inner`` evaluations. ``first`` and ``total`` of :class:`ShapleyResult` are the "full"
first-order and the "independent" total indices of Mara, Tarantola & Annoni (2015); without a
copula they are the ordinary S1 and ST.
"""

from __future__ import annotations

import itertools
import logging
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from scipy import stats

from .distributions import clip_unit
from .problem import Problem

logger = logging.getLogger(__name__)

__all__ = ["ShapleyResult", "GroupedSobolResult", "shapley_effects", "grouped_sobol"]

_MAX_D = 12


@dataclass(frozen=True)
class ShapleyResult:
    """Shapley effects with Monte Carlo standard errors, and full/independent indices.

    Attributes
    ----------
    names : tuple of str
    shapley, shapley_se : ndarray, shape (d,)
        Shapley effects (sum 1) and their standard errors (over the outer sample).
    first, total : ndarray, shape (d,)
        ``Var(E[Y|X_i]) / V`` and ``E[Var(Y|X_-i)] / V``.
    first_se, total_se : ndarray, shape (d,)
        Their standard errors (over the outer sample; ``first`` is a difference from 1 and
        is less precise than the Shapley effects).
    variance : float
        Output variance ``V``.
    n_evals : int
        Evaluations of ``f``.
    dependent : bool
        Whether the problem had a copula.
    """

    names: tuple[str, ...]
    shapley: np.ndarray
    shapley_se: np.ndarray
    first: np.ndarray
    total: np.ndarray
    first_se: np.ndarray
    total_se: np.ndarray
    variance: float
    n_evals: int
    dependent: bool

    def to_frame(self) -> pd.DataFrame:
        """One row per input: shapley, shapley_se, first, first_se, total, total_se."""
        return pd.DataFrame(
            {"shapley": self.shapley, "shapley_se": self.shapley_se, "first": self.first,
             "first_se": self.first_se, "total": self.total, "total_se": self.total_se},
            index=pd.Index(list(self.names), name="name"),
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable content."""
        return {"names": list(self.names), "shapley": self.shapley.tolist(),
                "shapley_se": self.shapley_se.tolist(), "first": self.first.tolist(),
                "total": self.total.tolist(), "first_se": self.first_se.tolist(),
                "total_se": self.total_se.tolist(), "variance": self.variance,
                "n_evals": self.n_evals, "dependent": self.dependent}


@dataclass(frozen=True)
class GroupedSobolResult:
    """First-order and total Sobol' indices of groups of inputs.

    Attributes
    ----------
    groups : tuple of str
        Group names (inputs not in a named group are groups of their own).
    members : tuple of tuple of str
    first, total : ndarray, shape (g,)
    first_se, total_se : ndarray, shape (g,)
    variance : float
    n_evals : int
    """

    groups: tuple[str, ...]
    members: tuple[tuple[str, ...], ...]
    first: np.ndarray
    total: np.ndarray
    first_se: np.ndarray
    total_se: np.ndarray
    variance: float
    n_evals: int

    def to_frame(self) -> pd.DataFrame:
        """One row per group: members, first, first_se, total, total_se."""
        return pd.DataFrame(
            {"members": [", ".join(m) for m in self.members], "first": self.first,
             "first_se": self.first_se, "total": self.total, "total_se": self.total_se},
            index=pd.Index(list(self.groups), name="group"),
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable content."""
        return {"groups": list(self.groups), "members": [list(m) for m in self.members],
                "first": self.first.tolist(), "total": self.total.tolist(),
                "first_se": self.first_se.tolist(), "total_se": self.total_se.tolist(),
                "variance": self.variance, "n_evals": self.n_evals}


class _Sampler:
    """Outer sample and conditional inner samples of the problem's joint law."""

    def __init__(self, f: Callable[[np.ndarray], Any], problem: Problem, n_outer: int,
                 n_inner: int, rng: np.random.Generator):
        self.f, self.problem, self.rng = f, problem, rng
        self.d, self.n_inner = problem.dimension, n_inner
        self.corr = problem.correlation()
        self.z_out = rng.standard_normal((n_outer, self.d)) @ np.linalg.cholesky(self.corr).T
        self.n_evals = 0

    def model(self, z: np.ndarray) -> np.ndarray:
        u = clip_unit(stats.norm.cdf(z))
        y = np.asarray(self.f(self.problem.marginal_ppf(u)), dtype=float).reshape(-1)
        if y.size != z.shape[0]:
            raise ValueError(f"f must return one value per row: got {y.size} for {z.shape[0]}")
        self.n_evals += y.size
        return y

    def variance(self) -> float:
        z = self.rng.standard_normal((self.z_out.shape[0] * self.n_inner, self.d))
        return float(np.var(self.model(z @ np.linalg.cholesky(self.corr).T), ddof=1))

    def cost(self, u: Sequence[int]) -> np.ndarray:
        """Per-outer-draw ``Var(Y | X_-u)`` (inner sample variance), shape (n_outer,)."""
        u = list(u)
        v = [j for j in range(self.d) if j not in u]
        r = self.corr
        n_out = self.z_out.shape[0]
        if v:
            gain = np.linalg.solve(r[np.ix_(v, v)], r[np.ix_(v, u)])  # (|v|, |u|)
            mean = self.z_out[:, v] @ gain
            cov = r[np.ix_(u, u)] - r[np.ix_(u, v)] @ gain
        else:
            mean, cov = np.zeros((n_out, len(u))), r[np.ix_(u, u)]
        chol = np.linalg.cholesky(cov + 1e-14 * np.eye(len(u)))
        eps = self.rng.standard_normal((n_out, self.n_inner, len(u))) @ chol.T
        z = np.repeat(self.z_out[:, None, :], self.n_inner, axis=1)
        z[:, :, u] = mean[:, None, :] + eps
        y = self.model(z.reshape(-1, self.d)).reshape(n_out, self.n_inner)
        return np.var(y, axis=1, ddof=1)


def _check(problem: Problem, n_outer: int, n_inner: int) -> None:
    if isinstance(n_outer, bool) or not isinstance(n_outer, int) or n_outer < 10:
        raise ValueError(f"n_outer must be an integer >= 10, got {n_outer!r}")
    if isinstance(n_inner, bool) or not isinstance(n_inner, int) or n_inner < 2:
        raise ValueError(f"n_inner must be an integer >= 2, got {n_inner!r}")
    if not isinstance(problem, Problem):
        raise ValueError("problem must be a uq.Problem")


def shapley_effects(
    f: Callable[[np.ndarray], Any],
    problem: Problem,
    *,
    n_outer: int = 2000,
    n_inner: int = 3,
    seed: int | np.random.Generator | None = None,
) -> ShapleyResult:
    """Shapley effects of a vectorised model under the problem's (dependent) input law.

    Parameters
    ----------
    f : callable
        ``f(x) -> y`` with ``x`` of shape (m, d) in physical units and ``y`` of shape (m,).
    problem : Problem
        Marginals and optional :class:`~uq.distributions.GaussianCopula`.
    n_outer, n_inner : int
        Outer draws of ``X_-u`` and inner draws of ``X_u | X_-u`` per subset (Song et al.
        2016 recommend ``n_inner`` = 3 for a fixed budget); ``(2**d - 2) n_outer n_inner``
        evaluations plus ``n_outer n_inner`` for the variance.
    seed : int, Generator or None

    Returns
    -------
    ShapleyResult
    """
    _check(problem, n_outer, n_inner)
    d = problem.dimension
    if d > _MAX_D:
        raise ValueError(f"shapley_effects enumerates all 2**d subsets: d must be <= {_MAX_D}")
    smp = _Sampler(f, problem, n_outer, n_inner, np.random.default_rng(seed))
    var = smp.variance()
    if not var > 0:
        raise ValueError("shapley_effects: the output variance is zero")
    cost: dict[frozenset[int], np.ndarray] = {frozenset(): np.zeros(n_outer),
                                              frozenset(range(d)): np.full(n_outer, var)}
    for k in range(1, d):
        for u in itertools.combinations(range(d), k):
            cost[frozenset(u)] = smp.cost(u)
    contrib = np.zeros((d, n_outer))
    for i in range(d):
        others = [j for j in range(d) if j != i]
        for k in range(d):
            w = math.factorial(k) * math.factorial(d - k - 1) / math.factorial(d)
            for u in itertools.combinations(others, k):
                contrib[i] += w * (cost[frozenset(u) | {i}] - cost[frozenset(u)])
    sh = contrib.mean(axis=1) / var
    se = contrib.std(axis=1, ddof=1) / np.sqrt(n_outer) / var
    c_i = [cost[frozenset([i])] for i in range(d)]
    c_rest = [cost[frozenset(range(d)) - {i}] for i in range(d)]
    total = np.array([c.mean() for c in c_i]) / var
    first = 1 - np.array([c.mean() for c in c_rest]) / var
    total_se = np.array([c.std(ddof=1) for c in c_i]) / np.sqrt(n_outer) / var
    first_se = np.array([c.std(ddof=1) for c in c_rest]) / np.sqrt(n_outer) / var
    logger.info("shapley_effects: %d evaluations, Shapley %s", smp.n_evals, np.round(sh, 3))
    return ShapleyResult(problem.names, sh, se, first, total, first_se, total_se, var,
                         smp.n_evals, problem.dependent)


def grouped_sobol(
    f: Callable[[np.ndarray], Any],
    problem: Problem,
    groups: Mapping[str, Sequence[str]],
    *,
    n_outer: int = 4000,
    n_inner: int = 3,
    seed: int | np.random.Generator | None = None,
) -> GroupedSobolResult:
    """First-order and total Sobol' indices of groups of inputs (e.g. ``{"printing":
    ("thickness_a", "thickness_b")}``); inputs in no group are groups of their own.

    Raises ValueError when the copula couples inputs of different groups (then grouped
    indices lose their variance-decomposition meaning; use :func:`shapley_effects`).
    """
    _check(problem, n_outer, n_inner)
    names = list(problem.names)
    seen: set[str] = set()
    labels, members = [], []
    for g, mem in groups.items():
        mem = tuple(mem)
        bad = [m for m in mem if m not in names or m in seen]
        if not mem or bad:
            raise ValueError(f"groups[{g!r}]: members must be distinct input names, got {bad}")
        seen |= set(mem)
        labels.append(str(g))
        members.append(mem)
    for n in names:
        if n not in seen:
            labels.append(n)
            members.append((n,))
    corr = problem.correlation()
    pos = [[names.index(m) for m in mem] for mem in members]
    for a, pa in enumerate(pos):
        rest = [j for b, pb in enumerate(pos) if b != a for j in pb]
        if rest and np.any(np.abs(corr[np.ix_(pa, rest)]) > 0):
            raise ValueError(f"groups: the copula couples group {labels[a]!r} with another "
                             "group; put dependent inputs in one group")
    smp = _Sampler(f, problem, n_outer, n_inner, np.random.default_rng(seed))
    var = smp.variance()
    if not var > 0:
        raise ValueError("grouped_sobol: the output variance is zero")
    first, total, first_se, total_se = [], [], [], []
    for pg in pos:
        comp = [j for j in range(len(names)) if j not in pg]
        c_g = smp.cost(pg)
        c_rest = smp.cost(comp) if comp else np.full(n_outer, var)
        total.append(c_g.mean() / var)
        first.append(1 - c_rest.mean() / var)
        total_se.append(c_g.std(ddof=1) / np.sqrt(n_outer) / var)
        first_se.append(c_rest.std(ddof=1) / np.sqrt(n_outer) / var)
    return GroupedSobolResult(tuple(labels), tuple(members), np.array(first), np.array(total),
                              np.array(first_se), np.array(total_se), var, smp.n_evals)
