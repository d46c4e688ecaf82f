"""The dependence stage (Shapley effects on the PCE) is kept in the report cache, keyed on the
surrogate and its config: a warm report does not recompute it, a changed surrogate does."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest
from foldq import uq
from foldq.studies import dependence, uq_fold

CFG = dependence.DependenceConfig(n_outer=200, n_inner=3, n_grouped=400, seed=3)


@pytest.fixture(scope="module")
def pce() -> uq.PCEResult:
    prob = uq_fold.problem("printed")
    d = uq.make_design(prob, 64, design="sobol", seed=1)
    x = d.values
    y = 60 - 40 * x[:, 0] + 30 * x[:, 1] + 0.3 * x[:, 2]  # any smooth function of the inputs
    return uq.fit_pce(prob, x, y, max_order=2, seed=1)


def test_second_call_comes_from_the_cache(pce, tmp_path, monkeypatch):
    first = dependence.cached_run(pce, CFG, tmp_path)
    assert (tmp_path / "dependence.pickle").is_file()

    def boom(*a, **k):
        raise AssertionError("dependence.run called on a cache hit")

    monkeypatch.setattr(dependence, "run", boom)
    again = dependence.cached_run(pce, CFG, tmp_path)
    pd.testing.assert_frame_equal(again.to_frame(), first.to_frame())
    pd.testing.assert_frame_equal(again.grouped_frame(), first.grouped_frame())
    # the very numbers of an uncached run
    monkeypatch.undo()
    direct = dependence.run(pce, CFG)
    pd.testing.assert_frame_equal(direct.to_frame(), first.to_frame())


def test_changed_surrogate_or_config_is_recomputed(pce, tmp_path):
    dependence.cached_run(pce, CFG, tmp_path)
    other = dataclasses.replace(pce, coefficients=np.asarray(pce.coefficients) * 1.5)
    assert dependence.surrogate_digest(other) != dependence.surrogate_digest(pce)
    calls = []
    real = dependence.run

    def counting(*a, **k):
        calls.append(1)
        return real(*a, **k)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(dependence, "run", counting)
        dependence.cached_run(other, CFG, tmp_path)
        dependence.cached_run(other, dataclasses.replace(CFG, seed=4), tmp_path)
    assert len(calls) == 2
