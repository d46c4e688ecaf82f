"""Statistical power of the discrepancy study: the smallest effect its samples could detect.

Analytic (non-central chi-square) power of the study's likelihood-ratio test for each
mechanism, used by :mod:`foldq.studies.discrepancy` to state the evidence strength beside
its verdict (``Evidence.power`` / ``Evidence.detectable``) and to write
``detectable_effects.csv``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
from foldq.uq import discrepancy as disc

if TYPE_CHECKING:
    from .discrepancy import DiscrepancyResult

__all__ = ["detectable_effects", "detectable_table", "study_noise_sd", "with_power"]


def detectable_effects(res: DiscrepancyResult, power: float = 0.8,
                       noise_sd: float | None = None, n_scan: int = 401) -> pd.DataFrame:
    """Smallest effect of each mechanism the study's samples could detect (analytic).

    For a candidate ``f(theta)`` and noise sd ``sigma`` the known-sigma LR statistic is
    asymptotically non-central chi-square with 1 degree of freedom and non-centrality
    ``lambda(theta) = sum_i ((f_i(theta) - f_i(null)) / sigma)^2``. The first-ranked candidate
    must pass ``alpha / m`` after Holm over ``m`` candidates; the detectable effect is the
    smallest departure from the null on each side with ``P(chi2_1(lambda) > q) >= power``.
    This ignores the LOO condition of the verdict, the chi-bar boundary correction (slightly
    conservative) and the switch to an estimated noise scale (F-tests, much less powerful
    with few samples), so it is a best case.

    Parameters
    ----------
    res : DiscrepancyResult
    power : float
        Target probability of rejecting the null.
    noise_sd : float, optional
        Angle noise sd (deg); default: the study's ``angle_sd`` (or the data's mean
        ``angle_sd``).
    n_scan : int
        Points of the scan over each candidate's range.

    Returns
    -------
    pandas.DataFrame
        One row per candidate: ``param``, ``null``, ``lambda_required``,
        ``rms_signal_required_deg``, ``lower`` / ``upper`` (smallest detectable value below
        / above the null, NaN if none in range), ``bounds``.
    """
    if noise_sd is None:
        noise_sd = study_noise_sd(res.data, res.config.angle_sd)
    if noise_sd is None:
        raise ValueError("noise_sd is needed when the study estimated the noise scale")
    return detectable_table(res.diagnosis, res.candidates, noise_sd, power, n_scan)


def study_noise_sd(df: pd.DataFrame, angle_sd: float | None) -> float | None:
    """The study's angle noise sd (deg): the data's mean ``angle_sd`` column or ``angle_sd``."""
    return float(df["angle_sd"].mean()) if "angle_sd" in df.columns else angle_sd


def detectable_table(diag: disc.DiagnosisResult, cands: Sequence[disc.Candidate], noise_sd: float,
                power: float, n_scan: int = 401) -> pd.DataFrame:
    """Table of :func:`detectable_effects` from a diagnosis and its candidates."""
    from scipy import optimize, stats

    n, m = diag.n_samples, len(cands)
    q = stats.chi2.ppf(1.0 - diag.alpha / m, 1)
    lam = optimize.brentq(lambda x: stats.ncx2.sf(q, 1, x) - power, 1e-6, 1e4)
    rows = []
    for c in cands:
        (lo, hi), null = c.bounds[0], c.null[0]
        f0 = c.predict(np.array([null]))
        found = {}
        for side, grid in (("lower", np.linspace(null, lo, n_scan)),
                           ("upper", np.linspace(null, hi, n_scan))):
            found[side] = float("nan")
            for t in grid[1:]:
                if np.sum(((c.predict(np.array([t])) - f0) / noise_sd) ** 2) >= lam:
                    found[side] = float(t)
                    break
        rows.append({"mechanism": c.name, "param": c.params[0], "null": null,
                     "lambda_required": lam,
                     "rms_signal_required_deg": noise_sd * math.sqrt(lam / n),
                     **found, "bounds": (lo, hi)})
    return pd.DataFrame(rows).set_index("mechanism")


def with_power(diag: disc.DiagnosisResult, cands: Sequence[disc.Candidate],
                noise_sd: float | None, power: float = 0.8) -> disc.DiagnosisResult:
    """``diag`` whose evidence carries the detectable effects at ``power`` (if sd known)."""
    if noise_sd is None or diag.evidence is None:
        return diag
    tab = detectable_table(diag, cands, noise_sd, power)
    det = tuple((str(k), float(r["lower"]), float(r["upper"])) for k, r in tab.iterrows())
    return replace(diag, evidence=replace(diag.evidence, power=power, detectable=det))
