"""Generic model-discrepancy engine: residual structure, candidate extensions, honest gain.

Given ``n`` measured outputs ``y`` (e.g. fold angles in degrees), a baseline model
prediction with its predictive standard deviation, numeric covariates, and a list of
candidate model extensions (each a callable ``params -> predictions``), this module
answers three questions:

1. *Where is the baseline systematically wrong?* :func:`residual_structure` tests the
   standardised residuals for a mean bias (sign-flip randomisation test) and for a
   monotone trend against every covariate (Spearman permutation test), with a Holm
   correction over all tests.
2. *Which extension do the data support?* :func:`fit_candidate` fits one extension by
   weighted least squares, with profile-likelihood intervals, a likelihood-ratio test
   against the nested baseline and leave-one-out (LOO) predictions;
   :func:`diagnose` scores all candidates and applies a stated verdict rule.
3. *What is the gain?* LOO RMSE, mean absolute percentage error and coverage of the
   predictive bands of the baseline and of the extended model, with paired bootstrap
   intervals.

The module never imports the physical model: the mechanisms arrive as
:class:`Candidate` objects. Residuals are ``observed - predicted`` throughout;
percentage errors follow the reference paper, ``100 (predicted - observed) / observed``.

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
correlation for two of two (see :func:`uq._stats.chibar_weights`). With estimated
sigma each ``chi2_j`` component becomes ``j F(j, n - k)``.

*Intervals.* Profile-likelihood intervals for every parameter (the other parameter,
if any, re-optimised): ``{t : chi2_prof(t) - chi2_min <= chi2_1(level)}`` with known
sigma, ``{t : (RSS_prof(t) - RSS_min) / (RSS_min / (n - k)) <= F(1, n - k)(level)}``
with estimated sigma. Profile intervals respect the bounds and the curvature of the
model, which Wald intervals ``theta_hat +- z se`` (also reported, from the Jacobian)
do not. An interval that reaches a bound is clipped there and flagged.

*LOO.* Each sample is left out in turn and the parameters are refitted,
warm-started at the full-data estimate, by Gauss-Newton iterations that reuse the
full-data Jacobian as the starting guess and updating it by Broyden's rank-one
secant formula (one model call per iteration, typically 2-4 per sample; active bounds
are handled by fixing the violated parameters); refits that stall or fail to converge
fall back to ``scipy.optimize.least_squares`` from the current point. ``loo="exact"`` always uses
``least_squares`` (warm-started). The LOO predictive sd is
``s_i sqrt(phi_(-i)^2 (1 + j_i A_(-i)^-1 j_i^T) + extra_i^2 / s_i^2)``: noise, the
parameter uncertainty of the refit and an optional caller-supplied extra term.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from os import PathLike
from typing import Any, Literal

import numpy as np
import pandas as pd
from foldq.uq import _stats
from scipy import optimize, stats

__all__ = [
    "Candidate",
    "StructureTest",
    "StructureResult",
    "CandidateFit",
    "BaselineSummary",
    "GainMetric",
    "GainResult",
    "DiagnosisResult",
    "read_measurements",
    "covariate_frame",
    "residual_structure",
    "fit_candidate",
    "diagnose",
]

logger = logging.getLogger(__name__)

BIAS_TEST = "mean"
"""Name of the mean-bias test in :class:`StructureResult` (its ``kind`` is ``"bias"``)."""

DEFAULT_REQUIRED = ("sample", "h_gel", "h_pdms", "angle_deg")
DEFAULT_POSITIVE = ("h_gel", "h_pdms", "hinge_width", "angle_sd")
DEFAULT_ALLOW_NAN = ("theta1_deg", "theta2_deg")
NON_COVARIATES = ("sample", "angle_deg", "angle_sd", "theta1_deg", "theta2_deg")

SigmaMode = Literal["auto", "known", "estimated"]
LooMethod = Literal["gn", "exact", "none"]


# --------------------------------------------------------------------------- helpers
def _f(x: Any) -> float | None:
    """Plain float for JSON (NaN and inf become None)."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _flist(a: Any) -> list[float | None]:
    return [_f(v) for v in np.asarray(a, dtype=float).ravel()]


def _as_vector(name: str, a: Any, n: int | None = None, *, positive: bool = False) -> np.ndarray:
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


# ------------------------------------------------------------------------- candidate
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
        shape (n,) for *all* samples (same units as the data, e.g. degrees).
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


class _Model:
    """Counting, memoising wrapper around ``Candidate.predict``."""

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


# ---------------------------------------------------------------------- measurements
def _row_label(df: pd.DataFrame, i: int) -> str:
    label = f"data row {i + 1} (line {i + 2})"
    if "sample" in df.columns:
        sid = df["sample"].iloc[i]
        if isinstance(sid, str) and sid.strip():
            label += f", sample {sid.strip()!r}"
    return label


def read_measurements(
    source: str | PathLike[str] | pd.DataFrame,
    required: Sequence[str] = DEFAULT_REQUIRED,
    *,
    positive: Sequence[str] = DEFAULT_POSITIVE,
    allow_nan: Sequence[str] = DEFAULT_ALLOW_NAN,
) -> pd.DataFrame:
    """Read and validate a table of measured samples.

    Parameters
    ----------
    source : path or pandas.DataFrame
        CSV file (header row, one sample per data row) or an already loaded frame.
    required : sequence of str
        Columns that must be present. ``"sample"`` (the sample id) is always kept
        as a string column; every other kept column is float.
    positive : sequence of str
        Columns whose values must be > 0 when present (thicknesses in mm, hinge
        width, measurement sd).
    allow_nan : sequence of str
        Columns in which empty cells are allowed (default: the partial angles
        ``theta1_deg``, ``theta2_deg``); an empty cell anywhere else is an error.

    Returns
    -------
    pandas.DataFrame
        ``sample`` (str) plus every numeric column (required ones, the optional
        ``angle_sd``, ``theta1_deg``, ``theta2_deg``, ``hinge_width`` and any further
        numeric covariate), with a fresh RangeIndex. Columns without a single numeric
        cell (free-text notes) are dropped with a warning.

    Raises
    ------
    ValueError
        Empty file, no data rows, missing or duplicated columns, a non-numeric,
        missing or non-finite cell, a non-positive value in a ``positive`` column, or
        a duplicated or empty sample id. The message names the data row (1-based,
        with the file line and the sample id when known) and the column.
    """
    if isinstance(source, pd.DataFrame):
        raw = source.copy()
        raw.columns = [str(c).strip() for c in raw.columns]
        what = "frame"
    else:
        what = str(source)
        try:
            header = pd.read_csv(source, header=None, nrows=1, dtype=str).iloc[0]
            raw = pd.read_csv(source, dtype=str, skipinitialspace=True)
        except pd.errors.EmptyDataError as exc:
            raise ValueError(f"{what}: file is empty (no header row)") from exc
        # pandas renames duplicated headers ("h_gel.1"); keep the names as written
        raw.columns = [str(c).strip() for c in header]
    dup_cols = raw.columns[raw.columns.duplicated()].tolist()
    if dup_cols:
        raise ValueError(f"{what}: header row: duplicated column(s) {dup_cols}")
    missing = [c for c in required if c not in raw.columns]
    if missing:
        raise ValueError(
            f"{what}: header row: missing required column(s) {missing}; found {list(raw.columns)}"
        )
    if len(raw) == 0:
        raise ValueError(f"{what}: no data rows")

    out: dict[str, Any] = {}
    if "sample" in raw.columns:
        ids = raw["sample"].astype("string").str.strip()
        for i, sid in enumerate(ids):
            if pd.isna(sid) or sid == "":
                raise ValueError(f"{what}: {_row_label(raw, i)}, column 'sample': empty sample id")
        seen: dict[str, int] = {}
        for i, sid in enumerate(ids):
            if sid in seen:
                raise ValueError(
                    f"{what}: {_row_label(raw, i)}, column 'sample': duplicated sample id "
                    f"{sid!r} (first at data row {seen[sid] + 1})"
                )
            seen[sid] = i
        out["sample"] = ids.astype(str).to_numpy()

    for col in raw.columns:
        if col == "sample":
            continue
        cells = raw[col]
        if pd.api.types.is_numeric_dtype(cells):
            num = pd.to_numeric(cells, errors="coerce").astype(float)
            present = cells.notna()
        else:
            text = cells.astype("string").str.strip()
            present = text.notna() & (text != "")
            num = pd.to_numeric(text.where(present), errors="coerce").astype(float)
        bad_text = present & num.isna()
        if bad_text.all() and col not in required:
            logger.warning("%s: column %r has no numeric cell; dropped", what, col)
            continue
        if bad_text.any():
            i = int(np.flatnonzero(bad_text.to_numpy())[0])
            raise ValueError(
                f"{what}: {_row_label(raw, i)}, column {col!r}: non-numeric value {cells.iloc[i]!r}"
            )
        values = num.to_numpy(dtype=float)
        if col not in allow_nan:
            nan = np.flatnonzero(np.isnan(values))
            if nan.size:
                raise ValueError(
                    f"{what}: {_row_label(raw, int(nan[0]))}, column {col!r}: missing value"
                )
        inf = np.flatnonzero(np.isinf(values))
        if inf.size:
            raise ValueError(
                f"{what}: {_row_label(raw, int(inf[0]))}, column {col!r}: non-finite value"
            )
        if col in positive:
            nonpos = np.flatnonzero(values <= 0)
            if nonpos.size:
                i = int(nonpos[0])
                raise ValueError(
                    f"{what}: {_row_label(raw, i)}, column {col!r}: must be > 0, got {values[i]}"
                )
        out[col] = values
    return pd.DataFrame(out)


def covariate_frame(
    measurements: pd.DataFrame, exclude: Sequence[str] = NON_COVARIATES
) -> pd.DataFrame:
    """Numeric covariate columns of a measurement table.

    Parameters
    ----------
    measurements : pandas.DataFrame
        Output of :func:`read_measurements`.
    exclude : sequence of str
        Columns that are not covariates (the id, the observed output and its parts:
        a residual always correlates with the output it is computed from).

    Returns
    -------
    pandas.DataFrame
        The remaining numeric columns, same row order.
    """
    cols = [
        c
        for c in measurements.columns
        if c not in exclude and pd.api.types.is_numeric_dtype(measurements[c])
    ]
    return measurements[cols].reset_index(drop=True)


# ------------------------------------------------------------------ residual structure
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
            "statistic": _f(self.statistic),
            "slope": _f(self.slope),
            "p_value": _f(self.p_value),
            "p_adjusted": _f(self.p_adjusted),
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


def _covariate_matrix(covariates: Any, n: int) -> tuple[list[str], np.ndarray]:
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
    r = _as_vector("residuals", residuals)
    n = r.size
    if n < 3:
        raise ValueError(f"need at least 3 residuals, got {n}")
    s = np.ones(n) if sd is None else _as_vector("sd", sd, n, positive=True)
    z = r / s
    names, x = _covariate_matrix(covariates, n)
    gen = np.random.default_rng(rng)
    bias_stat, bias_p, exact = _stats.sign_flip_test(z, n_perm=n_perm, rng=gen)
    if x.shape[1]:
        rho, p_trend = _stats.permutation_corr_test(z, x, method=method, n_perm=n_perm, rng=gen)
        xc = x - x.mean(axis=0)
        var = (xc * xc).sum(axis=0)
        with np.errstate(invalid="ignore", divide="ignore"):
            slope = np.where(var > 0, xc.T @ (r - r.mean()) / var, np.nan)
    else:
        rho = p_trend = slope = np.empty(0)
    p_all = np.concatenate([[bias_p], p_trend])
    p_adj = _stats.holm(p_all)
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


# ------------------------------------------------------------------------ candidate fit
@dataclass(frozen=True, eq=False)
class CandidateFit:
    """Fit, intervals, LR test and LOO predictions of one candidate.

    Attributes
    ----------
    name, params, story : str, tuple of str, str
        From the candidate.
    estimate, se : tuple of float
        Weighted least-squares estimate and Wald standard error (Jacobian).
    ci : tuple of (float, float)
        Profile-likelihood interval at ``ci_level`` for each parameter.
    ci_at_bound : tuple of (bool, bool)
        Whether each interval end was clipped at a parameter bound.
    ci_method, ci_level : str, float
    sigma_known : bool
        Known-sd likelihood (True) or noise scale profiled out (False).
    scale : float
        ``phi_hat`` (1.0 when sigma is known).
    chi2, chi2_null : float
        Weighted residual sums of squares at the estimate and at ``null``.
    n, n_par : int
        Samples and estimated parameters (``k`` plus 1 if the scale is estimated).
    m2ll, aicc, null_aicc : float
        ``-2 log L`` and AICc of the candidate and of its null (the baseline).
    lr_stat, lr_p, lr_test : float, float, str
        Likelihood-ratio statistic, p-value and reference distribution.
    gof_p : float
        Goodness of fit ``P(chi2_{n-k} >= chi2)`` (known sigma; NaN otherwise).
    y, sd, null_pred, fitted, loo_pred, loo_sd : numpy.ndarray, shape (n,)
        Data, per-sample scale ``s_i``, prediction at ``null``, prediction at the
        estimate, LOO predictions and LOO predictive sd.
    loo_rmse, null_rmse : float
        RMSE of the LOO predictions and of the null prediction (output units).
    loo_method : str
    n_predict_calls : int
        Number of distinct ``predict`` evaluations used by this fit.
    converged : bool
        Whether the full-data optimiser reported success.
    """

    name: str
    params: tuple[str, ...]
    story: str
    estimate: tuple[float, ...]
    se: tuple[float, ...]
    ci: tuple[tuple[float, float], ...]
    ci_at_bound: tuple[tuple[bool, bool], ...]
    ci_method: str
    ci_level: float
    sigma_known: bool
    scale: float
    chi2: float
    chi2_null: float
    n: int
    n_par: int
    m2ll: float
    aicc: float
    null_aicc: float
    lr_stat: float
    lr_p: float
    lr_test: str
    gof_p: float
    y: np.ndarray = field(repr=False)
    sd: np.ndarray = field(repr=False)
    null_pred: np.ndarray = field(repr=False)
    fitted: np.ndarray = field(repr=False)
    loo_pred: np.ndarray = field(repr=False)
    loo_sd: np.ndarray = field(repr=False)
    loo_rmse: float
    null_rmse: float
    loo_method: str
    n_predict_calls: int
    converged: bool

    @property
    def params_dict(self) -> dict[str, float]:
        """Parameter name -> estimate."""
        return dict(zip(self.params, self.estimate, strict=True))

    @property
    def ci_dict(self) -> dict[str, tuple[float, float]]:
        """Parameter name -> (lo, hi)."""
        return dict(zip(self.params, self.ci, strict=True))

    @property
    def noise_sd(self) -> np.ndarray:
        """Per-sample noise sd of the fitted likelihood, ``scale * sd`` (output units)."""
        return self.scale * self.sd

    def to_frame(self) -> pd.DataFrame:
        """One row per parameter: estimate, Wald se, profile interval."""
        return pd.DataFrame(
            {
                "estimate": self.estimate,
                "se": self.se,
                "ci_lo": [c[0] for c in self.ci],
                "ci_hi": [c[1] for c in self.ci],
                "lo_at_bound": [b[0] for b in self.ci_at_bound],
                "hi_at_bound": [b[1] for b in self.ci_at_bound],
            },
            index=pd.Index(self.params, name="param"),
        )

    def loo_frame(self) -> pd.DataFrame:
        """Per-sample data, fitted, LOO prediction and LOO predictive sd."""
        return pd.DataFrame(
            {
                "y": self.y,
                "null_pred": self.null_pred,
                "fitted": self.fitted,
                "loo_pred": self.loo_pred,
                "loo_sd": self.loo_sd,
            }
        )

    def to_dict(self, *, arrays: bool = True) -> dict[str, Any]:
        """JSON-serialisable dict (per-sample arrays as lists unless ``arrays=False``)."""
        d: dict[str, Any] = {
            "name": self.name,
            "story": self.story,
            "params": {p: _f(v) for p, v in self.params_dict.items()},
            "se": {p: _f(v) for p, v in zip(self.params, self.se, strict=True)},
            "ci": {p: [_f(c[0]), _f(c[1])] for p, c in self.ci_dict.items()},
            "ci_at_bound": {
                p: [bool(b[0]), bool(b[1])]
                for p, b in zip(self.params, self.ci_at_bound, strict=True)
            },
            "ci_method": self.ci_method,
            "ci_level": float(self.ci_level),
            "sigma_known": bool(self.sigma_known),
            "scale": _f(self.scale),
            "chi2": _f(self.chi2),
            "chi2_null": _f(self.chi2_null),
            "n": int(self.n),
            "n_par": int(self.n_par),
            "m2ll": _f(self.m2ll),
            "aicc": _f(self.aicc),
            "null_aicc": _f(self.null_aicc),
            "lr_stat": _f(self.lr_stat),
            "p_value": _f(self.lr_p),
            "lr_test": self.lr_test,
            "gof_p": _f(self.gof_p),
            "loo_rmse_deg": _f(self.loo_rmse),
            "null_rmse_deg": _f(self.null_rmse),
            "loo_method": self.loo_method,
            "n_predict_calls": int(self.n_predict_calls),
            "converged": bool(self.converged),
        }
        if arrays:
            d.update(
                fitted=_flist(self.fitted),
                loo_pred=_flist(self.loo_pred),
                loo_sd=_flist(self.loo_sd),
            )
        return d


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
        model: _Model,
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
        tol_o = self._tol[others]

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
                r0 = sub(u0)
                if not np.all(np.isfinite(r0)):
                    u0 = self.theta[others].copy()
                    r0 = sub(u0)
                u, r, _, ok = _gauss_newton(sub, u0, r0, self.jac[:, others], lo_o, hi_o, tol_o)
                if not ok:
                    res = self._lsq(sub, u, lo_o, hi_o)
                    if np.all(np.isfinite(res.fun)) and res.fun @ res.fun <= r @ r:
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
        w = _stats.chibar_weights(on_bound, corr)
        d_chi2 = self.chi2_null - self.chi2
        if d_chi2 <= 1e-9 * (1.0 + self.chi2_null):
            d_chi2 = 0.0  # round-off: the estimate is at the null
        mixture = any(on_bound)
        if self.sigma_known:
            stat = d_chi2
            p = _stats.lr_pvalue(stat, w)
            name = "chi-bar-square" if mixture else f"chi2({self.k})"
        else:
            s2 = self.chi2 / self.dof
            stat = d_chi2 / s2 if s2 > 0 else (np.inf if d_chi2 > 0 else 0.0)
            p = _stats.lr_pvalue(stat, w, denom_df=self.dof)
            name = f"F-bar(., {self.dof})" if mixture else f"F({self.k}, {self.dof})"
        if mixture:
            name += " weights " + "/".join(f"{v:.3g}" for v in w)
        return float(stat), float(p), name


def _m2ll_aicc(
    chi2: float, n: int, k: int, s: np.ndarray, sigma_known: bool
) -> tuple[float, float, int]:
    lvs = float(np.sum(np.log(s**2)))
    m2ll = _stats.gaussian_m2ll(chi2, n, lvs, sigma_known=sigma_known)
    n_par = k + (0 if sigma_known else 1)
    return m2ll, _stats.aicc(m2ll, n_par, n), n_par


def _fit(
    cand: Candidate,
    model: _Model,
    y: np.ndarray,
    s: np.ndarray,
    *,
    sigma_known: bool,
    ci_level: float,
    loo: LooMethod,
    extra_sd: np.ndarray | None,
    band_level: float = 0.9,
) -> CandidateFit:
    calls0 = model.calls
    ft = _Fitter(cand, model, y, s, sigma_known)
    theta, _, chi2, ok = ft.fit()
    se = np.sqrt(np.maximum(np.diag(ft.ainv), 0.0) * ft.phi2)
    se = np.where(np.diag(ft.ainv) > 0, se, np.nan)
    ci, at_bound = ft.profile_ci(ci_level)
    lr_stat, lr_p, lr_test = ft.lr()
    n, k = ft.n, ft.k
    m2ll, aicc_v, n_par = _m2ll_aicc(chi2, n, k, s, sigma_known)
    _, null_aicc, _ = _m2ll_aicc(ft.chi2_null, n, 0, s, sigma_known)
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
    y = _as_vector("y", y)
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
    s = np.ones(n) if sd is None else _as_vector("sd", sd, n, positive=True)
    extra = None if extra_pred_sd is None else _as_vector("extra_pred_sd", extra_pred_sd, n)
    return _fit(
        candidate,
        _Model(candidate, n),
        y,
        s,
        sigma_known=sigma == "known",
        ci_level=ci_level,
        loo=loo,
        extra_sd=extra,
    )


# ---------------------------------------------------------------------------- diagnose
VERDICT_RULE = (
    "Candidates are ranked by AICc (lowest first). The cause is the top-ranked candidate "
    "if and only if (a) its likelihood-ratio p-value against the nested baseline, "
    "Holm-adjusted over all candidates, is < alpha and (b) its LOO RMSE is below the "
    "baseline RMSE (the baseline has no fitted parameters, so its LOO RMSE is its RMSE); "
    "otherwise no cause is named. Other candidates whose AICc is within delta_aicc of the "
    "cause are 'indistinguishable' from it. 'unexplained' lists the covariates with a "
    "significant trend (Holm over bias + trends, alpha) in the residuals of the cause, or "
    "of the baseline when no cause is named; 'unexplained_bias' flags a remaining mean bias."
)


@dataclass(frozen=True)
class BaselineSummary:
    """Accuracy of the baseline prediction.

    Attributes
    ----------
    rmse : float
        RMSE of ``y - baseline_pred`` (output units); also its LOO RMSE (no fit).
    bias : float
        Mean residual ``mean(y - baseline_pred)``.
    mean_abs_pct : float
        ``mean(100 |pred - y| / |y|)``.
    mean_z : float
        Mean standardised residual ``mean((y - pred) / baseline_pred_sd)``.
    chi2_per_n : float
        ``mean(z^2)``; about 1 when ``baseline_pred_sd`` is calibrated.
    coverage : float
        Fraction of samples inside the central ``band_level`` Gaussian band.
    band_level : float
    m2ll, aicc : float
        Baseline ``-2 log L`` and AICc in the likelihood used for the candidates.
    n_par : int
        0 (known sigma) or 1 (estimated scale).
    """

    rmse: float
    bias: float
    mean_abs_pct: float
    mean_z: float
    chi2_per_n: float
    coverage: float
    band_level: float
    m2ll: float
    aicc: float
    n_par: int

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable dict."""
        return {
            "rmse_deg": _f(self.rmse),
            "loo_rmse_deg": _f(self.rmse),
            "bias_deg": _f(self.bias),
            "mean_abs_pct": _f(self.mean_abs_pct),
            "mean_z": _f(self.mean_z),
            "chi2_per_n": _f(self.chi2_per_n),
            "coverage": _f(self.coverage),
            "band_level": float(self.band_level),
            "m2ll": _f(self.m2ll),
            "aicc": _f(self.aicc),
            "n_par": int(self.n_par),
        }


@dataclass(frozen=True)
class GainMetric:
    """One accuracy metric for the baseline and the extended model (paired bootstrap CIs).

    Attributes
    ----------
    name : str
        ``"loo_rmse_deg"``, ``"mean_abs_pct"`` or ``"coverage"``.
    baseline, extended, difference : float
        Values and ``extended - baseline``.
    baseline_ci, extended_ci, difference_ci : (float, float)
        Percentile bootstrap intervals (samples resampled, predictions held fixed).
    """

    name: str
    baseline: float
    extended: float
    difference: float
    baseline_ci: tuple[float, float]
    extended_ci: tuple[float, float]
    difference_ci: tuple[float, float]

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable dict."""
        return {
            "baseline": _f(self.baseline),
            "extended": _f(self.extended),
            "difference": _f(self.difference),
            "baseline_ci": _flist(self.baseline_ci),
            "extended_ci": _flist(self.extended_ci),
            "difference_ci": _flist(self.difference_ci),
        }


@dataclass(frozen=True)
class GainResult:
    """Baseline versus extended model, out of sample.

    The extended model is scored by its LOO predictions and LOO predictive sd; the
    baseline by its given prediction and predictive sd (it has nothing fitted).

    Attributes
    ----------
    model : str
        Candidate used as the extended model.
    retained : bool
        Whether that candidate is the named cause (False: best-ranked, not retained).
    metrics : tuple of GainMetric
    band_level : float
        Nominal coverage of the predictive bands.
    level, n_boot : float, int
        Bootstrap interval level and resamples.
    """

    model: str
    retained: bool
    metrics: tuple[GainMetric, ...]
    band_level: float
    level: float
    n_boot: int

    def metric(self, name: str) -> GainMetric:
        """The metric called ``name``."""
        for m in self.metrics:
            if m.name == name:
                return m
        raise KeyError(name)

    def to_frame(self) -> pd.DataFrame:
        """One row per metric."""
        rows = []
        for m in self.metrics:
            rows.append(
                {
                    "metric": m.name,
                    "baseline": m.baseline,
                    "baseline_lo": m.baseline_ci[0],
                    "baseline_hi": m.baseline_ci[1],
                    "extended": m.extended,
                    "extended_lo": m.extended_ci[0],
                    "extended_hi": m.extended_ci[1],
                    "difference": m.difference,
                    "difference_lo": m.difference_ci[0],
                    "difference_hi": m.difference_ci[1],
                }
            )
        return pd.DataFrame(rows).set_index("metric")

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable dict."""
        d: dict[str, Any] = {
            "model": self.model,
            "retained": bool(self.retained),
            "band_level": float(self.band_level),
            "level": float(self.level),
            "n_boot": int(self.n_boot),
        }
        for m in self.metrics:
            d[m.name] = m.to_dict()
        return d


@dataclass(frozen=True, eq=False)
class DiagnosisResult:
    """Outcome of :func:`diagnose`.

    Attributes
    ----------
    n_samples : int
    alpha : float
    sigma_mode : {"known", "estimated"}
        Likelihood used for the candidates.
    sigma_switched : bool
        ``sigma="auto"`` switched from known to estimated because the best candidate
        failed the chi-square goodness-of-fit test (the supplied sd is too small).
    sample_ids : tuple of str or None
    y, baseline_pred, baseline_pred_sd : numpy.ndarray, shape (n,)
    covariates : pandas.DataFrame
    baseline : BaselineSummary
    structure : StructureResult
        Structure of the baseline residuals (standardised by ``baseline_pred_sd``).
    candidates : tuple of CandidateFit
        Ranked by AICc.
    p_adjusted : tuple of float
        Holm-adjusted LR p-values, aligned with ``candidates``.
    delta_aicc : tuple of float
        ``aicc - min(aicc)``, aligned with ``candidates``.
    akaike_weights : tuple of float
        Akaike weights over the baseline and all candidates, aligned with
        ``candidates`` (the baseline weight is ``baseline_weight``).
    baseline_weight : float
    loo_rmse_ci : tuple of (float, float)
        Bootstrap interval of each candidate's LOO RMSE, aligned with ``candidates``.
    baseline_rmse_ci : (float, float)
    cause : str or None
    indistinguishable : tuple of str
    unexplained : tuple of str
    unexplained_bias : bool
    cause_structure : StructureResult or None
        Structure of the residuals of the cause (standardised by its noise sd).
    gain : GainResult or None
    summary : str
    verdict_rule : str
    """

    n_samples: int
    alpha: float
    sigma_mode: str
    sigma_switched: bool
    sample_ids: tuple[str, ...] | None
    y: np.ndarray = field(repr=False)
    baseline_pred: np.ndarray = field(repr=False)
    baseline_pred_sd: np.ndarray = field(repr=False)
    covariates: pd.DataFrame = field(repr=False)
    baseline: BaselineSummary = field(repr=False)
    structure: StructureResult = field(repr=False)
    candidates: tuple[CandidateFit, ...] = field(repr=False)
    p_adjusted: tuple[float, ...] = field(repr=False)
    delta_aicc: tuple[float, ...] = field(repr=False)
    akaike_weights: tuple[float, ...] = field(repr=False)
    baseline_weight: float = field(repr=False)
    loo_rmse_ci: tuple[tuple[float, float], ...] = field(repr=False)
    baseline_rmse_ci: tuple[float, float] = field(repr=False)
    cause: str | None = None
    indistinguishable: tuple[str, ...] = ()
    unexplained: tuple[str, ...] = ()
    unexplained_bias: bool = False
    cause_structure: StructureResult | None = field(default=None, repr=False)
    gain: GainResult | None = field(default=None, repr=False)
    summary: str = ""
    verdict_rule: str = field(default=VERDICT_RULE, repr=False)

    def fit(self, name: str) -> CandidateFit:
        """The fit of candidate ``name``."""
        for c in self.candidates:
            if c.name == name:
                return c
        raise KeyError(name)

    @property
    def cause_fit(self) -> CandidateFit | None:
        """Fit of the named cause, or None."""
        return None if self.cause is None else self.fit(self.cause)

    @property
    def baseline_residuals(self) -> np.ndarray:
        """``y - baseline_pred``."""
        return self.y - self.baseline_pred

    def to_frame(self) -> pd.DataFrame:
        """Candidate ranking, one row per candidate (best first)."""
        rows = []
        for rank, (c, pa, da, w, ci) in enumerate(
            zip(
                self.candidates,
                self.p_adjusted,
                self.delta_aicc,
                self.akaike_weights,
                self.loo_rmse_ci,
                strict=True,
            ),
            start=1,
        ):
            rows.append(
                {
                    "rank": rank,
                    "name": c.name,
                    "params": ", ".join(
                        f"{p}={v:.4g} [{lo:.4g}, {hi:.4g}]"
                        for p, v, (lo, hi) in zip(c.params, c.estimate, c.ci, strict=True)
                    ),
                    "aicc": c.aicc,
                    "delta_aicc": da,
                    "akaike_weight": w,
                    "loo_rmse_deg": c.loo_rmse,
                    "loo_rmse_lo": ci[0],
                    "loo_rmse_hi": ci[1],
                    "lr_p": c.lr_p,
                    "p_adjusted": pa,
                    "cause": c.name == self.cause,
                    "indistinguishable": c.name in self.indistinguishable,
                }
            )
        return pd.DataFrame(rows).set_index("name")

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable dict (keys listed in the class docstring)."""
        cands = []
        for c, pa, da, w, ci in zip(
            self.candidates,
            self.p_adjusted,
            self.delta_aicc,
            self.akaike_weights,
            self.loo_rmse_ci,
            strict=True,
        ):
            d = c.to_dict(arrays=False)
            d.update(
                p_adjusted=_f(pa),
                delta_aicc=_f(da),
                akaike_weight=_f(w),
                loo_rmse_ci=_flist(ci),
            )
            cands.append(d)
        return {
            "n_samples": int(self.n_samples),
            "alpha": float(self.alpha),
            "sigma_mode": self.sigma_mode,
            "sigma_switched": bool(self.sigma_switched),
            "sample_ids": None if self.sample_ids is None else list(self.sample_ids),
            "baseline": {
                **self.baseline.to_dict(),
                "akaike_weight": _f(self.baseline_weight),
                "rmse_ci": _flist(self.baseline_rmse_ci),
            },
            "structure": self.structure.to_dict(),
            "candidates": cands,
            "cause": self.cause,
            "indistinguishable": list(self.indistinguishable),
            "unexplained": list(self.unexplained),
            "unexplained_bias": bool(self.unexplained_bias),
            "cause_structure": None
            if self.cause_structure is None
            else self.cause_structure.to_dict(),
            "gain": None if self.gain is None else self.gain.to_dict(),
            "summary": self.summary,
            "verdict_rule": self.verdict_rule,
        }


def _gain(
    y: np.ndarray,
    base_pred: np.ndarray,
    base_sd: np.ndarray,
    ext: CandidateFit,
    *,
    retained: bool,
    band_level: float,
    level: float,
    n_boot: int,
    rng: np.random.Generator,
) -> GainResult:
    n = y.size
    q_base = float(stats.norm.ppf(0.5 + band_level / 2))
    if ext.sigma_known:
        q_ext = q_base
    else:
        q_ext = float(stats.t.ppf(0.5 + band_level / 2, max(n - 1 - len(ext.params), 1)))
    with np.errstate(divide="ignore", invalid="ignore"):
        ape_b = np.where(y != 0, 100 * np.abs(base_pred - y) / np.abs(y), np.nan)
        ape_e = np.where(y != 0, 100 * np.abs(ext.loo_pred - y) / np.abs(y), np.nan)
    se_b = (base_pred - y) ** 2
    se_e = (ext.loo_pred - y) ** 2
    cov_b = (np.abs(y - base_pred) <= q_base * base_sd).astype(float)
    cov_e = (np.abs(y - ext.loo_pred) <= q_ext * ext.loo_sd).astype(float)

    def metrics(idx: np.ndarray) -> np.ndarray:
        rb = np.sqrt(se_b[idx].mean(axis=-1))
        re = np.sqrt(se_e[idx].mean(axis=-1))
        with np.errstate(invalid="ignore"):
            mb = np.nanmean(ape_b[idx], axis=-1)
            me = np.nanmean(ape_e[idx], axis=-1)
        cb = cov_b[idx].mean(axis=-1)
        ce = cov_e[idx].mean(axis=-1)
        return np.stack([rb, re, re - rb, mb, me, me - mb, cb, ce, ce - cb], axis=-1)

    point = metrics(np.arange(n))
    lo, hi = _stats.paired_bootstrap(metrics, n, n_boot=n_boot, level=level, rng=rng)
    out = []
    for m, name in enumerate(("loo_rmse_deg", "mean_abs_pct", "coverage")):
        j = 3 * m
        out.append(
            GainMetric(
                name,
                float(point[j]),
                float(point[j + 1]),
                float(point[j + 2]),
                (float(lo[j]), float(hi[j])),
                (float(lo[j + 1]), float(hi[j + 1])),
                (float(lo[j + 2]), float(hi[j + 2])),
            )
        )
    return GainResult(ext.name, retained, tuple(out), float(band_level), float(level), int(n_boot))


def _fmt_params(c: CandidateFit) -> str:
    return ", ".join(
        f"{p} = {v:.3g} [{lo:.3g}, {hi:.3g}]"
        for p, v, (lo, hi) in zip(c.params, c.estimate, c.ci, strict=True)
    )


def _structure_text(st: StructureResult) -> str:
    parts = []
    for t in st.tests:
        if t.significant:
            what = "mean bias" if t.kind == "bias" else f"trend vs {t.name}"
            parts.append(f"{what} (p_adj = {t.p_adjusted:.2g})")
    return ", ".join(parts) if parts else "none"


def diagnose(
    y: Any,
    sd: Any,
    baseline_pred: Any,
    baseline_pred_sd: Any,
    covariates: pd.DataFrame | Mapping[str, Any] | None,
    candidates: Sequence[Candidate],
    *,
    alpha: float = 0.05,
    rng: int | np.random.Generator | None = None,
    sigma: SigmaMode = "auto",
    ci_level: float = 0.95,
    band_level: float = 0.90,
    delta_aicc: float = 2.0,
    n_perm: int = 9999,
    n_boot: int = 2000,
    boot_level: float = 0.95,
    loo: LooMethod = "gn",
    extra_pred_sd: Any = None,
    sample_ids: Sequence[Any] | None = None,
) -> DiagnosisResult:
    """Find where the baseline is systematically wrong and which extension explains it.

    Parameters
    ----------
    y : array_like, shape (n,)
        Observed outputs (e.g. fold angles, deg).
    sd : float or array_like, shape (n,), or None
        Per-sample noise sd of ``y`` about an extended model (typically the
        measurement sd, deg); it weights the candidate fits. None: equal weights and
        an estimated noise scale.
    baseline_pred, baseline_pred_sd : array_like, shape (n,)
        Baseline prediction and its predictive sd (propagated input uncertainty
        plus measurement noise); used for the baseline residual structure, accuracy
        and band coverage.
    covariates : pandas.DataFrame, mapping or None
        Numeric covariates, ``n`` rows (see :func:`covariate_frame`).
    candidates : sequence of Candidate
        Extensions to score (unique names); each must reduce to the baseline at its
        ``null`` (checked; a mismatch is logged, and the LR test uses the candidate's
        own null prediction).
    alpha : float
        Significance level (structure tests and the verdict).
    rng : int or numpy.random.Generator, optional
        Seed or generator for permutations and bootstrap (``default_rng`` is called
        once; the same seed gives the same numbers).
    sigma : {"auto", "known", "estimated"}
        Candidate likelihood. ``"known"``: ``sd`` is the absolute noise sd.
        ``"estimated"``: ``sd`` gives relative weights and the scale is profiled out.
        ``"auto"`` (default): estimated if ``sd`` is None; otherwise known, unless the
        best candidate (lowest AICc) fails the chi-square goodness-of-fit test at
        ``alpha`` (the data scatter more than ``sd`` allows, so chi-square LR tests
        would be anti-conservative), in which case all candidates are refitted with
        an estimated scale (F-tests).
    ci_level : float
        Level of the profile-likelihood parameter intervals.
    band_level : float
        Nominal coverage of the predictive bands scored in ``gain``.
    delta_aicc : float
        AICc margin for ``indistinguishable``.
    n_perm : int
        Permutations of the structure tests.
    n_boot, boot_level : int, float
        Bootstrap resamples and interval level of the gain metrics.
    loo : {"gn", "exact"}
        LOO refit method (see :func:`fit_candidate`).
    extra_pred_sd : float or array_like, optional
        Extra predictive sd of the extended model (input uncertainty it does not
        absorb), added in quadrature to its LOO predictive sd.
    sample_ids : sequence, optional
        Sample identifiers, kept for reporting.

    Returns
    -------
    DiagnosisResult

    Notes
    -----
    Verdict rule (also in ``DiagnosisResult.verdict_rule``): candidates are ranked by
    AICc. The cause is the top-ranked candidate if and only if its LR p-value,
    Holm-adjusted over the candidates, is < ``alpha`` **and** its LOO RMSE is below
    the baseline RMSE. Other candidates within ``delta_aicc`` (2) AICc of the cause
    are ``indistinguishable``. ``unexplained`` lists covariates with a significant
    residual trend left by the cause (or by the baseline when there is no cause) and
    ``unexplained_bias`` a remaining mean bias. With no structure and no cause the
    summary says that no discrepancy beyond noise was found.
    """
    if not 0 < alpha < 1:
        raise ValueError(f"alpha must be in (0, 1), got {alpha}")
    if sigma not in ("auto", "known", "estimated"):
        raise ValueError(f"sigma must be 'auto', 'known' or 'estimated', got {sigma!r}")
    if loo not in ("gn", "exact"):
        raise ValueError(f"loo must be 'gn' or 'exact' in diagnose, got {loo!r}")
    yv = _as_vector("y", y)
    n = yv.size
    b = _as_vector("baseline_pred", baseline_pred, n)
    bsd = _as_vector("baseline_pred_sd", baseline_pred_sd, n, positive=True)
    s = np.ones(n) if sd is None else _as_vector("sd", sd, n, positive=True)
    extra = None if extra_pred_sd is None else _as_vector("extra_pred_sd", extra_pred_sd, n)
    names, _ = _covariate_matrix(covariates, n)
    cov_df = (
        pd.DataFrame(index=range(n))
        if covariates is None
        else pd.DataFrame(covariates).reset_index(drop=True)[names]
    )
    cands = list(candidates)
    if not cands:
        raise ValueError("need at least one candidate")
    cnames = [c.name for c in cands]
    if len(set(cnames)) != len(cnames):
        raise ValueError(f"candidate names must be unique, got {cnames}")
    if sigma == "known" and sd is None:
        raise ValueError("sigma='known' needs sd")
    ids = None if sample_ids is None else tuple(str(v) for v in sample_ids)
    if ids is not None and len(ids) != n:
        raise ValueError(f"sample_ids has {len(ids)} entries, expected {n}")
    gen = np.random.default_rng(rng)

    # baseline residuals and their structure
    resid = yv - b
    z = resid / bsd
    structure = residual_structure(resid, cov_df, bsd, alpha=alpha, n_perm=n_perm, rng=gen)

    # fit every candidate (models memoised, so a refit in another sigma mode is cheap)
    models = {c.name: _Model(c, n) for c in cands}
    for c in cands:
        f0 = models[c.name](np.array(c.null))
        tol = 1e-6 * (1.0 + float(np.max(np.abs(b))))
        if np.max(np.abs(f0 - b)) > tol:
            logger.warning(
                "candidate %r: prediction at null differs from baseline_pred by up to %.3g",
                c.name,
                float(np.max(np.abs(f0 - b))),
            )

    def fit_all(known: bool) -> list[CandidateFit]:
        return [
            _fit(
                c,
                models[c.name],
                yv,
                s,
                sigma_known=known,
                ci_level=ci_level,
                loo=loo,
                extra_sd=extra,
            )
            for c in cands
        ]

    mode = "estimated" if sigma == "estimated" or sd is None else "known"
    fits = fit_all(mode == "known")
    switched = False
    if sigma == "auto" and mode == "known":
        best = min(fits, key=lambda f: f.aicc)
        if best.gof_p < alpha:
            logger.info(
                "best candidate %r fails chi-square goodness of fit (p = %.3g): "
                "refitting with an estimated noise scale",
                best.name,
                best.gof_p,
            )
            mode, switched = "estimated", True
            fits = fit_all(False)
    known = mode == "known"

    # baseline in the same likelihood
    chi2_b = float(np.sum((resid / s) ** 2))
    m2ll_b, aicc_b, npar_b = _m2ll_aicc(chi2_b, n, 0, s, known)
    q_band = float(stats.norm.ppf(0.5 + band_level / 2))
    with np.errstate(divide="ignore", invalid="ignore"):
        ape = np.where(yv != 0, 100 * np.abs(b - yv) / np.abs(yv), np.nan)
    base_rmse = float(np.sqrt(np.mean(resid**2)))
    baseline = BaselineSummary(
        rmse=base_rmse,
        bias=float(resid.mean()),
        mean_abs_pct=float(np.nanmean(ape)),
        mean_z=float(z.mean()),
        chi2_per_n=float(np.mean(z**2)),
        coverage=float(np.mean(np.abs(resid) <= q_band * bsd)),
        band_level=float(band_level),
        m2ll=m2ll_b,
        aicc=aicc_b,
        n_par=npar_b,
    )

    # ranking, multiplicity, weights
    order = sorted(range(len(fits)), key=lambda i: (fits[i].aicc, fits[i].name))
    fits = [fits[i] for i in order]
    p_adj = _stats.holm([f.lr_p for f in fits])
    a = np.array([f.aicc for f in fits])
    d_aicc = a - a.min()
    all_aicc = np.concatenate([[aicc_b], a])
    rel = np.exp(-0.5 * (all_aicc - all_aicc.min()))
    wts = rel / rel.sum()
    se_mat = np.array([(f.loo_pred - yv) ** 2 for f in fits] + [resid**2])

    def rmse_boot(idx: np.ndarray) -> np.ndarray:
        return np.sqrt(se_mat[:, idx].mean(axis=-1)).T

    lo, hi = _stats.paired_bootstrap(rmse_boot, n, n_boot=n_boot, level=boot_level, rng=gen)
    loo_ci = tuple((float(lo[i]), float(hi[i])) for i in range(len(fits)))
    base_ci = (float(lo[-1]), float(hi[-1]))

    # verdict
    top = fits[0]
    cause = top.name if (p_adj[0] < alpha and top.loo_rmse < base_rmse) else None
    indist: tuple[str, ...] = ()
    if cause is not None:
        indist = tuple(f.name for f, d in zip(fits[1:], d_aicc[1:], strict=True) if d <= delta_aicc)
        cause_fit = fits[0]
        cause_structure = residual_structure(
            yv - cause_fit.fitted,
            cov_df,
            cause_fit.noise_sd,
            alpha=alpha,
            n_perm=n_perm,
            rng=gen,
        )
        left = cause_structure
    else:
        cause_structure = None
        left = structure
    unexplained = left.significant_covariates
    unexplained_bias = left.bias_significant

    gain = _gain(
        yv,
        b,
        bsd,
        top,
        retained=cause is not None,
        band_level=band_level,
        level=boot_level,
        n_boot=n_boot,
        rng=gen,
    )

    # summary
    lines = [
        f"{n} samples; baseline RMSE {base_rmse:.3g}, bias {baseline.bias:+.3g}, "
        f"mean |error| {baseline.mean_abs_pct:.3g} %, "
        f"{100 * baseline.coverage:.0f} % inside the {100 * band_level:.0f} % band.",
        f"Baseline residual structure (Holm, alpha = {alpha}): {_structure_text(structure)}.",
        f"Candidate likelihood: sigma {mode}"
        + (" (switched: overdispersion)" if switched else "")
        + ".",
    ]
    if cause is not None:
        g = gain.metric("loo_rmse_deg")
        lines.append(
            f"Cause: {cause} ({_fmt_params(top)}), LR p_adj = {p_adj[0]:.2g}, "
            f"LOO RMSE {base_rmse:.3g} -> {top.loo_rmse:.3g} "
            f"(difference {g.difference:+.3g} [{g.difference_ci[0]:+.3g}, "
            f"{g.difference_ci[1]:+.3g}])."
        )
        if indist:
            lines.append(f"Indistinguishable (AICc within {delta_aicc:g}): {', '.join(indist)}.")
    elif structure.any_significant:
        lines.append(
            f"A systematic discrepancy was found but no candidate explains it (best: "
            f"{top.name}, p_adj = {p_adj[0]:.2g}, LOO RMSE {top.loo_rmse:.3g} vs "
            f"{base_rmse:.3g})."
        )
    else:
        lines.append(
            f"No discrepancy beyond noise was found (best candidate {top.name}: "
            f"p_adj = {p_adj[0]:.2g}, LOO RMSE {top.loo_rmse:.3g} vs {base_rmse:.3g})."
        )
    if unexplained or unexplained_bias:
        what = list(unexplained) + (["mean bias"] if unexplained_bias else [])
        lines.append(f"Unexplained structure left: {', '.join(what)}.")
    summary = " ".join(lines)
    logger.info("%s", summary)

    return DiagnosisResult(
        n_samples=n,
        alpha=float(alpha),
        sigma_mode=mode,
        sigma_switched=switched,
        sample_ids=ids,
        y=yv,
        baseline_pred=b,
        baseline_pred_sd=bsd,
        covariates=cov_df,
        baseline=baseline,
        structure=structure,
        candidates=tuple(fits),
        p_adjusted=tuple(float(v) for v in p_adj),
        delta_aicc=tuple(float(v) for v in d_aicc),
        akaike_weights=tuple(float(v) for v in wts[1:]),
        baseline_weight=float(wts[0]),
        loo_rmse_ci=loo_ci,
        baseline_rmse_ci=base_ci,
        cause=cause,
        indistinguishable=indist,
        unexplained=tuple(unexplained),
        unexplained_bias=bool(unexplained_bias),
        cause_structure=cause_structure,
        gain=gain,
        summary=summary,
    )
