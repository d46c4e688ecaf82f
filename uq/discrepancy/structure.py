"""Residual structure: a mean-bias test and trend tests against covariates.

:func:`residual_structure` tests standardised residuals (``observed - predicted``) for a mean
bias (sign-flip randomisation test) and for a monotone trend against every covariate
(Spearman or Pearson permutation test), with a Holm correction over all tests.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import pandas as pd

from . import stattests
from .common import as_vector, fnum

__all__ = [
    "BIAS_TEST",
    "StructureTest",
    "StructureResult",
    "covariate_frame",
    "covariate_matrix",
    "residual_structure",
]

BIAS_TEST = "mean"
"""Name of the mean-bias test in :class:`StructureResult` (its ``kind`` is ``"bias"``)."""


def covariate_frame(measurements: pd.DataFrame, exclude: Sequence[str] = ()) -> pd.DataFrame:
    """Numeric covariate columns of a measurement table.

    Parameters
    ----------
    measurements : pandas.DataFrame
        One row per sample.
    exclude : sequence of str
        Columns that are not covariates (the id, the observed output and its parts:
        a residual always correlates with the output it is computed from).

    Returns
    -------
    pandas.DataFrame
        The remaining numeric (non-boolean) columns, same row order.
    """
    cols = [
        c
        for c in measurements.columns
        if c not in exclude
        and pd.api.types.is_numeric_dtype(measurements[c])
        and not pd.api.types.is_bool_dtype(measurements[c])
    ]
    return measurements[cols].reset_index(drop=True)


@dataclass(frozen=True)
class StructureTest:
    """One test of residual structure.

    Attributes
    ----------
    name : str
        ``"mean"`` for the bias test, else the covariate name.
    kind : {"bias", "trend"}
    statistic : float
        Mean standardised residual (bias) or correlation coefficient (trend).
    slope : float
        Bias: mean raw residual (output units). Trend: OLS slope of the raw residual
        on the covariate (output units per covariate unit).
    p_value, p_adjusted : float
        Raw permutation p-value and Holm-adjusted p-value over all tests.
    significant : bool
        ``p_adjusted < alpha``.
    """

    name: str
    kind: str
    statistic: float
    slope: float
    p_value: float
    p_adjusted: float
    significant: bool

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable dict."""
        return {
            "name": self.name,
            "kind": self.kind,
            "statistic": fnum(self.statistic),
            "slope": fnum(self.slope),
            "p_value": fnum(self.p_value),
            "p_adjusted": fnum(self.p_adjusted),
            "significant": bool(self.significant),
        }


@dataclass(frozen=True)
class StructureResult:
    """Outcome of :func:`residual_structure`.

    Attributes
    ----------
    tests : tuple of StructureTest
        The bias test first, then one trend test per covariate.
    alpha : float
        Family-wise error rate of the Holm procedure.
    method : str
        Correlation used by the trend tests.
    n_perm : int
        Number of random permutations / sign patterns.
    exact_bias : bool
        Whether the sign-flip test enumerated all sign patterns.
    n : int
        Number of residuals.
    """

    tests: tuple[StructureTest, ...]
    alpha: float
    method: str
    n_perm: int
    exact_bias: bool
    n: int

    @property
    def bias_significant(self) -> bool:
        """Whether the mean-bias test is significant."""
        return any(t.significant for t in self.tests if t.kind == "bias")

    @property
    def significant_covariates(self) -> tuple[str, ...]:
        """Covariates with a significant trend."""
        return tuple(t.name for t in self.tests if t.kind == "trend" and t.significant)

    @property
    def any_significant(self) -> bool:
        """Whether any test (bias or trend) is significant."""
        return any(t.significant for t in self.tests)

    def test(self, name: str) -> StructureTest:
        """The test called ``name`` (``"mean"`` for the bias test)."""
        for t in self.tests:
            if t.name == name:
                return t
        raise KeyError(name)

    def to_frame(self) -> pd.DataFrame:
        """One row per test."""
        return pd.DataFrame([t.to_dict() for t in self.tests]).set_index("name")

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable dict."""
        return {
            "alpha": float(self.alpha),
            "method": self.method,
            "n_perm": int(self.n_perm),
            "exact_bias": bool(self.exact_bias),
            "n": int(self.n),
            "bias_significant": self.bias_significant,
            "significant_covariates": list(self.significant_covariates),
            "tests": [t.to_dict() for t in self.tests],
        }


def covariate_matrix(covariates: Any, n: int) -> tuple[list[str], np.ndarray]:
    """Column names and an ``(n, m)`` float matrix of numeric, finite covariates.

    Raises
    ------
    ValueError
        Not a DataFrame/mapping/None, wrong row count, or a non-numeric or non-finite
        column (named).
    """
    if covariates is None:
        return [], np.empty((n, 0))
    if isinstance(covariates, Mapping) and not isinstance(covariates, pd.DataFrame):
        covariates = pd.DataFrame(dict(covariates))
    if not isinstance(covariates, pd.DataFrame):
        raise ValueError("covariates must be a pandas DataFrame, a mapping or None")
    if len(covariates) != n:
        raise ValueError(f"covariates has {len(covariates)} rows, expected {n}")
    names = [str(c) for c in covariates.columns]
    cols = []
    for c in covariates.columns:
        if not pd.api.types.is_numeric_dtype(covariates[c]) or pd.api.types.is_bool_dtype(
            covariates[c]
        ):
            raise ValueError(f"covariate column {c!r} is not numeric")
        v = covariates[c].to_numpy(dtype=float)
        bad = np.flatnonzero(~np.isfinite(v))
        if bad.size:
            raise ValueError(f"covariate column {c!r}: row {bad[0] + 1} is not finite")
        cols.append(v)
    x = np.column_stack(cols) if cols else np.empty((n, 0))
    return names, x


def residual_structure(
    residuals: Any,
    covariates: pd.DataFrame | Mapping[str, Any] | None = None,
    sd: Any = None,
    *,
    alpha: float = 0.05,
    n_perm: int = 9999,
    method: Literal["spearman", "pearson"] = "spearman",
    rng: int | np.random.Generator | None = None,
) -> StructureResult:
    """Test residuals for a mean bias and for trends against covariates.

    Parameters
    ----------
    residuals : array_like, shape (n,)
        ``observed - predicted`` (output units, e.g. deg).
    covariates : pandas.DataFrame or mapping, optional
        Numeric covariates, ``n`` rows; one trend test per column.
    sd : float or array_like, shape (n,), optional
        Predictive sd used to standardise, ``z = residuals / sd``; unit if omitted.
    alpha : float
        Family-wise error rate; Holm over ``1 + n_covariates`` tests.
    n_perm : int
        Random permutations (trend tests) and sign patterns (bias test; exact
        enumeration when ``2**n <= n_perm + 1``).
    method : {"spearman", "pearson"}
        Correlation of the trend tests (Spearman: robust, monotone trends).
    rng : int or numpy.random.Generator, optional
        Seed or generator for the permutations.

    Returns
    -------
    StructureResult

    Notes
    -----
    *Bias*: two-sided sign-flip test of ``mean(z) = 0``, valid when the standardised
    residuals are independent and symmetric about zero under H0. *Trend*: two-sided
    permutation test of zero correlation between ``z`` and the covariate, valid when
    the residuals are exchangeable under H0 (a constant bias does not affect it).
    Residuals of a fitted model are slightly less variable than errors, which makes
    both tests slightly conservative when applied to them.
    """
    if not 0 < alpha < 1:
        raise ValueError(f"alpha must be in (0, 1), got {alpha}")
    if n_perm < 1:
        raise ValueError(f"n_perm must be >= 1, got {n_perm}")
    r = as_vector("residuals", residuals)
    n = r.size
    if n < 3:
        raise ValueError(f"need at least 3 residuals, got {n}")
    s = np.ones(n) if sd is None else as_vector("sd", sd, n, positive=True)
    z = r / s
    names, x = covariate_matrix(covariates, n)
    gen = np.random.default_rng(rng)
    bias_stat, bias_p, exact = stattests.sign_flip_test(z, n_perm=n_perm, rng=gen)
    if x.shape[1]:
        rho, p_trend = stattests.permutation_corr_test(z, x, method=method, n_perm=n_perm, rng=gen)
        xc = x - x.mean(axis=0)
        var = (xc * xc).sum(axis=0)
        with np.errstate(invalid="ignore", divide="ignore"):
            slope = np.where(var > 0, xc.T @ (r - r.mean()) / var, np.nan)
    else:
        rho = p_trend = slope = np.empty(0)
    p_all = np.concatenate([[bias_p], p_trend])
    p_adj = stattests.holm(p_all)
    tests = [
        StructureTest(
            BIAS_TEST, "bias", bias_stat, float(r.mean()), bias_p, p_adj[0], bool(p_adj[0] < alpha)
        )
    ]
    for j, name in enumerate(names):
        pa = p_adj[j + 1]
        tests.append(
            StructureTest(
                name,
                "trend",
                float(rho[j]),
                float(slope[j]),
                float(p_trend[j]),
                float(pa),
                bool(np.isfinite(pa) and pa < alpha),
            )
        )
    return StructureResult(tuple(tests), float(alpha), method, int(n_perm), bool(exact), n)

