"""Scores of the baseline and of an extended model, with paired bootstrap intervals.

The baseline is scored by its given prediction and predictive sd (nothing is fitted, so its
LOO RMSE is its RMSE); an extended model by its leave-one-out predictions and LOO predictive
sd. The metrics are the RMSE, the mean absolute percentage error
``100 |predicted - observed| / |observed|`` and the coverage of the central Gaussian (or
Student-t, for an estimated noise scale) predictive band; their intervals come from a paired
bootstrap over samples (predictions held fixed).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd
from scipy import stats

from . import stattests
from .common import flist, fnum, m2ll_aicc

if TYPE_CHECKING:
    from .result import CandidateFit

__all__ = [
    "BaselineSummary",
    "GainMetric",
    "GainResult",
    "GAIN_METRICS",
    "baseline_summary",
    "gain",
    "rmse_intervals",
]

GAIN_METRICS = ("loo_rmse", "mean_abs_pct", "coverage")
"""Names of the metrics in :class:`GainResult` (same order as ``GainResult.metrics``)."""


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
            "rmse": fnum(self.rmse),
            "loo_rmse": fnum(self.rmse),
            "bias": fnum(self.bias),
            "mean_abs_pct": fnum(self.mean_abs_pct),
            "mean_z": fnum(self.mean_z),
            "chi2_per_n": fnum(self.chi2_per_n),
            "coverage": fnum(self.coverage),
            "band_level": float(self.band_level),
            "m2ll": fnum(self.m2ll),
            "aicc": fnum(self.aicc),
            "n_par": int(self.n_par),
        }


@dataclass(frozen=True)
class GainMetric:
    """One accuracy metric for the baseline and the extended model (paired bootstrap CIs).

    Attributes
    ----------
    name : str
        ``"loo_rmse"``, ``"mean_abs_pct"`` or ``"coverage"``.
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
            "baseline": fnum(self.baseline),
            "extended": fnum(self.extended),
            "difference": fnum(self.difference),
            "baseline_ci": flist(self.baseline_ci),
            "extended_ci": flist(self.extended_ci),
            "difference_ci": flist(self.difference_ci),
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


def gain(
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
    """Baseline versus the LOO predictions of ``ext`` (see the module docstring).

    Parameters
    ----------
    y, base_pred, base_sd : numpy.ndarray, shape (n,)
        Observations, baseline prediction and its predictive sd (output units).
    ext : CandidateFit
        The extended model (its ``loo_pred`` and ``loo_sd`` are scored).
    retained : bool
        Whether ``ext`` is the named cause.
    band_level : float
        Nominal coverage of the predictive bands.
    level, n_boot : float, int
        Bootstrap interval level and resamples.
    rng : numpy.random.Generator

    Returns
    -------
    GainResult
    """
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
    lo, hi = stattests.paired_bootstrap(metrics, n, n_boot=n_boot, level=level, rng=rng)
    out = []
    for m, name in enumerate(GAIN_METRICS):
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




def baseline_summary(
    y: np.ndarray,
    pred: np.ndarray,
    pred_sd: np.ndarray,
    s: np.ndarray,
    *,
    sigma_known: bool,
    band_level: float,
) -> BaselineSummary:
    """Accuracy of the baseline, and its -2 log L / AICc in the candidates' likelihood.

    Parameters
    ----------
    y, pred, pred_sd : numpy.ndarray, shape (n,)
        Observations, baseline prediction and its predictive sd (output units).
    s : numpy.ndarray, shape (n,)
        Per-sample scales of the candidate likelihood (see :mod:`uq.discrepancy.fit`).
    sigma_known : bool
        Known-sd likelihood (True) or noise scale profiled out.
    band_level : float
        Nominal coverage of the central Gaussian band ``pred +- q pred_sd``.
    """
    n = y.size
    resid = y - pred
    z = resid / pred_sd
    chi2_b = float(np.sum((resid / s) ** 2))
    m2ll_b, aicc_b, npar_b = m2ll_aicc(chi2_b, n, 0, s, sigma_known)
    q_band = float(stats.norm.ppf(0.5 + band_level / 2))
    with np.errstate(divide="ignore", invalid="ignore"):
        ape = np.where(y != 0, 100 * np.abs(pred - y) / np.abs(y), np.nan)
    return BaselineSummary(
        rmse=float(np.sqrt(np.mean(resid**2))),
        bias=float(resid.mean()),
        mean_abs_pct=float(np.nanmean(ape)),
        mean_z=float(z.mean()),
        chi2_per_n=float(np.mean(z**2)),
        coverage=float(np.mean(np.abs(resid) <= q_band * pred_sd)),
        band_level=float(band_level),
        m2ll=m2ll_b,
        aicc=aicc_b,
        n_par=npar_b,
    )


def rmse_intervals(
    y: np.ndarray,
    preds: list[np.ndarray],
    *,
    n_boot: int,
    level: float,
    rng: np.random.Generator,
) -> list[tuple[float, float]]:
    """Paired percentile-bootstrap intervals of the RMSE of each prediction in ``preds``.

    All predictions are resampled with the same sample indices (output units).
    """
    se_mat = np.array([(p - y) ** 2 for p in preds])

    def rmse_boot(idx: np.ndarray) -> np.ndarray:
        return np.sqrt(se_mat[:, idx].mean(axis=-1)).T

    lo, hi = stattests.paired_bootstrap(rmse_boot, y.size, n_boot=n_boot, level=level, rng=rng)
    return [(float(lo[i]), float(hi[i])) for i in range(len(preds))]
