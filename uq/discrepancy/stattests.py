"""Small statistical helpers for :mod:`foldq.uq.discrepancy`.

Everything here is generic (arrays in, arrays out) and knows nothing of hinges:
multiple-testing correction, permutation and sign-flip tests, chi-bar-square
likelihood-ratio p-values for nested models with parameters on a bound, Gaussian
log-likelihoods and AICc, and a paired bootstrap.

References
----------
.. [1] S. Holm, "A simple sequentially rejective multiple test procedure",
   Scand. J. Statist. 6 (1979) 65-70.
.. [2] S. G. Self and K.-Y. Liang, "Asymptotic properties of maximum likelihood
   estimators and likelihood ratio tests under nonstandard conditions",
   J. Amer. Statist. Assoc. 82 (1987) 605-610.
.. [3] A. Kudo, "A multivariate analogue of the one-sided test", Biometrika 50
   (1963) 403-418 (chi-bar-square weights of an orthant).
.. [4] C. M. Hurvich and C.-L. Tsai, "Regression and time series model selection
   in small samples", Biometrika 76 (1989) 297-307 (AICc).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence

import numpy as np
from scipy import stats

__all__ = [
    "holm",
    "sign_flip_test",
    "permutation_corr_test",
    "chibar_weights",
    "lr_pvalue",
    "gaussian_m2ll",
    "aicc",
    "paired_bootstrap",
]


def holm(p: Sequence[float] | np.ndarray) -> np.ndarray:
    """Holm step-down adjusted p-values.

    Parameters
    ----------
    p : array_like, shape (m,)
        Raw p-values. NaN entries are ignored (returned as NaN) and do not count
        towards the number of tests.

    Returns
    -------
    numpy.ndarray, shape (m,)
        Adjusted p-values ``p_adj``; rejecting ``p_adj < alpha`` controls the
        family-wise error rate at ``alpha`` under any dependence [1]_.
    """
    p = np.asarray(p, dtype=float)
    out = np.full(p.shape, np.nan)
    ok = np.flatnonzero(np.isfinite(p))
    m = ok.size
    if m == 0:
        return out
    order = ok[np.argsort(p[ok], kind="stable")]
    adj = np.maximum.accumulate((m - np.arange(m)) * p[order])
    out[order] = np.minimum(adj, 1.0)
    return out


def sign_flip_test(
    z: np.ndarray, *, n_perm: int = 9999, rng: np.random.Generator | None = None
) -> tuple[float, float, bool]:
    """Two-sided sign-flip (randomisation) test of a zero mean.

    Under H0 the values are independent and symmetric about zero, so flipping
    the sign of any subset leaves their joint law unchanged. The statistic is the
    mean of ``z``.

    Parameters
    ----------
    z : numpy.ndarray, shape (n,)
        Standardised residuals.
    n_perm : int
        Number of random sign patterns. If ``2**n <= n_perm + 1`` all patterns
        are enumerated and the p-value is exact.
    rng : numpy.random.Generator, optional
        Source of the random sign patterns.

    Returns
    -------
    statistic : float
        ``mean(z)``.
    p_value : float
        Two-sided p-value ``P(|mean(s z)| >= |mean(z)|)``; for Monte Carlo
        patterns ``(1 + count) / (1 + n_perm)`` (never zero).
    exact : bool
        Whether all sign patterns were enumerated.
    """
    z = np.asarray(z, dtype=float)
    n = z.size
    stat = float(z.mean())
    tol = 1e-12 * (1.0 + np.abs(z).sum())
    if n < 22 and 2**n <= n_perm + 1:
        signs = np.array(list(itertools.product((1.0, -1.0), repeat=n)))
        null = signs @ z / n
        p = float(np.mean(np.abs(null) >= abs(stat) - tol))
        return stat, p, True
    rng = np.random.default_rng(rng)
    signs = rng.choice(np.array([-1.0, 1.0]), size=(n_perm, n))
    null = signs @ z / n
    count = int(np.sum(np.abs(null) >= abs(stat) - tol))
    return stat, (1.0 + count) / (1.0 + n_perm), False


def _standardise_columns(a: np.ndarray) -> np.ndarray:
    a = a - a.mean(axis=0)
    norm = np.sqrt((a * a).sum(axis=0))
    with np.errstate(invalid="ignore", divide="ignore"):
        return a / norm


def permutation_corr_test(
    z: np.ndarray,
    x: np.ndarray,
    *,
    method: str = "spearman",
    n_perm: int = 9999,
    rng: np.random.Generator | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Two-sided permutation test of zero correlation between ``z`` and each column of ``x``.

    Parameters
    ----------
    z : numpy.ndarray, shape (n,)
        Residuals (the permuted variable).
    x : numpy.ndarray, shape (n, m)
        Covariates. Constant columns get statistic and p-value NaN.
    method : {"spearman", "pearson"}
        Rank (robust to outliers and monotone non-linearity) or linear correlation.
    n_perm : int
        Number of random permutations (shared by all columns).
    rng : numpy.random.Generator, optional
        Source of the permutations.

    Returns
    -------
    statistic : numpy.ndarray, shape (m,)
        Correlation coefficients.
    p_value : numpy.ndarray, shape (m,)
        ``(1 + #{|r*| >= |r|}) / (1 + n_perm)``.
    """
    if method not in ("spearman", "pearson"):
        raise ValueError(f"method must be 'spearman' or 'pearson', got {method!r}")
    z = np.asarray(z, dtype=float)
    x = np.asarray(x, dtype=float).reshape(z.size, -1)
    if method == "spearman":
        z = stats.rankdata(z)
        x = stats.rankdata(x, axis=0)
    zs = _standardise_columns(z[:, None])[:, 0]
    xs = _standardise_columns(x)
    stat = zs @ xs
    rng = np.random.default_rng(rng)
    perms = rng.permuted(np.broadcast_to(zs, (n_perm, zs.size)), axis=1)
    null = perms @ xs
    tol = 1e-12
    count = np.sum(np.abs(null) >= np.abs(stat) - tol, axis=0)
    p = (1.0 + count) / (1.0 + n_perm)
    bad = ~np.isfinite(stat)
    p = np.where(bad, np.nan, p)
    return stat, p


def chibar_weights(boundary: Sequence[bool], corr: float = 0.0) -> np.ndarray:
    """Chi-bar-square mixture weights for the LR test of a nested model.

    Parameters
    ----------
    boundary : sequence of bool, length k
        For each tested parameter, whether its null value lies on a bound of the
        parameter space (so the alternative is one-sided).
    corr : float
        Correlation of the two estimators (after orienting both into the
        feasible side); used only when ``k == 2`` and both are on a bound.

    Returns
    -------
    numpy.ndarray, shape (k + 1,)
        Weights ``w_j`` of ``chi2_j``, ``j = 0..k`` (``chi2_0`` is a point mass at 0).

    Notes
    -----
    * No parameter on a bound: ``chi2_k`` (Wilks).
    * Exactly one of ``k`` on a bound (the cone is a half-space): ``0.5 chi2_{k-1} +
      0.5 chi2_k`` [2]_, whatever the correlation.
    * ``k == 2`` and both on a bound (an orthant): ``w2 = 1/4 + asin(rho)/(2 pi)``,
      ``w1 = 1/2``, ``w0 = 1/4 - asin(rho)/(2 pi)`` [3]_.
    * More than two on a bound with ``k > 2``: the conservative ``chi2_k``
      (chi-bar-square is stochastically smaller than ``chi2_k``).
    """
    b = np.asarray(boundary, dtype=bool)
    k = b.size
    w = np.zeros(k + 1)
    nb = int(b.sum())
    if nb == 0:
        w[k] = 1.0
    elif nb == 1:
        w[k - 1] = w[k] = 0.5
    elif k == 2 and nb == 2:
        rho = float(np.clip(corr, -1.0, 1.0)) if np.isfinite(corr) else 0.0
        w[2] = 0.25 + np.arcsin(rho) / (2 * np.pi)
        w[1] = 0.5
        w[0] = 0.25 - np.arcsin(rho) / (2 * np.pi)
    else:
        w[k] = 1.0
    return w


def lr_pvalue(
    stat: float,
    weights: np.ndarray,
    *,
    denom_df: int | None = None,
) -> float:
    """P-value of a (chi-bar-square) likelihood-ratio statistic.

    Parameters
    ----------
    stat : float
        Known-variance case: ``chi2_null - chi2_alt`` (weighted residual sums of
        squares with the supplied standard deviations). Estimated-variance case:
        ``(RSS_null - RSS_alt) / s2`` with ``s2 = RSS_alt / denom_df``.
    weights : numpy.ndarray, shape (k + 1,)
        Mixture weights from :func:`chibar_weights`.
    denom_df : int, optional
        If given, the variance was estimated with ``denom_df`` degrees of freedom
        and each ``chi2_j`` component is replaced by ``j * F(j, denom_df)`` (exact
        F-test for linear models without bounds; a standard approximation of the
        E-bar-square distribution otherwise).

    Returns
    -------
    float
        ``sum_j w_j P(component_j >= stat)``; 1.0 when ``stat <= 0``.
    """
    if not np.isfinite(stat):
        return 0.0 if stat > 0 else 1.0
    if stat <= 1e-12:
        return 1.0
    p = 0.0
    for j, wj in enumerate(weights):
        if wj == 0.0 or j == 0:
            continue  # chi2_0 is a point mass at zero: P(0 >= stat > 0) = 0
        if denom_df is None:
            p += wj * stats.chi2.sf(stat, j)
        else:
            p += wj * stats.f.sf(stat / j, j, denom_df)
    return float(min(max(p, 0.0), 1.0))


def gaussian_m2ll(rss_w: float, n: int, log_var_sum: float, *, sigma_known: bool) -> float:
    """Minus twice the Gaussian log-likelihood.

    Parameters
    ----------
    rss_w : float
        Weighted residual sum of squares ``sum((y - f)^2 / s^2)``.
    n : int
        Number of observations.
    log_var_sum : float
        ``sum(log(s^2))`` of the supplied standard deviations (or relative
        weights, when ``sigma_known`` is False).
    sigma_known : bool
        True: ``y_i ~ N(f_i, s_i^2)`` with known ``s_i``. False:
        ``y_i ~ N(f_i, phi^2 s_i^2)`` with ``phi`` profiled out
        (``phi_hat^2 = rss_w / n``).

    Returns
    -------
    float
        ``-2 log L`` at the maximum over the free scale.
    """
    if sigma_known:
        return float(rss_w + log_var_sum + n * np.log(2 * np.pi))
    phi2 = max(rss_w / n, np.finfo(float).tiny)
    return float(n * np.log(2 * np.pi * phi2) + n + log_var_sum)


def aicc(m2ll: float, k: int, n: int) -> float:
    """Small-sample corrected Akaike information criterion [4]_.

    Parameters
    ----------
    m2ll : float
        ``-2 log L`` at the MLE.
    k : int
        Number of estimated parameters (including a profiled noise scale).
    n : int
        Number of observations.

    Returns
    -------
    float
        ``m2ll + 2k + 2k(k+1)/(n-k-1)``; ``inf`` when ``n <= k + 1``.
    """
    if n - k - 1 <= 0:
        return float("inf")
    return float(m2ll + 2 * k + 2 * k * (k + 1) / (n - k - 1))


def paired_bootstrap(
    statistic: Callable[[np.ndarray], np.ndarray],
    n: int,
    *,
    n_boot: int = 2000,
    level: float = 0.95,
    rng: np.random.Generator | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Percentile bootstrap over samples (rows resampled with replacement), vectorised.

    Parameters
    ----------
    statistic : callable
        ``statistic(idx) -> array, shape (n_boot, q)`` for a matrix of resampled
        row indices ``idx`` of shape (n_boot, n) (one resample per row); compute all
        paired quantities in one call so that they share each resample.
    n : int
        Number of samples.
    n_boot : int
        Number of bootstrap resamples.
    level : float
        Two-sided confidence level of the percentile interval.
    rng : numpy.random.Generator, optional
        Source of the resamples.

    Returns
    -------
    lo, hi : numpy.ndarray, shape (q,)
        Percentile interval bounds (NaN draws ignored).
    """
    rng = np.random.default_rng(rng)
    idx = rng.integers(0, n, size=(n_boot, n))
    draws = np.asarray(statistic(idx), dtype=float).reshape(n_boot, -1)
    a = (1.0 - level) / 2.0
    lo = np.nanquantile(draws, a, axis=0)
    hi = np.nanquantile(draws, 1.0 - a, axis=0)
    return lo, hi
