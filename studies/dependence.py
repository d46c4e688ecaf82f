"""Fold-angle sensitivity with and without the correlation of the printed thicknesses.

The same printer over- or under-extrudes both layers, so the five printed samples' gel and
PDMS thicknesses are strongly correlated (Pearson r = 0.97 over the paper's five prints).
Sobol' indices assume independent inputs; under dependence this study reports

* **Shapley effects** (Owen 2014; Song, Nelson & Staum 2016): each input's fair share of
  the output variance, summing to 1 with or without dependence;
* **grouped Sobol' indices** with the two thicknesses as one ``printing`` group, which keep
  their variance-decomposition meaning because the copula couples nothing across groups.

Both are computed on the study's PCE surrogate (fitted on the independent law; the
correlated law has the same marginals, so it asks the surrogate nothing outside its
training range) by Monte Carlo, once for independent inputs and once under a Gaussian
copula fitted to the five prints.
"""

from __future__ import annotations

import hashlib
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from foldq import uq

from . import data

log = logging.getLogger(__name__)

__all__ = ["DependenceConfig", "DependenceResult", "run", "cached_run", "surrogate_digest",
           "write_frame"]

#: The dependent inputs (mm): the printed thicknesses of the paper's five samples.
THICKNESSES = {"h_gel": tuple(s[0] for s in data.SAMPLES),
               "h_pdms": tuple(s[1] for s in data.SAMPLES)}


@dataclass(frozen=True)
class DependenceConfig:
    """Monte Carlo sizes and seed of the dependence study.

    Attributes
    ----------
    n_outer, n_inner : int
        Outer and inner sample sizes of :func:`uq.shapley_effects` (model calls grow as
        ``n_outer x n_inner x 2^d``; the surrogate makes them cheap).
    n_grouped : int
        Outer sample size of :func:`uq.grouped_sobol`.
    seed : int
    """

    n_outer: int = 2000
    n_inner: int = 3
    n_grouped: int = 4000
    seed: int = 11

    def __post_init__(self) -> None:
        for name in ("n_outer", "n_inner", "n_grouped"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not 2 <= v <= 100_000:
                raise ValueError(f"{name} must be an integer in [2, 100000], got {v!r}")


@dataclass(frozen=True)
class DependenceResult:
    """Shapley effects (independent / correlated) and grouped indices of the printing group.

    Attributes
    ----------
    correlation : float
        Fitted correlation of the gel and PDMS thicknesses (normal scores).
    independent, correlated : uq.ShapleyResult
    grouped : uq.GroupedSobolResult
        Under the correlated law, the thicknesses as the group ``printing``.
    """

    correlation: float
    independent: object
    correlated: object
    grouped: object

    def to_frame(self) -> pd.DataFrame:
        """One row per input: Shapley effect and its standard error, both laws."""
        ind, cor = self.independent, self.correlated
        return pd.DataFrame(
            {"shapley_independent": ind.shapley, "shapley_independent_se": ind.shapley_se,
             "shapley_correlated": cor.shapley, "shapley_correlated_se": cor.shapley_se},
            index=pd.Index(list(ind.names), name="name"),
        )

    def grouped_frame(self) -> pd.DataFrame:
        """One row per group (``printing`` plus every other input): S1, ST and their se."""
        g = self.grouped
        return pd.DataFrame(
            {"members": [" + ".join(m) for m in g.members], "S1": g.first,
             "S1_se": g.first_se, "ST": g.total, "ST_se": g.total_se},
            index=pd.Index(list(g.groups), name="group"),
        )


def run(pce: uq.PCEResult, config: DependenceConfig | None = None) -> DependenceResult:
    """Shapley effects of ``pce`` with and without the printed-thickness correlation.

    Parameters
    ----------
    pce : uq.PCEResult
        The study's surrogate; its problem must have independent inputs including
        ``h_gel`` and ``h_pdms``.
    config : DependenceConfig, optional

    Returns
    -------
    DependenceResult
    """
    cfg = config or DependenceConfig()
    prob = pce.problem
    missing = [n for n in THICKNESSES if n not in prob.names]
    if missing:
        raise ValueError(f"pce: the surrogate's inputs {list(prob.names)} lack {missing}")
    copula = uq.GaussianCopula.fit(THICKNESSES)
    dep = prob.with_copula(copula)
    ind = uq.shapley_effects(pce.predict, prob, n_outer=cfg.n_outer, n_inner=cfg.n_inner,
                             seed=cfg.seed)
    cor = uq.shapley_effects(pce.predict, dep, n_outer=cfg.n_outer, n_inner=cfg.n_inner,
                             seed=cfg.seed)
    grouped = uq.grouped_sobol(pce.predict, dep, {"printing": tuple(THICKNESSES)},
                               n_outer=cfg.n_grouped, seed=cfg.seed + 1)
    r = float(np.asarray(copula.corr)[0, 1])
    return DependenceResult(correlation=r, independent=ind, correlated=cor, grouped=grouped)


def surrogate_digest(pce: uq.PCEResult) -> str:
    """SHA-256 of what :func:`run` reads of ``pce``: problem, multi-indices, coefficients."""
    h = hashlib.sha256(repr(pce.problem).encode())
    for a in (pce.multi_indices, pce.coefficients):
        a = np.ascontiguousarray(a)
        h.update(f"{a.dtype}{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def cached_run(pce: uq.PCEResult, config: DependenceConfig | None = None,
               cache_dir: Path | None = None, progress=None) -> DependenceResult:
    """:func:`run`, kept in the report cache ``cache_dir`` (None: no cache).

    The key (:func:`studies.report.cache.key`, section ``"dependence"``) covers the
    surrogate (:func:`surrogate_digest`), ``config``, the sources of this module and of
    ``uq/`` and the numerical packages: a hit returns the very numbers :func:`run` gave.
    ``progress`` (a :class:`studies.progress.StudyProgress`) gets a line on a hit.
    """
    cfg = config or DependenceConfig()
    if cache_dir is None:
        return run(pce, cfg)
    from .report import cache

    k = cache.key("dependence", (cfg, surrogate_digest(pce)))
    hit = cache.load(cache_dir, "dependence", k)
    if hit is not None:
        log.info("dependence: reused from the report cache")
        if progress is not None:
            progress.note("Shapley effects: reused from the report cache (same surrogate)")
        return hit
    res = run(pce, cfg)
    cache.save(cache_dir, "dependence", k, res)
    return res


def write_frame(res: DependenceResult) -> pd.DataFrame:
    """The table written as ``dependence.csv``: per input Shapley effects, then the group."""
    per_input = res.to_frame().reset_index()
    g = res.grouped_frame().loc[["printing"]].reset_index()
    g = g.rename(columns={"group": "name", "S1": "grouped_S1_correlated",
                          "ST": "grouped_ST_correlated", "S1_se": "grouped_S1_se",
                          "ST_se": "grouped_ST_se"}).drop(columns="members")
    out = pd.concat([per_input, g], ignore_index=True)
    out["thickness_correlation"] = res.correlation
    return out
