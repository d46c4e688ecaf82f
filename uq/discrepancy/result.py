"""Result objects: one candidate's fit (:class:`CandidateFit`), the verdict of
:func:`uq.discrepancy.diagnose` (:class:`DiagnosisResult`) and its :class:`Evidence`."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from .common import flist, fnum
from .gain import BaselineSummary, GainResult
from .structure import StructureResult

__all__ = ["VERDICT_RULE", "CandidateFit", "DiagnosisResult", "Evidence"]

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
        Whether each interval end was clipped at a parameter bound (the search range):
        such an interval is truncated, the data allow values beyond it.
    bounds : tuple of (float, float)
        The candidate's search range of each parameter.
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
    bounds: tuple[tuple[float, float], ...]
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
    def at_bound(self) -> tuple[bool, ...]:
        """Per parameter: whether its interval ends on a search bound (either end)."""
        return tuple(bool(a or b) for a, b in self.ci_at_bound)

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
            "params": {p: fnum(v) for p, v in self.params_dict.items()},
            "se": {p: fnum(v) for p, v in zip(self.params, self.se, strict=True)},
            "ci": {p: [fnum(c[0]), fnum(c[1])] for p, c in self.ci_dict.items()},
            "ci_at_bound": {
                p: [bool(b[0]), bool(b[1])]
                for p, b in zip(self.params, self.ci_at_bound, strict=True)
            },
            "at_bound": {p: b for p, b in zip(self.params, self.at_bound, strict=True)},
            "bounds": {
                p: [fnum(b[0]), fnum(b[1])] for p, b in zip(self.params, self.bounds, strict=True)
            },
            "ci_method": self.ci_method,
            "ci_level": float(self.ci_level),
            "sigma_known": bool(self.sigma_known),
            "scale": fnum(self.scale),
            "chi2": fnum(self.chi2),
            "chi2_null": fnum(self.chi2_null),
            "n": int(self.n),
            "n_par": int(self.n_par),
            "m2ll": fnum(self.m2ll),
            "aicc": fnum(self.aicc),
            "null_aicc": fnum(self.null_aicc),
            "lr_stat": fnum(self.lr_stat),
            "p_value": fnum(self.lr_p),
            "lr_test": self.lr_test,
            "gof_p": fnum(self.gof_p),
            "loo_rmse": fnum(self.loo_rmse),
            "null_rmse": fnum(self.null_rmse),
            "loo_method": self.loo_method,
            "n_predict_calls": int(self.n_predict_calls),
            "converged": bool(self.converged),
        }
        if arrays:
            d.update(
                fitted=flist(self.fitted),
                loo_pred=flist(self.loo_pred),
                loo_sd=flist(self.loo_sd),
            )
        return d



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
class Evidence:
    """How strong the evidence behind a verdict is (shown beside the verdict).

    Attributes
    ----------
    n_samples, min_samples, n_candidates : int
        Samples used, the fewest the method accepts, candidates scored.
    sigma_mode : {"known", "estimated"}
    sigma_switched : bool
        The supplied sd was too small for the data (overdispersion): F-tests were used.
    truncated : tuple of str
        Parameters of the cause (or, without a cause, of the best-ranked candidate) whose
        interval ends on the search bound of the candidate (``CandidateFit.ci_at_bound``):
        the data allow values beyond the range that was searched.
    power : float or None
        Target power of ``detectable`` (None: not computed; :func:`diagnose` leaves it
        to the caller, who knows the noise and the effect sizes of interest).
    detectable : tuple of (str, float, float)
        ``(candidate, lower, upper)``: smallest departures from the null below / above it
        that the samples would detect with probability ``power`` (NaN: none in range).
    caveats : tuple of str
        Plain sentences, e.g. few samples or a truncated interval.
    """

    n_samples: int
    min_samples: int
    n_candidates: int
    sigma_mode: str
    sigma_switched: bool
    truncated: tuple[str, ...] = ()
    power: float | None = None
    detectable: tuple[tuple[str, float, float], ...] = ()
    caveats: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable dict."""
        return {
            "n_samples": int(self.n_samples),
            "min_samples": int(self.min_samples),
            "n_candidates": int(self.n_candidates),
            "sigma_mode": self.sigma_mode,
            "sigma_switched": bool(self.sigma_switched),
            "truncated": list(self.truncated),
            "power": fnum(self.power),
            "detectable": {n: [fnum(lo), fnum(hi)] for n, lo, hi in self.detectable},
            "caveats": list(self.caveats),
        }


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
    evidence : Evidence or None
        Sample count, caveats and truncated intervals behind the verdict.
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
    evidence: Evidence | None = field(default=None, repr=False)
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

    def _ranked(self):
        """Per candidate, best first: (candidate, adjusted p, delta AICc, Akaike weight, LOO RMSE
        bootstrap interval)."""
        return zip(self.candidates, self.p_adjusted, self.delta_aicc, self.akaike_weights,
                   self.loo_rmse_ci, strict=True)

    def to_frame(self) -> pd.DataFrame:
        """Candidate ranking, one row per candidate (best first).

        ``ci_at_bound`` names the parameters whose interval ends on a search bound (and
        which end); empty when no interval is truncated.
        """
        rows = []
        for rank, (c, pa, da, w, ci) in enumerate(self._ranked(), start=1):
            rows.append(
                {
                    "rank": rank,
                    "name": c.name,
                    "params": ", ".join(
                        f"{p}={v:.4g} [{lo:.4g}, {hi:.4g}]"
                        for p, v, (lo, hi) in zip(c.params, c.estimate, c.ci, strict=True)
                    ),
                    "ci_at_bound": _bound_ends(c),
                    "aicc": c.aicc,
                    "delta_aicc": da,
                    "akaike_weight": w,
                    "loo_rmse": c.loo_rmse,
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
        for c, pa, da, w, ci in self._ranked():
            d = c.to_dict(arrays=False)
            d.update(
                p_adjusted=fnum(pa),
                delta_aicc=fnum(da),
                akaike_weight=fnum(w),
                loo_rmse_ci=flist(ci),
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
                "akaike_weight": fnum(self.baseline_weight),
                "rmse_ci": flist(self.baseline_rmse_ci),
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
            "evidence": None if self.evidence is None else self.evidence.to_dict(),
            "summary": self.summary,
            "verdict_rule": self.verdict_rule,
        }


def _bound_ends(c: CandidateFit) -> str:
    """E.g. ``"eps (lower)"``: parameters whose interval ends on a search bound."""
    out = []
    for p, (a, b) in zip(c.params, c.ci_at_bound, strict=True):
        ends = [e for e, f in (("lower", a), ("upper", b)) if f]
        if ends:
            out.append(f"{p} ({' and '.join(ends)})")
    return ", ".join(out)
