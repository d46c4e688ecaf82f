"""The verdict: which candidate extension explains the baseline's systematic error.

:func:`diagnose` tests the baseline residuals for structure, fits every candidate
(:mod:`uq.discrepancy.fit`), ranks them by AICc, applies the stated verdict rule
(:data:`VERDICT_RULE`), scores the gain out of sample (:mod:`uq.discrepancy.gain`) and writes
the verdict as prose, including how strong the evidence is (:class:`Evidence`).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any, Literal

import numpy as np
import pandas as pd

from . import stattests
from .candidate import Candidate, MemoModel
from .common import as_vector
from .fit import CandidateFit, LooMethod, fit_with_model
from .gain import baseline_summary, gain, rmse_intervals
from .result import VERDICT_RULE, DiagnosisResult, Evidence
from .structure import StructureResult, covariate_matrix, residual_structure

__all__ = [
    "VERDICT_RULE",
    "MIN_SAMPLES",
    "DiagnosisResult",
    "Evidence",
    "diagnose",
    "min_samples",
    "summary_text",
]

logger = logging.getLogger(__name__)

SigmaMode = Literal["auto", "known", "estimated"]





MIN_SAMPLES = 3
"""Fewest samples :func:`diagnose` accepts with one-parameter candidates (structure tests
need 3 residuals; a LOO refit of ``k`` parameters needs ``k + 1`` remaining samples)."""

FEW_SAMPLES = 10
"""Below this many samples the verdict's caveats say that the asymptotic LR and profile
intervals are rough."""


def min_samples(candidates: Sequence[Candidate]) -> int:
    """Fewest samples :func:`diagnose` needs for these candidates: ``max(3, max k + 2)``."""
    k = max((c.k for c in candidates), default=1)
    return max(MIN_SAMPLES, k + 2)


@dataclass(frozen=True)
class _Inputs:
    """Validated arrays of one :func:`diagnose` call."""

    y: np.ndarray
    b: np.ndarray
    bsd: np.ndarray
    s: np.ndarray
    sd_given: bool
    extra: np.ndarray | None
    cov: pd.DataFrame
    cands: tuple[Candidate, ...]
    ids: tuple[str, ...] | None


def _check_inputs(
    y: Any,
    sd: Any,
    baseline_pred: Any,
    baseline_pred_sd: Any,
    covariates: Any,
    candidates: Sequence[Candidate],
    extra_pred_sd: Any,
    sample_ids: Sequence[Any] | None,
) -> _Inputs:
    cands = tuple(candidates)
    if not cands:
        raise ValueError("candidates: need at least one candidate")
    cnames = [c.name for c in cands]
    if len(set(cnames)) != len(cnames):
        raise ValueError(f"candidates: names must be unique, got {cnames}")
    yv = as_vector("y", y)
    n = yv.size
    need = min_samples(cands)
    if n < need:
        raise ValueError(
            f"y: {n} sample(s); the diagnosis needs at least {need} "
            f"(residual structure tests and leave-one-out refits)"
        )
    b = as_vector("baseline_pred", baseline_pred, n)
    bsd = as_vector("baseline_pred_sd", baseline_pred_sd, n, positive=True)
    s = np.ones(n) if sd is None else as_vector("sd", sd, n, positive=True)
    extra = None if extra_pred_sd is None else as_vector("extra_pred_sd", extra_pred_sd, n)
    names, _ = covariate_matrix(covariates, n)
    cov_df = (
        pd.DataFrame(index=range(n))
        if covariates is None
        else pd.DataFrame(covariates).reset_index(drop=True)[names]
    )
    ids = None if sample_ids is None else tuple(str(v) for v in sample_ids)
    if ids is not None and len(ids) != n:
        raise ValueError(f"sample_ids has {len(ids)} entries, expected {n}")
    return _Inputs(yv, b, bsd, s, sd is not None, extra, cov_df, cands, ids)


def _memo_models(inp: _Inputs) -> dict[str, MemoModel]:
    """One memoised model per candidate; warn when a null prediction is not the baseline."""
    n = inp.y.size
    models = {c.name: MemoModel(c, n) for c in inp.cands}
    tol = 1e-6 * (1.0 + float(np.max(np.abs(inp.b))))
    for c in inp.cands:
        dev = float(np.max(np.abs(models[c.name](np.array(c.null)) - inp.b)))
        if dev > tol:
            logger.warning(
                "candidate %r: prediction at null differs from baseline_pred by up to %.3g",
                c.name,
                dev,
            )
    return models


def _fit_all(
    inp: _Inputs,
    models: dict[str, MemoModel],
    sigma: str,
    alpha: float,
    ci_level: float,
    loo: LooMethod,
) -> tuple[list[CandidateFit], str, bool]:
    """Fit every candidate; with ``sigma="auto"`` switch to an estimated scale if needed."""

    def fit_all(known: bool) -> list[CandidateFit]:
        return [
            fit_with_model(
                c,
                models[c.name],
                inp.y,
                inp.s,
                sigma_known=known,
                ci_level=ci_level,
                loo=loo,
                extra_sd=inp.extra,
            )
            for c in inp.cands
        ]

    mode = "estimated" if sigma == "estimated" or not inp.sd_given else "known"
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
    return fits, mode, switched


@dataclass(frozen=True)
class _Ranking:
    fits: list[CandidateFit]
    p_adj: np.ndarray
    d_aicc: np.ndarray
    weights: np.ndarray  # baseline first


def _rank(fits: list[CandidateFit], baseline_aicc: float) -> _Ranking:
    """AICc order, Holm-adjusted LR p-values, AICc differences and Akaike weights."""
    order = sorted(range(len(fits)), key=lambda i: (fits[i].aicc, fits[i].name))
    fits = [fits[i] for i in order]
    p_adj = np.asarray(stattests.holm([f.lr_p for f in fits]), dtype=float)
    a = np.array([f.aicc for f in fits])
    all_aicc = np.concatenate([[baseline_aicc], a])
    rel = np.exp(-0.5 * (all_aicc - all_aicc.min()))
    return _Ranking(fits, p_adj, a - a.min(), rel / rel.sum())


def _truncated(fit: CandidateFit) -> tuple[str, ...]:
    return tuple(p for p, (a, b) in zip(fit.params, fit.ci_at_bound, strict=True) if a or b)


def _evidence(
    n: int, n_cands: int, need: int, mode: str, switched: bool, focus: CandidateFit
) -> Evidence:
    truncated = _truncated(focus)
    caveats = []
    if n < FEW_SAMPLES:
        caveats.append(
            f"only {n} samples: the likelihood-ratio p-values and profile intervals are "
            f"asymptotic and rough, and only large effects are detectable"
        )
    if switched:
        caveats.append(
            "the data scatter more than the supplied sd allows: the noise scale was "
            "estimated (F-tests, wider intervals)"
        )
    for p in truncated:
        caveats.append(f"the interval of {focus.name}.{p} is truncated by its search range")
    return Evidence(n, need, n_cands, mode, switched, truncated, caveats=tuple(caveats))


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


def _truncation_text(c: CandidateFit) -> str:
    """Sentences on intervals of ``c`` that end on a search bound ('' if none)."""
    out = []
    for p, (a, b), (lo, hi) in zip(c.params, c.ci_at_bound, c.bounds, strict=True):
        if a or b:
            ends = " and ".join(e for e, f in (("lower", a), ("upper", b)) if f)
            out.append(
                f"The interval of {p} is truncated by the search range [{lo:.3g}, {hi:.3g}] "
                f"({ends} end on the bound): the data allow values beyond it, which were "
                f"not explored."
            )
    return " ".join(out)


def summary_text(d: DiagnosisResult, delta_aicc: float) -> str:
    """The verdict of ``d`` as plain prose (what ``DiagnosisResult.summary`` holds)."""
    base = d.baseline
    top, pa0 = d.candidates[0], d.p_adjusted[0]
    lines = [
        f"{d.n_samples} samples; baseline RMSE {base.rmse:.3g}, bias {base.bias:+.3g}, "
        f"mean |error| {base.mean_abs_pct:.3g} %, "
        f"{100 * base.coverage:.0f} % inside the {100 * base.band_level:.0f} % band.",
        f"Baseline residual structure (Holm, alpha = {d.alpha}): "
        f"{_structure_text(d.structure)}.",
        f"Candidate likelihood: sigma {d.sigma_mode}"
        + (" (switched: overdispersion)" if d.sigma_switched else "")
        + ".",
    ]
    if d.cause is not None and d.gain is not None:
        g = d.gain.metric("loo_rmse")
        lines.append(
            f"Cause: {d.cause} ({_fmt_params(top)}), LR p_adj = {pa0:.2g}, "
            f"LOO RMSE {base.rmse:.3g} -> {top.loo_rmse:.3g} "
            f"(difference {g.difference:+.3g} [{g.difference_ci[0]:+.3g}, "
            f"{g.difference_ci[1]:+.3g}])."
        )
        trunc = _truncation_text(top)
        if trunc:
            lines.append(trunc)
        if d.indistinguishable:
            lines.append(
                f"Indistinguishable (AICc within {delta_aicc:g}): "
                f"{', '.join(d.indistinguishable)}."
            )
    elif d.structure.any_significant:
        lines.append(
            f"A systematic discrepancy was found but no candidate explains it (best: "
            f"{top.name}, p_adj = {pa0:.2g}, LOO RMSE {top.loo_rmse:.3g} vs "
            f"{base.rmse:.3g})."
        )
    else:
        lines.append(
            f"No discrepancy beyond noise was found (best candidate {top.name}: "
            f"p_adj = {pa0:.2g}, LOO RMSE {top.loo_rmse:.3g} vs {base.rmse:.3g})."
        )
    if d.unexplained or d.unexplained_bias:
        what = list(d.unexplained) + (["mean bias"] if d.unexplained_bias else [])
        lines.append(f"Unexplained structure left: {', '.join(what)}.")
    ev = d.evidence
    if ev is not None:
        notes = [c for c in ev.caveats if not c.startswith("the interval of")]
        strength = f"Evidence: {ev.n_samples} samples, {ev.n_candidates} candidates"
        lines.append(strength + (f"; {'; '.join(notes)}." if notes else "."))
    return " ".join(lines)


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

    Raises
    ------
    ValueError
        Fewer samples than :func:`min_samples` (3 for one-parameter candidates), arrays
        of the wrong length or with non-finite entries, non-positive sd, no or duplicated
        candidates, or an invalid option; the message names the argument.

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
    summary says that no discrepancy beyond noise was found. An interval of the cause that
    ends on its search bound is flagged (``CandidateFit.ci_at_bound``, ``Evidence.truncated``)
    and the summary says that it is truncated by the search range.
    """
    if not 0 < alpha < 1:
        raise ValueError(f"alpha must be in (0, 1), got {alpha}")
    if sigma not in ("auto", "known", "estimated"):
        raise ValueError(f"sigma must be 'auto', 'known' or 'estimated', got {sigma!r}")
    if loo not in ("gn", "exact"):
        raise ValueError(f"loo must be 'gn' or 'exact' in diagnose, got {loo!r}")
    if sigma == "known" and sd is None:
        raise ValueError("sigma='known' needs sd")
    inp = _check_inputs(
        y, sd, baseline_pred, baseline_pred_sd, covariates, candidates, extra_pred_sd, sample_ids
    )
    yv, b, bsd, n = inp.y, inp.b, inp.bsd, inp.y.size
    gen = np.random.default_rng(rng)
    structure = residual_structure(yv - b, inp.cov, bsd, alpha=alpha, n_perm=n_perm, rng=gen)
    fits, mode, switched = _fit_all(inp, _memo_models(inp), sigma, alpha, ci_level, loo)
    baseline = baseline_summary(
        yv, b, bsd, inp.s, sigma_known=mode == "known", band_level=band_level
    )
    rk = _rank(fits, baseline.aicc)
    cis = rmse_intervals(
        yv, [f.loo_pred for f in rk.fits] + [b], n_boot=n_boot, level=boot_level, rng=gen
    )
    top = rk.fits[0]
    cause = top.name if (rk.p_adj[0] < alpha and top.loo_rmse < baseline.rmse) else None
    indist: tuple[str, ...] = ()
    cause_structure = None
    if cause is not None:
        indist = tuple(
            f.name for f, d in zip(rk.fits[1:], rk.d_aicc[1:], strict=True) if d <= delta_aicc
        )
        cause_structure = residual_structure(
            yv - top.fitted, inp.cov, top.noise_sd, alpha=alpha, n_perm=n_perm, rng=gen
        )
    left = structure if cause_structure is None else cause_structure
    g = gain(
        yv, b, bsd, top, retained=cause is not None, band_level=band_level,
        level=boot_level, n_boot=n_boot, rng=gen,
    )  # fmt: skip
    result = DiagnosisResult(
        n_samples=n,
        alpha=float(alpha),
        sigma_mode=mode,
        sigma_switched=switched,
        sample_ids=inp.ids,
        y=yv,
        baseline_pred=b,
        baseline_pred_sd=bsd,
        covariates=inp.cov,
        baseline=baseline,
        structure=structure,
        candidates=tuple(rk.fits),
        p_adjusted=tuple(float(v) for v in rk.p_adj),
        delta_aicc=tuple(float(v) for v in rk.d_aicc),
        akaike_weights=tuple(float(v) for v in rk.weights[1:]),
        baseline_weight=float(rk.weights[0]),
        loo_rmse_ci=tuple(cis[:-1]),
        baseline_rmse_ci=cis[-1],
        cause=cause,
        indistinguishable=indist,
        unexplained=tuple(left.significant_covariates),
        unexplained_bias=bool(left.bias_significant),
        cause_structure=cause_structure,
        gain=g,
        evidence=_evidence(n, len(rk.fits), min_samples(inp.cands), mode, switched, top),
    )
    summary = summary_text(result, delta_aicc)
    logger.info("%s", summary)
    return replace(result, summary=summary)
