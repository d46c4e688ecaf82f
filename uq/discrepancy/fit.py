"""Fit one candidate: weighted least squares, profile intervals, LR test, leave-one-out.

Statistical model
-----------------
For a candidate with parameters ``theta`` (``k`` of them) and per-sample scales
``s_i`` the likelihood is Gaussian and independent across samples::

    y_i ~ N(f_i(theta), phi^2 s_i^2)

* **known sigma** (``phi = 1``): ``s_i`` is the supplied standard deviation
  (typically the measurement sd). ``-2 log L = chi2 + sum log(2 pi s_i^2)``;
  parameter count ``k``; LR statistic ``chi2_null - chi2_fit`` referred to
  ``chi2_k`` (or a chi-bar-square mixture, below).
* **estimated sigma** (``phi`` profiled out, ``phi_hat^2 = chi2 / n``): ``s_i`` are
  relative weights (all 1 when no sd is given). ``-2 log L = n log(2 pi chi2 / n) + n
  + sum log s_i^2``; parameter count ``k + 1`` (the noise scale is counted for every
  model, the baseline included, so AICc differences are consistent); LR test is the
  F-test ``F = ((chi2_null - chi2_fit) / k) / (chi2_fit / (n - k))`` on ``(k, n - k)``
  degrees of freedom (exact for linear models).

*Boundary nulls.* When the null value of a parameter lies on one of its bounds the
alternative is one-sided and the LR statistic is asymptotically chi-bar-square
(Self & Liang 1987): ``0.5 chi2_0 + 0.5 chi2_1`` for one parameter,
``0.5 chi2_1 + 0.5 chi2_2`` for one of two, orthant weights from the estimated
correlation for two of two (see :func:`uq.stattests.chibar_weights`). With estimated
sigma each ``chi2_j`` component becomes ``j F(j, n - k)``.

*Intervals.* Profile-likelihood intervals for every parameter (the other parameter,
if any, re-optimised): ``{t : chi2_prof(t) - chi2_min <= chi2_1(level)}`` with known
sigma, ``{t : (RSS_prof(t) - RSS_min) / (RSS_min / (n - k)) <= F(1, n - k)(level)}``
with estimated sigma. Profile intervals respect the bounds and the curvature of the
model, which Wald intervals ``theta_hat +- z se`` (also reported, from the Jacobian)
do not. An interval that reaches a bound is clipped there and flagged.

*Optimiser.* The full-data fit and the nuisance parameter along a profile are fitted by
``scipy.optimize.least_squares`` (trust-region reflective, bounds, finite-difference
Jacobian, default tolerances), started a little inside the box when the start is on a
bound.

*LOO.* Each sample is left out in turn and the parameters are refitted, warm-started at
the full-data estimate. ``loo="exact"`` uses ``least_squares``. ``loo="gn"`` (default)
uses Gauss-Newton iterations that start from the full-data Jacobian and update it by
Broyden's rank-one secant formula (one model call per iteration, typically 1-4 per
sample; active bounds are handled by fixing the violated parameters); refits that stall
fall back to ``least_squares``. It is kept because ``least_squares`` needs a
finite-difference Jacobian at every iterate: on the 24-sample test problem with six
candidates it makes 1,357 model calls at its default tolerances against 540 (limit of the
speed test: 1,200), and at a tolerance loose enough to pass (``ftol = 1e-6``, 1,161 calls)
its LOO predictions are off by up to 5e-3 on a flat candidate of the FE study, against
4e-4 for this method (both relative to a ``least_squares`` refit at tolerance 1e-15). The
LOO predictive sd is
``s_i sqrt(phi_(-i)^2 (1 + j_i A_(-i)^-1 j_i^T) + extra_i^2 / s_i^2)``: noise, the
parameter uncertainty of the refit and an optional caller-supplied extra term.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from typing import Any, Literal

import numpy as np
from scipy import optimize, stats

from . import stattests
from .candidate import Candidate, MemoModel
from .common import as_vector, m2ll_aicc
from .result import CandidateFit

__all__ = ["CandidateFit", "LooMethod", "fit_candidate", "fit_with_model", "m2ll_aicc"]

logger = logging.getLogger(__name__)

LooMethod = Literal["gn", "exact", "none"]


def _fd_jacobian(
    fun: Callable[[np.ndarray], np.ndarray],
    theta: np.ndarray,
    f0: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    rel_step: float | None,
) -> np.ndarray:
    """Forward (or backward at an upper bound) finite-difference Jacobian."""
    h_rel = rel_step if rel_step is not None else np.sqrt(np.finfo(float).eps)
    jac = np.empty((f0.size, theta.size))
    for j in range(theta.size):
        h = h_rel * max(1.0, abs(theta[j]))
        if theta[j] + h > hi[j]:
            h = -h
        t = theta.copy()
        t[j] += h
        jac[:, j] = (fun(t) - f0) / (t[j] - theta[j])
    return jac


def _box_gn_step(
    jac: np.ndarray, r: np.ndarray, theta: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> np.ndarray:
    """Gauss-Newton step for ``min |r + J d|^2`` in the box, by fixing violated bounds."""
    k = theta.size
    d = np.zeros(k)
    free = np.ones(k, dtype=bool)
    for _ in range(k + 1):
        d[free] = 0.0
        if free.any():
            rhs = r + jac[:, ~free] @ d[~free]
            d[free] = -np.linalg.lstsq(jac[:, free], rhs, rcond=None)[0]
        target = theta + d
        viol = free & ((target < lo) | (target > hi))
        if not viol.any():
            break
        d[viol] = np.clip(target, lo, hi)[viol] - theta[viol]
        free &= ~viol
    return np.clip(theta + d, lo, hi) - theta


def _gauss_newton(
    fun: Callable[[np.ndarray], np.ndarray],
    theta: np.ndarray,
    r: np.ndarray,
    jac: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    tol: np.ndarray,
    max_iter: int = 12,
) -> tuple[np.ndarray, np.ndarray, float, bool]:
    """Warm-started box-constrained Gauss-Newton with Broyden Jacobian updates.

    Starts from ``theta`` with known residuals ``r`` and a Jacobian guess ``jac``
    (e.g. the full-data Jacobian), so each iteration costs one ``fun`` call.
    Backtracks (halving, 4 times) when the cost rises. Converged when the move is
    below ``tol`` componentwise; returns ``(theta, r, cost, converged)``.
    """
    theta = np.array(theta, dtype=float)
    jac = np.array(jac, dtype=float)
    cost = float(r @ r)
    for _ in range(max_iter):
        d = _box_gn_step(jac, r, theta, lo, hi)
        if np.all(np.abs(d) <= tol):
            return theta, r, cost, True
        lam = 1.0
        for _ in range(5):
            new = np.clip(theta + lam * d, lo, hi)
            rn = fun(new)
            if np.all(np.isfinite(rn)):
                cn = float(rn @ rn)
                if cn <= cost * (1.0 + 1e-12):
                    break
            lam *= 0.5
        else:
            return theta, r, cost, False
        dt = new - theta
        dd = float(dt @ dt)
        if dd > 0:
            jac += np.outer(rn - r - jac @ dt, dt) / dd
        theta, r, cost = new, rn, cn
        if np.all(np.abs(dt) <= tol):
            return theta, r, cost, True
    return theta, r, cost, False


class _Fitter:
    """All computations of one candidate on one data set (shares the model cache)."""

    def __init__(
        self,
        cand: Candidate,
        model: MemoModel,
        y: np.ndarray,
        s: np.ndarray,
        sigma_known: bool,
    ) -> None:
        self.cand = cand
        self.model = model
        self.y = y
        self.s = s
        self.sigma_known = sigma_known
        self.n = y.size
        self.k = cand.k
        self.lo = np.array([b[0] for b in cand.bounds])
        self.hi = np.array([b[1] for b in cand.bounds])
        self.dof = self.n - self.k
        if self.dof < 1:
            raise ValueError(
                f"candidate {cand.name!r}: {self.n} samples cannot fit {self.k} parameters"
            )

    def resid(self, theta: np.ndarray) -> np.ndarray:
        return (self.model(theta) - self.y) / self.s

    def _lsq(
        self,
        fun: Callable[[np.ndarray], np.ndarray],
        x0: np.ndarray,
        lo: np.ndarray,
        hi: np.ndarray,
    ) -> optimize.OptimizeResult:
        # trf stalls when started exactly on a bound (its Coleman-Li scaling vanishes
        # there), so start a little inside; it returns to the bound if that is optimal
        width = hi - lo
        margin = np.where(np.isfinite(width), 1e-3 * width, 0.0)
        x0 = np.clip(np.asarray(x0, dtype=float), lo + margin, hi - margin)
        return optimize.least_squares(
            fun,
            x0,
            bounds=(lo, hi),
            method="trf",
            x_scale="jac",
            diff_step=self.cand.diff_step,
        )

    # -- full fit -------------------------------------------------------------------
    def fit(self) -> tuple[np.ndarray, np.ndarray, float, bool]:
        null = np.array(self.cand.null)
        r0 = self.resid(null)
        if not np.all(np.isfinite(r0)):
            raise ValueError(f"candidate {self.cand.name!r}: non-finite prediction at null")
        self.chi2_null = float(r0 @ r0)
        x0 = np.array(self.cand.x0)
        if not np.all(np.isfinite(self.resid(x0))):
            raise ValueError(f"candidate {self.cand.name!r}: non-finite prediction at x0")
        res = self._lsq(self.resid, x0, self.lo, self.hi)
        best = (2.0 * res.cost, res.x, res.jac, bool(res.success))
        tol = 1e-9 * (1.0 + self.chi2_null)
        if best[0] > self.chi2_null + tol and not np.array_equal(x0, null):
            logger.info(
                "candidate %r: fit from x0 worse than null; refit from null", self.cand.name
            )
            res2 = self._lsq(self.resid, null, self.lo, self.hi)
            if 2.0 * res2.cost < best[0]:
                best = (2.0 * res2.cost, res2.x, res2.jac, bool(res2.success))
        chi2, theta, jac, ok = best
        if chi2 > self.chi2_null:
            theta = null.copy()
            chi2 = self.chi2_null
            jac = _fd_jacobian(self.resid, theta, r0, self.lo, self.hi, self.cand.diff_step)
        if not ok:
            logger.warning("candidate %r: least_squares did not converge", self.cand.name)
        self.theta = np.asarray(theta, dtype=float)
        self.chi2 = float(chi2)
        self.jac = np.asarray(jac, dtype=float)
        self.ainv = np.linalg.pinv(self.jac.T @ self.jac)
        self.phi2 = 1.0 if self.sigma_known else self.chi2 / self.dof
        se = np.sqrt(np.maximum(np.diag(self.ainv), 0.0) * self.phi2)
        width = np.minimum(self.hi - self.lo, 1.0 + np.abs(self.theta))
        self._tol = np.where(np.isfinite(se) & (se > 0), 1e-4 * se, 1e-8 * width)
        return self.theta, self.jac, self.chi2, ok

    # -- profile likelihood ------------------------------------------------------------
    def _profile_fun(self, j: int) -> Callable[[float], float]:
        memo: dict[float, float] = {}
        others = np.array([i for i in range(self.k) if i != j], dtype=int)
        a = self.jac.T @ self.jac
        if others.size:
            # linear prediction of the re-optimised nuisance parameters along the profile
            slope = -np.linalg.lstsq(a[np.ix_(others, others)], a[others, j], rcond=None)[0]
        lo_o, hi_o = self.lo[others], self.hi[others]

        def prof(t: float) -> float:
            t = float(t)
            if t in memo:
                return memo[t]
            theta = self.theta.copy()
            theta[j] = t
            if not others.size:
                r = self.resid(theta)
            else:

                def sub(u: np.ndarray) -> np.ndarray:
                    th = theta.copy()
                    th[others] = u
                    return self.resid(th)

                u0 = np.clip(self.theta[others] + slope * (t - self.theta[j]), lo_o, hi_o)
                r = sub(u0)
                if not np.all(np.isfinite(r)):
                    u0 = self.theta[others].copy()
                    r = sub(u0)
                res = self._lsq(sub, u0, lo_o, hi_o)
                if np.all(np.isfinite(res.fun)) and (
                    not np.all(np.isfinite(r)) or res.fun @ res.fun <= r @ r
                ):
                    r = res.fun
            v = float(r @ r) if np.all(np.isfinite(r)) else np.inf
            memo[t] = v
            return v

        return prof

    def profile_ci(self, level: float) -> tuple[list[tuple[float, float]], list[tuple[bool, bool]]]:
        if self.sigma_known:
            crit = float(stats.chi2.ppf(level, 1))
        else:
            crit = float(stats.f.ppf(level, 1, self.dof)) * self.chi2 / self.dof
        cis, at_bound = [], []
        for j in range(self.k):
            prof = self._profile_fun(j)
            wald = math.sqrt(crit * self.ainv[j, j]) if self.ainv[j, j] > 0 else np.nan
            ends, flags = [], []
            for direction in (-1.0, 1.0):
                e, b = self._endpoint(prof, j, direction, crit, wald)
                ends.append(e)
                flags.append(b)
            cis.append((ends[0], ends[1]))
            at_bound.append((flags[0], flags[1]))
        return cis, at_bound

    def _endpoint(
        self,
        prof: Callable[[float], float],
        j: int,
        direction: float,
        crit: float,
        wald: float,
    ) -> tuple[float, bool]:
        th = float(self.theta[j])
        bound = float(self.hi[j] if direction > 0 else self.lo[j])
        width = float(self.hi[j] - self.lo[j])
        if abs(bound - th) <= 1e-12 * (1.0 + abs(th)):
            return bound, True
        step = wald if np.isfinite(wald) and wald > 0 else 0.1 * min(width, 1.0 + abs(th))
        if not np.isfinite(step) or step <= 0:
            step = 1.0
        cap = 1e3 * crit

        def g(t: float) -> float:
            v = prof(t) - self.chi2
            return min(v, cap) - crit if np.isfinite(v) else cap - crit

        prev = th
        t = th + direction * step
        for _ in range(40):
            t = min(max(t, self.lo[j]), self.hi[j])
            if g(t) >= 0:
                a, b = sorted((prev, t))
                root = optimize.brentq(g, a, b, xtol=1e-4 * step, rtol=1e-10)
                return float(root), False
            if t == bound:
                return bound, True
            prev = t
            step *= 2.0
            t = t + direction * step
        logger.warning(
            "candidate %r: profile of %r not closed within 40 expansions",
            self.cand.name,
            self.cand.params[j],
        )
        return float(prev), True

    # -- leave-one-out -----------------------------------------------------------------
    def loo(self, method: LooMethod) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """LOO predictions, predictive variance factor and noise-scale^2 per sample."""
        n, k = self.n, self.k
        pred = np.empty(n)
        pv = np.empty(n)
        phi2 = np.empty(n)
        r_full = self.resid(self.theta)
        n_fallback = 0
        for i in range(n):
            keep = np.ones(n, dtype=bool)
            keep[i] = False
            ji = self.jac[keep]
            ainv = np.linalg.pinv(ji.T @ ji)
            theta = self.theta.copy()
            r = r_full[keep]
            cost = float(r @ r)
            converged = False
            if method == "gn":
                theta, r, cost, converged = _gauss_newton(
                    lambda t, keep=keep: self.resid(t)[keep],
                    theta,
                    r,
                    ji,
                    self.lo,
                    self.hi,
                    self._tol,
                )
            if not converged:
                n_fallback += method == "gn"

                def sub(t: np.ndarray, keep: np.ndarray = keep) -> np.ndarray:
                    return self.resid(t)[keep]

                res = self._lsq(sub, theta, self.lo, self.hi)
                if 2.0 * res.cost <= cost:
                    theta, cost = res.x, 2.0 * res.cost
            pred[i] = self.model(theta)[i]
            ji_row = self.jac[i]
            pv[i] = float(ji_row @ ainv @ ji_row)
            phi2[i] = 1.0 if self.sigma_known else cost / max(n - 1 - k, 1)
        if n_fallback:
            logger.info(
                "candidate %r: %d of %d LOO refits fell back to least_squares",
                self.cand.name,
                n_fallback,
                n,
            )
        return pred, pv, phi2

    # -- LR test -----------------------------------------------------------------------
    def lr(self) -> tuple[float, float, str]:
        on_bound = self.cand.null_on_bound
        corr = 0.0
        if self.k == 2 and all(on_bound):
            sign = np.array(
                [
                    1.0 if v == b[0] else -1.0
                    for v, b in zip(self.cand.null, self.cand.bounds, strict=True)
                ]
            )
            a = self.ainv
            denom = math.sqrt(a[0, 0] * a[1, 1]) if a[0, 0] > 0 and a[1, 1] > 0 else 0.0
            corr = sign[0] * sign[1] * a[0, 1] / denom if denom > 0 else 0.0
        w = stattests.chibar_weights(on_bound, corr)
        d_chi2 = self.chi2_null - self.chi2
        if d_chi2 <= 1e-9 * (1.0 + self.chi2_null):
            d_chi2 = 0.0  # round-off: the estimate is at the null
        mixture = any(on_bound)
        if self.sigma_known:
            stat = d_chi2
            p = stattests.lr_pvalue(stat, w)
            name = "chi-bar-square" if mixture else f"chi2({self.k})"
        else:
            s2 = self.chi2 / self.dof
            stat = d_chi2 / s2 if s2 > 0 else (np.inf if d_chi2 > 0 else 0.0)
            p = stattests.lr_pvalue(stat, w, denom_df=self.dof)
            name = f"F-bar(., {self.dof})" if mixture else f"F({self.k}, {self.dof})"
        if mixture:
            name += " weights " + "/".join(f"{v:.3g}" for v in w)
        return float(stat), float(p), name


def fit_with_model(
    cand: Candidate,
    model: MemoModel,
    y: np.ndarray,
    s: np.ndarray,
    *,
    sigma_known: bool,
    ci_level: float,
    loo: LooMethod,
    extra_sd: np.ndarray | None,
) -> CandidateFit:
    """Fit ``cand`` through an existing :class:`MemoModel` (validated arrays in).

    The model's cache is shared, so a refit in another likelihood costs no new
    ``predict`` calls at points already visited. See :func:`fit_candidate` for the
    arguments; ``extra_sd`` is the validated ``extra_pred_sd`` or None.
    """
    calls0 = model.calls
    ft = _Fitter(cand, model, y, s, sigma_known)
    theta, _, chi2, ok = ft.fit()
    se = np.sqrt(np.maximum(np.diag(ft.ainv), 0.0) * ft.phi2)
    se = np.where(np.diag(ft.ainv) > 0, se, np.nan)
    ci, at_bound = ft.profile_ci(ci_level)
    lr_stat, lr_p, lr_test = ft.lr()
    n, k = ft.n, ft.k
    m2ll, aicc_v, n_par = m2ll_aicc(chi2, n, k, s, sigma_known)
    _, null_aicc, _ = m2ll_aicc(ft.chi2_null, n, 0, s, sigma_known)
    fitted = np.array(model(theta))
    null_pred = np.array(model(np.array(cand.null)))
    extra2 = np.zeros(n) if extra_sd is None else extra_sd**2
    if loo == "none":
        loo_pred = np.full(n, np.nan)
        loo_sd = np.full(n, np.nan)
        loo_rmse = float("nan")
    else:
        loo_pred, pv, phi2 = ft.loo(loo)
        loo_sd = np.sqrt(s**2 * phi2 * (1.0 + pv) + extra2)
        loo_rmse = float(np.sqrt(np.mean((loo_pred - y) ** 2)))
    gof = float(stats.chi2.sf(chi2, n - k)) if sigma_known else float("nan")
    return CandidateFit(
        name=cand.name,
        params=cand.params,
        story=cand.story,
        estimate=tuple(float(v) for v in theta),
        se=tuple(float(v) for v in se),
        ci=tuple((float(a), float(b)) for a, b in ci),
        ci_at_bound=tuple((bool(a), bool(b)) for a, b in at_bound),
        bounds=cand.bounds,
        ci_method="profile likelihood",
        ci_level=float(ci_level),
        sigma_known=bool(sigma_known),
        scale=float(math.sqrt(ft.phi2)),
        chi2=float(chi2),
        chi2_null=float(ft.chi2_null),
        n=n,
        n_par=n_par,
        m2ll=m2ll,
        aicc=aicc_v,
        null_aicc=null_aicc,
        lr_stat=lr_stat,
        lr_p=lr_p,
        lr_test=lr_test,
        gof_p=gof,
        y=y.copy(),
        sd=s.copy(),
        null_pred=null_pred,
        fitted=fitted,
        loo_pred=loo_pred,
        loo_sd=loo_sd,
        loo_rmse=loo_rmse,
        null_rmse=float(np.sqrt(np.mean((null_pred - y) ** 2))),
        loo_method=loo,
        n_predict_calls=model.calls - calls0,
        converged=ok,
    )


def fit_candidate(
    candidate: Candidate,
    y: Any,
    sd: Any = None,
    *,
    sigma: Literal["known", "estimated"] | None = None,
    ci_level: float = 0.95,
    loo: LooMethod = "gn",
    extra_pred_sd: Any = None,
) -> CandidateFit:
    """Fit one candidate extension by weighted least squares and score it.

    Parameters
    ----------
    candidate : Candidate
        The extension (its ``predict`` returns all ``n`` predictions).
    y : array_like, shape (n,)
        Observed outputs (e.g. deg).
    sd : float or array_like, shape (n,), optional
        Per-sample sd of ``y`` about the extended model (e.g. measurement sd, deg).
        With ``sigma="known"`` it is the absolute noise sd; with
        ``sigma="estimated"`` only its relative size matters (weights).
    sigma : {"known", "estimated"}, optional
        Likelihood (see the module docstring). Default: ``"known"`` if ``sd`` is
        given, else ``"estimated"`` with unit weights.
    ci_level : float
        Level of the profile-likelihood intervals.
    loo : {"gn", "exact", "none"}
        LOO refit method: warm-started Gauss-Newton starting from the full-data
        Jacobian with Broyden updates and a ``least_squares`` fallback (default;
        converged to 1e-4 Wald se, LOO predictions within ~1e-3 of exact refits),
        warm-started ``least_squares`` for every sample, or no LOO (fields NaN).
    extra_pred_sd : float or array_like, shape (n,), optional
        Additional predictive sd added in quadrature to ``loo_sd`` (e.g. input
        uncertainty the extension does not absorb).

    Returns
    -------
    CandidateFit

    Notes
    -----
    The LR test is against ``candidate.predict(candidate.null)`` (the nested
    baseline): ``chi2(k)`` or ``F(k, n - k)``, or their chi-bar-square / F-bar
    mixtures when a null value is on a bound. AICc counts ``k`` parameters plus one
    for an estimated noise scale. Intervals: profile likelihood (``ci_method``).
    """
    y = as_vector("y", y)
    n = y.size
    if sigma is None:
        sigma = "known" if sd is not None else "estimated"
    if sigma not in ("known", "estimated"):
        raise ValueError(f"sigma must be 'known' or 'estimated', got {sigma!r}")
    if sigma == "known" and sd is None:
        raise ValueError("sigma='known' needs sd")
    if loo not in ("gn", "exact", "none"):
        raise ValueError(f"loo must be 'gn', 'exact' or 'none', got {loo!r}")
    if not 0 < ci_level < 1:
        raise ValueError(f"ci_level must be in (0, 1), got {ci_level}")
    s = np.ones(n) if sd is None else as_vector("sd", sd, n, positive=True)
    extra = None if extra_pred_sd is None else as_vector("extra_pred_sd", extra_pred_sd, n)
    return fit_with_model(
        candidate,
        MemoModel(candidate, n),
        y,
        s,
        sigma_known=sigma == "known",
        ci_level=ci_level,
        loo=loo,
        extra_sd=extra,
    )

