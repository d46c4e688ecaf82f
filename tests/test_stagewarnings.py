"""Warnings repeated within a stage (per PCE truncation, per Saltelli step) shown once."""

from __future__ import annotations

import logging
import warnings
from dataclasses import replace

import pytest
from foldq import uq
from foldq.studies import uq_fold
from foldq.uq.benchmarks import ISHIGAMI, ishigami


def test_repeated_log_warnings_summarised_once(caplog):
    log = logging.getLogger("foldq.uq.sobol")
    with caplog.at_level(logging.WARNING), uq.summarised_warnings("Saltelli N=64..256"):
        for n in (3, 5, 9):
            log.warning("analyze_sobol: %d failed evaluations, dropping %d of %d blocks",
                        n, n, 10 * n)
        log.warning("another warning")
    msgs = [r.getMessage() for r in caplog.records if r.name == "foldq.uq.sobol"]
    assert msgs == ["analyze_sobol: 3 failed evaluations, dropping 3 of 30 blocks "
                    "(2 more like it during Saltelli N=64..256)", "another warning"]


def test_repeated_python_warnings_summarised_once():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with uq.summarised_warnings("PCE"):
            for e in (0.12, 0.2):
                warnings.warn(f"fit_pce: relative error {e} > 0.1", UserWarning, stacklevel=1)
    assert [str(w.message) for w in caught] == [
        "fit_pce: relative error 0.12 > 0.1 (1 more like it during PCE)"]


def test_error_filters_still_raise():
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        with pytest.raises(DeprecationWarning), uq.summarised_warnings("x"):
            warnings.warn("old", DeprecationWarning, stacklevel=1)


def test_pce_truncations_warn_once_for_the_kept_fit(caplog):
    """Every truncation's fit misses the 10 % bar on 16 Ishigami runs: one warning, not 3."""
    cfg = replace(uq_fold.UQFoldConfig.smoke(), pce_runs=16, pce_truncations=(1.0, 0.75, 0.5))
    common = {"store": None, "executor": "serial", "progress": None, "model_id": "ishigami"}
    with warnings.catch_warnings(record=True) as caught, caplog.at_level(logging.WARNING):
        warnings.simplefilter("always")
        fit = uq_fold.fit_pce_by_loo(ISHIGAMI.problem, cfg, common, ishigami)
    rel = [str(w.message) for w in caught if "relative error" in str(w.message)]
    assert len(rel) == 1 and f"kept truncation q={fit.cross_truncation:g} of 3 tried" in rel[0]
    assert "2 other(s) warned too" in rel[0]
    logged = [r for r in caplog.records if "relative error" in r.getMessage()]
    assert len(logged) == 1
