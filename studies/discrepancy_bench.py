"""Synthetic campaigns with a known cause, the verdict's power, and the study benchmark.

:func:`synthetic_campaign` and :func:`synthetic_truth` generate FE data with one mechanism
switched on (tests and :func:`bench`); :func:`simulated_power` runs the verdict on the
surrogates of a finished study. Re-exported by :mod:`studies.discrepancy`.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from foldq import uq
from foldq.uq import discrepancy as disc

from . import io
from .discrepancy import (
    DiscrepancyConfig,
    DiscrepancyResult,
    run,
    sample_keywords,
)
from .io import jsonable
from .mechanism_fe import fe_angle
from .provenance import model_store_id, provenance
from .runtime import open_store

__all__ = ["bench", "simulated_power", "synthetic_campaign", "synthetic_truth"]


def simulated_power(res: DiscrepancyResult, mechanism: str, values: Sequence[float],
                    n_rep: int = 100, noise_sd: float | None = None,
                    rng: Any = None) -> pd.DataFrame:
    """Monte Carlo power of the verdict on the study's own samples (surrogates, no FE).

    Data are ``spline_mechanism(value) + N(0, noise_sd^2)`` at the study's samples; each
    replicate runs the full :func:`uq.discrepancy.diagnose` verdict with the study's
    candidates and baseline.

    Parameters
    ----------
    res : DiscrepancyResult
    mechanism : str
        The hidden cause (a scored candidate).
    values : sequence of float
        Its sizes to try.
    n_rep : int
        Replicates per size.
    noise_sd : float, optional
        Default: the study's ``angle_sd``.
    rng : int or numpy.random.Generator, optional

    Returns
    -------
    pandas.DataFrame
        Per value: ``named`` (cause is the mechanism or indistinguishable from it),
        ``any_cause``, ``covered`` (its 95 % interval covers the value) rates and ``n_rep``.
    """
    gen = np.random.default_rng(rng)
    diag = res.diagnosis
    noise_sd = res.config.angle_sd if noise_sd is None else noise_sd
    if noise_sd is None:
        raise ValueError("noise_sd is needed when the study estimated the noise scale")
    cand = res.candidate(mechanism)
    rows = []
    for v in values:
        mu = cand.predict(np.array([float(v)]))
        named = anyc = cov = 0
        for _ in range(n_rep):
            y = mu + gen.normal(0.0, noise_sd, mu.size)
            d = disc.diagnose(y, np.full(mu.size, noise_sd), diag.baseline_pred,
                              diag.baseline_pred_sd, diag.covariates, res.candidates,
                              rng=gen, n_perm=199, n_boot=99)
            anyc += d.cause is not None
            named += d.cause is not None and mechanism in (d.cause, *d.indistinguishable)
            lo, hi = d.fit(mechanism).ci[0]
            cov += lo <= v <= hi
        rows.append({"mechanism": mechanism, "value": float(v), "named": named / n_rep,
                     "any_cause": anyc / n_rep, "covered": cov / n_rep, "n_rep": n_rep})
    return pd.DataFrame(rows)


# ----------------------------------------------------------------- synthetic data
def synthetic_campaign(n: int = 24, rng: Any = None) -> pd.DataFrame:
    """Thicknesses spread like a printing campaign (mm): gel 0.55-0.95, PDMS correlated.

    Parameters
    ----------
    n : int
        Number of samples.
    rng : int or numpy.random.Generator, optional

    Returns
    -------
    pandas.DataFrame
        ``sample``, ``h_gel``, ``h_pdms`` (mm, rounded to 1 um).
    """
    rng = np.random.default_rng(rng)
    h_gel = rng.uniform(0.55, 0.95, n)
    h_pdms = np.clip(0.37 + 0.3 * (h_gel - 0.55) + rng.normal(0, 0.02, n), 0.34, 0.52)
    return pd.DataFrame({"sample": [f"s{i + 1:02d}" for i in range(n)],
                         "h_gel": np.round(h_gel, 3), "h_pdms": np.round(h_pdms, 3)})


def synthetic_truth(campaign: pd.DataFrame, mechanism: str | None, value: float = 0.0,
                    fixed: dict | None = None, *, executor: Any = "serial",
                    store: Any = None) -> np.ndarray:
    """Noise-free FE fold angles (deg) of a campaign with one mechanism switched on.

    Parameters
    ----------
    campaign : pandas.DataFrame
        ``h_gel``, ``h_pdms`` (mm) per sample, e.g. from :func:`synthetic_campaign`.
    mechanism : str or None
        Mechanism switched on (None: the baseline model).
    value : float
        Its parameter.
    fixed : dict, optional
        Model keywords applied to every sample.
    executor, store
        Passed to :func:`uq.evaluate` (one :func:`fe_angle` solve per sample).

    Returns
    -------
    numpy.ndarray, shape (n,)
        NaN where the solve failed.
    """
    tasks = [{"mechanism": mechanism, "value": float(value), **s}
             for s in sample_keywords(campaign, fixed or {})]
    ev = uq.evaluate(fe_angle, tasks, executor=executor, store=open_store(store), progress=False,
                     model_id=model_store_id("fe-angle"))
    return np.asarray(ev.outputs, dtype=float)


# ---------------------------------------------------------------------------- bench
def _cpu_seconds() -> float:
    """CPU time (user + system, s) of this process and its finished children."""
    import resource

    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def bench(n: int = 24, mechanism: str = "gel_modulus_scale", value: float = 1.3,
          noise_sd: float = 1.5, grid_points: int = 7, seed: int = 5,
          out: str | PathLike[str] | None = None,
          executor: Any = None) -> dict[str, Any]:
    """Time a full study on a synthetic campaign with one cause, from an empty store.

    Builds every FE surrogate, fits all six candidates and checks the spline against the FE
    truth at the true value for every sample.

    Parameters
    ----------
    n : int
        Samples of the campaign.
    mechanism, value : str, float
        The hidden cause and its size.
    noise_sd : float
        Angle noise (deg).
    grid_points : int
        FE grid per sample and mechanism.
    seed : int
        Seed of campaign, noise and study.
    out : path or None
        JSON file written (None: not written).
    executor
        Passed to :func:`uq.evaluate`.

    Returns
    -------
    dict
        Seconds (baseline FE, grids, fits, total, truth), FE solves, spline errors (deg),
        the verdict and the fitted parameter with its interval.
    """

    rng = np.random.default_rng(seed)
    camp = synthetic_campaign(n, rng)
    load0 = os.getloadavg()[0]
    cpu0 = _cpu_seconds()
    t0 = time.perf_counter()
    truth = synthetic_truth(camp, mechanism, value, executor=executor)
    t_truth = time.perf_counter() - t0
    df = camp.assign(angle_deg=truth + rng.normal(0.0, noise_sd, n))
    res = run(DiscrepancyConfig(data=df, grid_points=grid_points, angle_sd=noise_sd,
                                seed=seed, executor=executor))
    spl = res.candidate(mechanism).predict(np.array([value]))
    err = spl - truth
    diag = res.diagnosis
    fit = diag.fit(mechanism)
    report = {
        "n_samples": n, "mechanism": mechanism, "value": value, "noise_sd_deg": noise_sd,
        "grid_points": grid_points, "cpus": os.cpu_count(),
        "load_average_1min": {"start": load0, "end": os.getloadavg()[0]},
        "seconds": {**jsonable(res.seconds), "truth_fe": t_truth},
        "cpu_seconds": _cpu_seconds() - cpu0,
        "fe_solves": res.fe_solves,
        "fe_solves_truth": n,
        "spline_vs_fe_at_truth_deg": {"max_abs": float(np.nanmax(np.abs(err))),
                                      "rms": float(np.sqrt(np.nanmean(err**2)))},
        "surrogate_check": jsonable(res.surrogate_check),
        "grid_failures": res.grid_failures,
        "dropped": res.dropped,
        "cause": diag.cause,
        "indistinguishable": list(diag.indistinguishable),
        "estimate": float(fit.estimate[0]),
        "ci": [float(v) for v in fit.ci[0]],
        "ci_covers_truth": bool(fit.ci[0][0] <= value <= fit.ci[0][1]),
    }
    report["provenance"] = provenance({"bench": "discrepancy", "n": n, "mechanism": mechanism,
                                       "value": value, "grid_points": grid_points}, seed=seed)
    if out is not None:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        io.write_json(out, report)
    return report
