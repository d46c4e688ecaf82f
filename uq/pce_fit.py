"""Basis selection and CIs of the regression PCE (array functions used by :mod:`uq.pce`).

``select_ols`` (full least squares per order), ``select_sparse`` (OMP with corrected LOO over
q-norm candidate bases), ``bootstrap`` (Bayesian bootstrap of the selected coefficients),
``cv_error`` (K-fold cross-validation of the whole selection) and ``halfwidth`` (bootstrap
half-width widened by the truncation error). The reasoning is in :mod:`uq.pce`.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

from .pce_basis import from_tables, multi_indices, sobol_from_coefficients
from .sparse import best_on_path, omp_path

logger = logging.getLogger(__name__)

_LOO_TIE = 1e-12
PATIENCE = 30
"""An OMP path stops after this many steps without a better corrected LOO error."""


def fit_ols(psi: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Least squares coefficients and LOO residuals, or None if rank deficient."""
    q, r = np.linalg.qr(psi)
    diag = np.abs(np.diag(r))
    if diag.size == 0 or diag.min() <= 1e-10 * diag.max():
        return None
    coef = np.linalg.solve(r, q.T @ y)
    h = np.sum(q**2, axis=1)
    resid = y - psi @ coef
    with np.errstate(divide="ignore", invalid="ignore"):
        e = np.where(h < 1 - 1e-10, resid / (1 - h), np.inf)
    e = np.where(np.abs(resid) <= 1e-14 * max(1.0, np.abs(y).max()), 0.0, e)
    return coef, e


@dataclass(frozen=True)
class Fit:
    """A selected expansion: order, q-norm, its terms and coefficients, errors, candidates."""

    order: int
    q: float
    idx: np.ndarray
    coef: np.ndarray
    loo: float
    rmse: float
    candidate: np.ndarray
    order_loo: dict[int, float]


def select_ols(
    tables: list[np.ndarray], y: np.ndarray, max_order: int, q: float, oversampling: float
) -> Fit | None:
    """Full least squares at every affordable order; the lowest order of minimal LOO."""
    n, d = y.size, len(tables)
    var_y = float(np.var(y))
    fits: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    order_loo: dict[int, float] = {}
    for order in range(1, max_order + 1):
        idx = multi_indices(d, order, q)
        if oversampling * idx.shape[0] > n:
            logger.info("fit_pce: order %d has %d terms, more than n / %g; stop", order,
                        idx.shape[0], oversampling)
            break
        fit = fit_ols(from_tables(tables, idx), y)
        if fit is None:
            logger.info("fit_pce: order %d is rank deficient; skipped", order)
            continue
        coef, e = fit
        order_loo[order] = float(np.mean(e**2)) / var_y if var_y > 0 else 0.0
        fits[order] = (idx, coef, e)
    if not fits:
        return None
    best = min(order_loo.values())
    order = min(o for o, v in order_loo.items() if v <= best + _LOO_TIE)
    idx, coef, e = fits[order]
    return Fit(order, q, idx, coef, order_loo[order], float(np.sqrt(np.mean(e**2))), idx,
                order_loo)


def sparse_one(
    tables: list[np.ndarray], y: np.ndarray, cand: np.ndarray, max_fraction: float,
    weights: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, float] | None:
    """OMP on one candidate basis: (active multi-indices, coefficients, corrected LOO)."""
    n = y.size
    k_max = max(1, min(int(max_fraction * n), n - 2))
    path = omp_path(from_tables(tables, cand), y, max_terms=k_max, weights=weights,
                    patience=PATIENCE)
    if not path:
        return None
    step = best_on_path(path)
    return cand[step.active], step.coef, step.loo_corrected


def select_sparse(
    tables: list[np.ndarray], y: np.ndarray, max_order: int, qs: Sequence[float],
    max_candidates: int, max_fraction: float, q_factor: float = 1.0,
) -> Fit | None:
    """OMP with corrected LOO over every (q, order) candidate basis of affordable size.

    The best fit of each q-norm is kept; the smallest q whose corrected LOO error is within
    ``q_factor`` of the best of all q is chosen (``q_factor = 1``: the overall best).
    """
    d = len(tables)
    best_q: dict[float, Fit] = {}
    order_loo: dict[int, float] = {}
    for q in sorted(qs):
        for order in range(1, max_order + 1):
            cand = multi_indices(d, order, q)
            if cand.shape[0] > max_candidates:
                break
            got = sparse_one(tables, y, cand, max_fraction)
            if got is None:
                continue
            idx, coef, loo = got
            order_loo[order] = min(order_loo.get(order, math.inf), loo)
            if q not in best_q or loo < best_q[q].loo - _LOO_TIE:
                rmse = float(np.sqrt(loo * np.var(y)))
                best_q[q] = Fit(order, q, idx, coef, loo, rmse, cand, order_loo)
    if not best_q:
        return None
    lowest = min(f.loo for f in best_q.values())
    best = next(f for q, f in sorted(best_q.items()) if f.loo <= q_factor * lowest + _LOO_TIE)
    return Fit(best.order, best.q, best.idx, best.coef, best.loo, best.rmse, best.candidate,
               dict(sorted(order_loo.items())))


def bootstrap(
    fit: Fit, tables: list[np.ndarray], y: np.ndarray, n_boot: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, int]:
    """Bayesian-bootstrap indices ``(B, d)`` for S1 and ST on the selected terms, and the
    number of rank-deficient refits (dropped)."""
    n = y.size
    psi = from_tables(tables, fit.idx)
    s1s, sts, bad = [], [], 0
    for _ in range(n_boot):
        sw = np.sqrt(rng.dirichlet(np.ones(n)) * n)
        coef, _, rank, _ = np.linalg.lstsq(psi * sw[:, None], y * sw, rcond=None)
        if rank < psi.shape[1]:
            bad += 1
            continue
        b1, bt, _ = sobol_from_coefficients(coef, fit.idx)
        s1s.append(b1)
        sts.append(bt)
    return np.asarray(s1s), np.asarray(sts), bad


def cv_error(
    fit: Fit, tables: list[np.ndarray], y: np.ndarray, method: str, max_fraction: float,
    rng: np.random.Generator, folds: int = 10,
) -> float:
    """Relative K-fold cross-validation error of the whole selection on the chosen basis.

    The LOO error of a selected model reuses the points the selection saw, so it is
    optimistic after a greedy search; here the OMP path and its length (or the OLS fit) are
    redone on every training fold and scored on the held-out fold.
    """
    n = y.size
    var_y = float(np.var(y))
    if var_y <= 0 or n < 2 * folds:
        return fit.loo
    parts = np.array_split(rng.permutation(n), folds)
    sq = np.empty(n)
    for held in parts:
        train = np.setdiff1d(np.arange(n), held)
        sub = [t[:, train] for t in tables]
        got = None
        if method == "sparse":
            got = sparse_one(sub, y[train], fit.candidate, max_fraction)
        elif train.size > fit.idx.shape[0]:
            c = np.linalg.lstsq(from_tables(sub, fit.idx), y[train], rcond=None)[0]
            got = (fit.idx, c, 0.0)
        if got is None:
            return math.inf
        idx, coef, _ = got
        pred = from_tables([t[:, held] for t in tables], idx) @ coef
        sq[held] = (y[held] - pred) ** 2
    return float(np.mean(sq)) / var_y


def halfwidth(boot: np.ndarray, est: np.ndarray, err: float, conf_level: float) -> np.ndarray:
    """Percentile half-width of the bootstrap widened by the truncation-error term."""
    alpha = 1 - conf_level
    lo, hi = np.percentile(boot, [100 * alpha / 2, 100 * (1 - alpha / 2)], axis=0)
    z = stats.norm.ppf(1 - alpha / 2)
    err = min(max(err, 0.0), 1.0)
    trunc = z * np.sqrt(err * np.clip(est * (1 - est), 0.0, None)) + err
    return np.sqrt((0.5 * (hi - lo)) ** 2 + trunc**2)
