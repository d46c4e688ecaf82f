"""Generic model-discrepancy engine: residual structure, candidate extensions, honest gain.

Given ``n`` measured outputs ``y``, a baseline model prediction with its predictive standard
deviation, numeric covariates, and a list of candidate model extensions (each a callable
``params -> predictions``), this package answers three questions:

1. *Where is the baseline systematically wrong?* :func:`residual_structure`
   (:mod:`.structure`) tests the standardised residuals for a mean bias (sign-flip
   randomisation test) and for a monotone trend against every covariate (Spearman
   permutation test), with a Holm correction over all tests.
2. *Which extension do the data support?* :func:`fit_candidate` (:mod:`.fit`) fits one
   extension (:class:`Candidate`, :mod:`.candidate`) by weighted least squares, with
   profile-likelihood intervals, a likelihood-ratio test against the nested baseline and
   leave-one-out (LOO) predictions; :func:`diagnose` (:mod:`.diagnose`) scores all
   candidates and applies a stated verdict rule.
3. *What is the gain?* LOO RMSE, mean absolute percentage error and coverage of the
   predictive bands of the baseline and of the extended model, with paired bootstrap
   intervals (:mod:`.gain`).

Figures are in :mod:`.plots` (imported on demand; it needs matplotlib). The package never
imports a physical model: the mechanisms arrive as :class:`Candidate` objects, and reading
and validating measurement files is the caller's job. Residuals are
``observed - predicted`` throughout; percentage errors are
``100 (predicted - observed) / observed``.
"""

from .candidate import Candidate, MemoModel
from .diagnose import (
    MIN_SAMPLES,
    VERDICT_RULE,
    DiagnosisResult,
    Evidence,
    diagnose,
    min_samples,
)
from .fit import CandidateFit, fit_candidate
from .gain import GAIN_METRICS, BaselineSummary, GainMetric, GainResult
from .structure import (
    BIAS_TEST,
    StructureResult,
    StructureTest,
    covariate_frame,
    residual_structure,
)

__all__ = [
    "BIAS_TEST",
    "GAIN_METRICS",
    "MIN_SAMPLES",
    "VERDICT_RULE",
    "Candidate",
    "MemoModel",
    "StructureTest",
    "StructureResult",
    "CandidateFit",
    "BaselineSummary",
    "GainMetric",
    "GainResult",
    "DiagnosisResult",
    "Evidence",
    "covariate_frame",
    "residual_structure",
    "fit_candidate",
    "diagnose",
    "min_samples",
]
