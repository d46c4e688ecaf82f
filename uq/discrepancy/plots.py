"""Figures for :class:`~uq.discrepancy.DiagnosisResult` (matplotlib).

Each function takes a result object and returns a :class:`matplotlib.figure.Figure`
without showing or saving it; callers save with ``fig.savefig(path)``. The figures are
created without :mod:`matplotlib.pyplot`, so importing this module selects no backend and
leaves no global figure state (nothing to close).
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure
from scipy import stats

from .result import DiagnosisResult

__all__ = ["plot_residuals", "plot_ranking", "plot_predicted_vs_observed"]


def plot_residuals(result: DiagnosisResult, *, units: str = "deg", ncols: int = 3) -> Figure:
    """Baseline residuals (and those of the cause) against each covariate.

    Parameters
    ----------
    result : DiagnosisResult
    units : str
        Units of the output, for the axis label.
    ncols : int
        Panels per row.

    Returns
    -------
    matplotlib.figure.Figure
        One panel per covariate: baseline residuals with +-1 predictive sd error bars,
        an OLS trend line, the Holm-adjusted trend p-value in the title, and the
        residuals of the cause (if any) in a second colour.
    """
    cov = result.covariates
    names = list(cov.columns) or ["index"]
    ncols = max(1, min(ncols, len(names)))
    nrows = math.ceil(len(names) / ncols)
    fig = Figure(figsize=(4.0 * ncols, 3.2 * nrows), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False)
    r = result.baseline_residuals
    cause = result.cause_fit
    for ax, name in zip(axes.ravel(), names, strict=False):
        x = cov[name].to_numpy(float) if name in cov else np.arange(result.n_samples, dtype=float)
        ax.axhline(0.0, color="0.6", lw=0.8)
        ax.errorbar(
            x,
            r,
            yerr=result.baseline_pred_sd,
            fmt="o",
            ms=4,
            color="C0",
            alpha=0.8,
            label="baseline",
        )
        if np.ptp(x) > 0:
            slope, icpt = np.polyfit(x, r, 1)
            xs = np.linspace(x.min(), x.max(), 2)
            ax.plot(xs, icpt + slope * xs, color="C0", lw=1)
        if cause is not None:
            ax.plot(
                x,
                result.y - cause.fitted,
                "s",
                ms=4,
                color="C3",
                alpha=0.8,
                label=f"after {cause.name}",
            )
        title = name
        try:
            t = result.structure.test(name)
            title += f"  (rho = {t.statistic:.2f}, p_adj = {t.p_adjusted:.2g})"
        except KeyError:
            pass
        ax.set_title(title, fontsize=9)
        ax.set_xlabel(name)
        ax.set_ylabel(f"observed - predicted ({units})")
    for ax in axes.ravel()[len(names) :]:
        ax.set_visible(False)
    axes.ravel()[0].legend(fontsize=8)
    return fig


def plot_ranking(result: DiagnosisResult, *, units: str = "deg") -> Figure:
    """Candidate ranking: LOO RMSE with bootstrap intervals and delta AICc.

    Parameters
    ----------
    result : DiagnosisResult
    units : str
        Units of the output.

    Returns
    -------
    matplotlib.figure.Figure
        Left: LOO RMSE of each candidate (bootstrap interval) against the baseline
        RMSE (shaded interval); right: AICc relative to the best candidate, with the
        baseline and the ``indistinguishable`` margin. The cause is highlighted.
    """
    fits = result.candidates
    names = [f.name for f in fits]
    ypos = np.arange(len(fits))[::-1]
    colors = [
        "C3" if n == result.cause else ("C1" if n in result.indistinguishable else "C0")
        for n in names
    ]
    fig = Figure(figsize=(10, 0.5 * len(fits) + 2), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2, sharey=True)
    rmse = np.array([f.loo_rmse for f in fits])
    ci = np.array(result.loo_rmse_ci)
    ax1.barh(ypos, rmse, color=colors, alpha=0.8)
    ax1.errorbar(rmse, ypos, xerr=np.abs(ci.T - rmse), fmt="none", ecolor="k", capsize=3)
    ax1.axvline(result.baseline.rmse, color="k", ls="--", lw=1, label="baseline")
    ax1.axvspan(*result.baseline_rmse_ci, color="0.85", zorder=0)
    ax1.set_yticks(ypos, names)
    ax1.set_xlabel(f"LOO RMSE ({units})")
    ax1.legend(fontsize=8)
    base_d = result.baseline.aicc - min(f.aicc for f in fits)
    d = np.array(result.delta_aicc)
    ax2.barh(ypos, d, color=colors, alpha=0.8)
    ax2.axvline(2.0, color="0.5", ls=":", lw=1, label="delta AICc = 2")
    ax2.set_xlabel("AICc - best AICc")
    ax2.set_title(f"baseline: {base_d:+.3g}", fontsize=9)
    ax2.legend(fontsize=8)
    for y0, pa in zip(ypos, result.p_adjusted, strict=True):
        ax2.text(max(d.max(), 1.0) * 0.02, y0, f"p_adj = {pa:.2g}", va="center", fontsize=8)
    fig.suptitle(f"cause: {result.cause}", fontsize=10)
    return fig


def plot_predicted_vs_observed(result: DiagnosisResult, *, units: str = "deg") -> Figure:
    """Observed against predicted, before (baseline) and after (LOO of the extension).

    Parameters
    ----------
    result : DiagnosisResult
    units : str
        Units of the output.

    Returns
    -------
    matplotlib.figure.Figure
        Two panels sharing axes: the baseline prediction with its band, and the
        leave-one-out prediction of the extended model (the cause, or the best
        candidate if none is retained) with its LOO band, both at the gain's nominal
        level, against the 1:1 line.
    """
    y = result.y
    gain = result.gain
    ext = result.fit(gain.model) if gain is not None else result.candidates[0]
    level = gain.band_level if gain is not None else 0.9
    q = float(stats.norm.ppf(0.5 + level / 2))
    fig = Figure(figsize=(9, 4.3), layout="constrained")
    axes = fig.subplots(1, 2, sharex=True, sharey=True)
    panels = [
        (
            "baseline",
            result.baseline_pred,
            result.baseline_pred_sd,
            result.baseline.rmse,
            result.baseline.coverage,
        ),
        (
            f"{ext.name} (LOO)" + ("" if ext.name == result.cause else ", not retained"),
            ext.loo_pred,
            ext.loo_sd,
            ext.loo_rmse,
            gain.metric("coverage").extended if gain is not None else float("nan"),
        ),
    ]
    lo = min(y.min(), *(p[1].min() for p in panels))
    hi = max(y.max(), *(p[1].max() for p in panels))
    pad = 0.05 * (hi - lo + 1e-12)
    for ax, (title, pred, sd, rmse, cover) in zip(axes, panels, strict=True):
        ax.plot([lo - pad, hi + pad], [lo - pad, hi + pad], color="0.6", lw=0.8)
        ax.errorbar(pred, y, xerr=q * sd, fmt="o", ms=4, alpha=0.8)
        ax.set_title(
            f"{title}\nRMSE {rmse:.3g} {units}, {100 * cover:.0f} % in {100 * level:.0f} % band",
            fontsize=9,
        )
        ax.set_xlabel(f"predicted ({units})")
        ax.set_aspect("equal", adjustable="box")
    axes[0].set_ylabel(f"observed ({units})")
    return fig
