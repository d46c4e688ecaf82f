"""Model discrepancy of the fold model against measured fold angles.

Wires the generic engine :mod:`uq.discrepancy` to the physical mechanisms of
:mod:`model.mechanisms`:

1. *Baseline*: the fold angle of every sample at its measured thicknesses, with a predictive
   sd from the material uncertainty (E_gel 22 +/- 11 kPa, E_pdms 2000 +/- 188 kPa, nu_gel
   0.28 +/- 0.015, swelling strain +/- 0.02) propagated by central differences at +/- 1 sd
   (delta method), plus the measurement noise.
2. *Candidates* (:mod:`studies.mechanism_fe`): for each mechanism and sample the FE model
   is solved on a grid of the mechanism parameter spanning its physical bounds, sweeping
   outward from the null value with warm starts (one solver, previous solution as initial
   guess; a failed solve is retried once from rest and otherwise recorded as NaN); a cubic
   spline through the converged grid points is the per-sample surrogate that the fits call.
   Each candidate is fitted on the range of its parameter where every sample has converged
   grid points on both sides (``bounds`` in :attr:`DiscrepancyResult.mechanisms`); a
   candidate with fewer than :data:`MIN_GRID_POINTS` converged points in that range for some
   sample, or whose range excludes the null, is dropped with the reason recorded. The
   surrogate error is checked against fresh FE solves at the fitted value of the best
   candidate.
3. :func:`uq.discrepancy.diagnose` does structure tests, fits, LOO, AICc, LR tests, the
   verdict and the gain.

Covariates tested: every numeric column of the input except the angles, plus
``h_ratio = h_gel / h_pdms``, ``h_sum = h_gel + h_pdms`` and ``predicted_deg``.

Every FE solve goes through :func:`uq.evaluate`, so with a run store (``config.store``) a
rerun, or another data set on the same sample geometries, repeats no solve.

The FE functions (baseline sensitivities, mechanism grids, spline candidates) are in
:mod:`studies.mechanism_fe`, the measurement schema and reader in :mod:`studies.measured`,
and synthetic campaigns with a known cause, the simulated power and the benchmark in
:mod:`studies.discrepancy_bench` (all re-exported here). Every input is validated before the
first FE solve (:func:`check_samples`, :mod:`studies.budget`).
"""

from __future__ import annotations

import json
import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from foldq import model, uq
from foldq.model.mechanisms import MECHANISMS
from foldq.uq import discrepancy as disc

from . import io, measured
from .discrepancy_power import detectable_effects, study_noise_sd, with_power
from .io import jsonable
from .measured import read_measurements
from .mechanism_fe import (
    MATERIAL_SD,
    MIN_GRID_POINTS,
    MechanismGrid,
    baseline_sensitivity,
    build_candidate,
    fe_angle,
    grid_values,
    mechanism_grid,
)
from .provenance import model_store_id, provenance
from .runtime import open_store

log = logging.getLogger(__name__)

__all__ = [
    "DiscrepancyConfig",
    "DiscrepancyResult",
    "MechanismGrid",
    "run",
    "write",
    "read_measurements",
    "mechanism_grid",
    "baseline_sensitivity",
    "fe_angle",
    "grid_values",
    "build_candidate",
    "check_samples",
    "detectable_effects",
    "MATERIAL_SD",
    "MIN_GRID_POINTS",
]

_MOVED = ("bench", "simulated_power", "synthetic_campaign", "synthetic_truth")


def __getattr__(name: str) -> Any:
    """Synthetic campaigns, power simulation and the benchmark live in
    :mod:`studies.discrepancy_bench` (imported on first use)."""
    if name in _MOVED:
        from . import discrepancy_bench

        return getattr(discrepancy_bench, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

PAPER_DATA = Path(__file__).resolve().parent / "data" / "paper_samples.csv"

#: Keywords of a sample passed to the model (besides thicknesses) when present as columns.
SAMPLE_KEYS = measured.SAMPLE_KEYS
#: Fewest samples a study accepts (the engine's minimum for one-parameter candidates).
MIN_SAMPLES = disc.MIN_SAMPLES


# ------------------------------------------------------------------------------ study
@dataclass(frozen=True)
class DiscrepancyConfig:
    """Settings of a discrepancy study.

    Attributes
    ----------
    data : path or pandas.DataFrame
        Measured samples (see :func:`studies.measured.read_measurements`): ``sample``,
        ``h_gel``, ``h_pdms`` (mm), ``angle_deg``, optional ``angle_sd`` and covariates.
    mechanisms : tuple of str
        Candidate mechanisms (names in :data:`model.mechanisms.MECHANISMS`).
    grid_points : int
        FE solves per sample and mechanism for the surrogate (>= 4).
    angle_sd : float or None
        Measurement sd (deg) when the data have no ``angle_sd`` column; None estimates it.
    seed : int
        Seed of the permutation tests and bootstraps.
    n_perm, n_boot : int
        Permutations of the structure tests; bootstrap resamples of the gain intervals.
    n_check : int
        Samples at which the best candidate's spline is checked against a fresh FE solve
        (0: no check).
    executor : None, "serial" or executor-like
        Passed to :func:`uq.evaluate` (None: local process pool).
    store : uq.RunStore, path or None
        Run store of the FE solves (a path opens a :class:`uq.SQLiteStore`).
    out : path or None
        Directory written by :func:`write` (None: nothing written).
    progress : bool
        Progress bars of the FE evaluations.
    model_fixed : dict
        Model keywords applied to every sample (e.g. ``{"refine": 2}``).
    allow_large : bool
        Run a study estimated past :data:`studies.budget.MAX_HOURS` (``foldq --yes``).
    """

    data: Any = PAPER_DATA
    mechanisms: tuple[str, ...] = tuple(MECHANISMS)
    grid_points: int = 9
    angle_sd: float | None = 1.5
    seed: int = 12
    n_perm: int = 4999
    n_boot: int = 1000
    n_check: int = 3
    executor: Any = None
    store: Any = None
    out: str | PathLike[str] | None = None
    progress: bool = False
    model_fixed: dict = field(default_factory=dict)
    allow_large: bool = False

    def __post_init__(self) -> None:
        unknown = [m for m in self.mechanisms if m not in MECHANISMS]
        if unknown:
            raise ValueError(f"mechanisms: unknown {unknown}; allowed {sorted(MECHANISMS)}")
        if not self.mechanisms:
            raise ValueError("mechanisms must not be empty")
        if int(self.grid_points) < MIN_GRID_POINTS:
            raise ValueError(f"grid_points must be >= {MIN_GRID_POINTS}, got {self.grid_points}")
        if self.angle_sd is not None and not float(self.angle_sd) > 0:
            raise ValueError(f"angle_sd must be > 0 or None, got {self.angle_sd}")
        if int(self.n_check) < 0:
            raise ValueError(f"n_check must be >= 0, got {self.n_check}")
        object.__setattr__(self, "mechanisms", tuple(self.mechanisms))

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable settings (data and store by name)."""
        data = "DataFrame" if isinstance(self.data, pd.DataFrame) else str(self.data)
        store = self.store
        if store is not None and not isinstance(store, str | PathLike):
            store = f"{type(store).__name__}({getattr(store, 'path', '')})"
        return {
            "data": data, "mechanisms": list(self.mechanisms),
            "grid_points": int(self.grid_points), "angle_sd": self.angle_sd,
            "seed": int(self.seed), "n_perm": int(self.n_perm), "n_boot": int(self.n_boot),
            "n_check": int(self.n_check),
            "executor": self.executor if self.executor is None or isinstance(
                self.executor, str) else type(self.executor).__name__,
            "store": None if store is None else str(store),
            "model_fixed": {k: v for k, v in self.model_fixed.items()},
        }


@dataclass(frozen=True, eq=False)
class DiscrepancyResult:
    """Outcome of :func:`run`.

    Attributes
    ----------
    config : DiscrepancyConfig
    data : pandas.DataFrame
        The validated measurements.
    diagnosis : uq.discrepancy.DiagnosisResult
    grids : dict of str to MechanismGrid
        FE grid, fitting range and drop reason of every requested mechanism.
    candidates : tuple of uq.discrepancy.Candidate
        The scored candidates (spline surrogates).
    surrogate_check : dict
        FE minus spline (deg) at the best candidate's estimate for a few samples.
    seconds : dict
        Wall time (s) of the baseline FE, the surrogate grids, the fits, the check, in total.
    fe_solves : dict
        FE solves of the study (baseline, grids, check), how many this call computed (the rest
        from the store: ``timing_kind`` cold / warm / partial) and ``seconds_as_computed``.
    """

    config: DiscrepancyConfig
    data: pd.DataFrame
    diagnosis: disc.DiagnosisResult
    grids: dict[str, MechanismGrid]
    candidates: tuple[disc.Candidate, ...] = field(repr=False)
    surrogate_check: dict = field(default_factory=dict)
    seconds: dict = field(default_factory=dict)
    fe_solves: dict = field(default_factory=dict)

    @property
    def sample_ids(self) -> list[str]:
        """Sample ids in data order."""
        return [str(s) for s in self.data["sample"]]

    @property
    def dropped(self) -> dict[str, str]:
        """Mechanism -> reason, for candidates not scored."""
        return {k: g.dropped for k, g in self.grids.items() if g.dropped is not None}

    @property
    def grid_failures(self) -> int:
        """Failed FE solves over all grids."""
        return sum(g.n_failed for g in self.grids.values())

    def candidate(self, name: str) -> disc.Candidate:
        """The scored candidate ``name`` (its ``predict`` is the spline surrogate)."""
        for c in self.candidates:
            if c.name == name:
                return c
        raise KeyError(name)

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable dict: what ``foldq diagnose --json`` prints.

        The keys of :meth:`uq.discrepancy.DiagnosisResult.to_dict` (``n_samples``,
        ``baseline``, ``structure``, ``candidates`` ranked by AICc with ``name``, ``params``,
        ``ci``, ``loo_rmse``, ``aicc``, ``p_value``, ..., ``cause``,
        ``indistinguishable``, ``unexplained``, ``gain``, ``summary``) plus ``mechanisms``
        (grid, fitting range, failed solves, drop reason per mechanism), ``dropped``,
        ``grid_failures``, ``surrogate_check``, ``fe_solves``, ``seconds`` and ``config``.
        NaN and inf are written as null.
        """
        d = self.diagnosis.to_dict()
        ids = self.sample_ids
        d["mechanisms"] = {k: g.to_dict(ids) for k, g in self.grids.items()}
        d["dropped"] = self.dropped
        d["grid_failures"] = self.grid_failures
        d["surrogate_check"] = jsonable(self.surrogate_check)
        d["fe_solves"] = jsonable(self.fe_solves)
        d["seconds"] = jsonable(self.seconds)
        d["config"] = self.config.to_dict()
        return d

    def to_frame(self) -> pd.DataFrame:
        """Candidate ranking, one row per candidate (see ``DiagnosisResult.to_frame``)."""
        return self.diagnosis.to_frame()


def sample_keywords(df: pd.DataFrame, fixed: dict) -> list[dict]:
    """Model keywords of each sample: ``fixed`` plus the :data:`SAMPLE_KEYS` columns."""
    return [
        {**fixed, **{k: float(row[k]) for k in SAMPLE_KEYS if k in df.columns}}
        for _, row in df.iterrows()
    ]


def check_samples(df: pd.DataFrame, fixed: dict | None = None,
                  what: str = "data") -> list[dict]:
    """Model keywords of every sample, validated before any solve.

    Parameters
    ----------
    df : pandas.DataFrame
        Output of :func:`studies.measured.read_measurements`.
    fixed : dict, optional
        Model keywords applied to every sample.
    what : str
        Name of the data in messages.

    Returns
    -------
    list of dict
        One keyword dict per sample (thicknesses in mm, ...).

    Raises
    ------
    ValueError
        Fewer than :data:`MIN_SAMPLES` samples, or a sample whose thickness (or another
        model keyword) is outside the model's range; the message names the row, the sample,
        the field and the allowed range.
    """
    samples = sample_keywords(df, fixed or {})
    for i, s in enumerate(samples):
        try:
            model.check_params(s)
        except ValueError as exc:
            raise ValueError(f"{what}: data row {i + 1}, sample {df['sample'].iloc[i]!r}: "
                             f"{' '.join(str(exc).split())}") from None
    if len(df) < MIN_SAMPLES:
        raise ValueError(
            f"{what}: {len(df)} sample(s); the diagnosis needs at least {MIN_SAMPLES} "
            f"(residual structure tests and leave-one-out refits)"
        )
    return samples


def _check_budget(cfg: DiscrepancyConfig, rows: int, what: str) -> None:
    """Refuse past the hard caps or the cost threshold of :mod:`studies.budget`."""
    from . import budget

    ex = cfg.executor if cfg.executor is None or isinstance(cfg.executor, str) else "serial"
    est = budget.check("discrepancy", cfg, ex, rows, cfg.allow_large, what)
    log.info("%s: %s", what, est.text())


def _baseline(df: pd.DataFrame, cfg: DiscrepancyConfig, samples: list[dict],
              common: dict) -> tuple[np.ndarray, ...]:
    """Baseline angles, material sd, predictive sd, noise sd (or None), solves computed and
    their FE seconds as first computed (from the store for stored rows)."""
    ids = [str(s) for s in df["sample"]]
    n = len(samples)
    ev = uq.evaluate(baseline_sensitivity, samples, model_id=model_store_id() + ":baseline",
                     **common)
    if ev.n_failed:
        bad = np.flatnonzero(ev.failed)
        i = int(bad[0])
        why = " ".join(str(ev.error_messages[i]).split())
        geo = ", ".join(f"{k} = {v:g} mm" for k, v in samples[i].items() if k in SAMPLE_KEYS)
        more = f"; {bad.size - 1} more sample(s) failed: {[ids[j] for j in bad[1:]]}" \
            if bad.size > 1 else ""
        raise RuntimeError(f"baseline FE solve failed for sample {ids[i]!r} (data row {i + 1}: "
                           f"{geo}): {why}{more}")
    sens = np.asarray(ev.outputs, dtype=float).reshape(n, -1)
    half = 0.5 * (sens[:, 1::2] - sens[:, 2::2])  # d angle per 1 sd, per input
    mat_sd = np.sqrt(np.nansum(half**2, axis=1))
    if "angle_sd" in df.columns:
        noise = df["angle_sd"].to_numpy(float)
    else:
        noise = None if cfg.angle_sd is None else np.full(n, float(cfg.angle_sd))
    noise_for_band = noise if noise is not None else np.full(n, 1.5)
    pred_sd = np.sqrt(mat_sd**2 + noise_for_band**2)
    return sens[:, 0], mat_sd, pred_sd, noise, (ev.n_computed, ev.seconds)


def _candidates(cfg: DiscrepancyConfig, samples: list[dict], ids: list[str], common: dict,
                ) -> tuple[dict[str, MechanismGrid], list[disc.Candidate], int]:
    """FE grids of every mechanism, their spline candidates, the grids computed and their FE
    seconds as first computed."""
    n = len(samples)
    tasks = [{"name": name, "values": grid_values(name, cfg.grid_points), **s}
             for name in cfg.mechanisms for s in samples]
    evg = uq.evaluate(mechanism_grid, tasks, model_id=model_store_id() + ":mechanism-grid",
                      **common)
    grids: dict[str, MechanismGrid] = {}
    cands: list[disc.Candidate] = []
    for j, name in enumerate(cfg.mechanisms):
        vals = np.asarray(grid_values(name, cfg.grid_points))
        rows = np.vstack([
            np.full(vals.size, np.nan) if evg.failed[j * n + i]
            else np.asarray(evg.outputs[j * n + i], dtype=float)
            for i in range(n)
        ])
        for i in range(n):
            if evg.failed[j * n + i]:
                log.error("grid %s sample %s failed: %s", name, ids[i],
                          evg.error_messages[j * n + i])
        cand, grid = build_candidate(name, vals, rows, ids)
        grids[name] = grid
        if cand is not None:
            cands.append(cand)
    if not cands:
        raise RuntimeError(f"no candidate left: {({k: g.dropped for k, g in grids.items()})}")
    return grids, cands, (evg.n_computed, evg.seconds)


def run(config: DiscrepancyConfig | None = None) -> DiscrepancyResult:
    """Diagnose the fold model against ``config.data``; write ``config.out`` if set.

    Every input check (the data file, the sample count, the model's thickness ranges, the
    caps and cost threshold of :mod:`studies.budget`) runs before the first FE solve.

    Parameters
    ----------
    config : DiscrepancyConfig, optional
        Default: the paper's five samples, all six mechanisms.

    Returns
    -------
    DiscrepancyResult

    Raises
    ------
    ValueError
        Invalid data (:func:`studies.measured.read_measurements`, :func:`check_samples`) or
        a study past the budget without ``allow_large`` (``studies.budget.BudgetError``).
    RuntimeError
        The baseline solve failed for a sample (one line: which sample and why), or every
        candidate was dropped.
    """
    cfg = config or DiscrepancyConfig()
    t0 = time.perf_counter()
    what = "data" if isinstance(cfg.data, pd.DataFrame) else str(cfg.data)
    df = measured.read_measurements(cfg.data)
    samples = check_samples(df, cfg.model_fixed, what)
    _check_budget(cfg, len(df), what)
    ids = [str(s) for s in df["sample"]]
    n = len(samples)
    common = {"executor": cfg.executor, "store": open_store(cfg.store), "progress": cfg.progress}
    pred, mat_sd, pred_sd, noise, (n_base, s_base) = _baseline(df, cfg, samples, common)
    t_base = time.perf_counter() - t0
    t1 = time.perf_counter()
    grids, cands, (n_grid, s_grid) = _candidates(cfg, samples, ids, common)
    t_grid = time.perf_counter() - t1
    cov = disc.covariate_frame(df, measured.NON_COVARIATES)
    cov = cov.assign(h_ratio=df["h_gel"].to_numpy() / df["h_pdms"].to_numpy(),
                     h_sum=df["h_gel"].to_numpy() + df["h_pdms"].to_numpy(),
                     predicted_deg=pred)
    t2 = time.perf_counter()
    diag = disc.diagnose(
        df["angle_deg"].to_numpy(float), noise, pred, pred_sd, cov, cands,
        rng=cfg.seed, n_perm=cfg.n_perm, n_boot=cfg.n_boot,
        sample_ids=ids, extra_pred_sd=mat_sd,
    )
    diag = with_power(diag, cands, study_noise_sd(df, cfg.angle_sd))
    t_fit = time.perf_counter() - t2
    t3 = time.perf_counter()
    check, (n_check_computed, s_check) = _surrogate_check(diag, cands, samples, cfg.n_check,
                                                          common)
    t_check = time.perf_counter() - t3
    per = 1 + 2 * len(MATERIAL_SD)
    fe = {
        "baseline": int(n * per),
        "grids": int(n * len(cfg.mechanisms) * cfg.grid_points),
        "check": len(check.get("samples", [])),
        "computed": {"baseline": int(n_base * per), "grids": int(n_grid * cfg.grid_points),
                     "check": n_check_computed},
    }
    fe["total"] = fe["baseline"] + fe["grids"] + fe["check"]
    fe["seconds_as_computed"] = {"baseline": s_base, "grids": s_grid, "check": s_check}
    n_done = sum(fe["computed"].values())  # cold: all computed, warm: all from the store
    fe["timing_kind"] = ("warm" if n_done == 0 else "cold" if n_done == fe["total"]
                         else "partial")
    res = DiscrepancyResult(
        cfg, df, diag, grids, tuple(cands), check,
        {"baseline_fe": t_base, "surrogate_grids_fe": t_grid, "fits": t_fit,
         "surrogate_check_fe": t_check, "total": time.perf_counter() - t0},
        fe,
    )
    if res.grid_failures or res.dropped:
        log.warning("%d failed FE solves in the grids; dropped: %s", res.grid_failures,
                    res.dropped or "none")
    if cfg.out is not None:
        write(res, Path(cfg.out))
    return res


def _surrogate_check(diag: disc.DiagnosisResult, cands: Sequence[disc.Candidate],
                     samples: list[dict], n_check: int, common: dict) -> tuple[dict, int]:
    """FE vs spline at the best candidate's fitted value for ``n_check`` samples (deg)."""
    if n_check <= 0 or not diag.candidates:
        return {}, (0, 0.0)
    best = diag.candidates[0]
    name = best.name
    value = float(best.estimate[0])
    cand = next(c for c in cands if c.name == name)
    spl = cand.predict(np.array([value]))
    idx = np.unique(np.linspace(0, len(samples) - 1, min(n_check, len(samples))).astype(int))
    ev = uq.evaluate(fe_angle, [{"mechanism": name, "value": value, **samples[i]} for i in idx],
                     model_id=model_store_id("fe-angle"), **common)
    errs = [float(ev.outputs[k] - spl[i]) for k, i in enumerate(idx)]
    finite = [abs(e) for e in errs if math.isfinite(e)]
    return ({"candidate": name, "value": value, "samples": [int(i) for i in idx],
             "fe_minus_spline_deg": errs, "n_failed": int(ev.n_failed),
             "max_abs_deg": max(finite) if finite else None}, (int(ev.n_computed), ev.seconds))


def write(res: DiscrepancyResult, out: str | PathLike[str]) -> None:
    """Summary JSON and text, tables and plots of a discrepancy study.

    Files: ``summary.json`` (:meth:`DiscrepancyResult.to_dict` plus provenance),
    ``summary.txt``, ``candidates.csv`` (ranking), ``baseline.csv`` (data, prediction and
    predictive sd per sample), ``structure.csv`` (residual tests), ``gain.csv``,
    ``loo.csv`` (per sample and candidate: fitted and LOO predictions), ``grids.csv`` (FE
    grids), ``detectable_effects.csv`` (:func:`detectable_effects`), ``residuals.png``,
    ``ranking.png``, ``before_after.png``.
    """
    from foldq.uq.discrepancy import plots as dp

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    diag = res.diagnosis
    d = res.to_dict()
    d["provenance"] = provenance(res.config.to_dict(), seed=res.config.seed)
    # this run's wall times under its kind; the other kinds' kept from the previous summary
    kind = res.fe_solves.get("timing_kind")
    d["seconds"] = io.kept_timings(out / "summary.json", None if kind == "partial" else kind,
                                   {**d["seconds"], "created": d["provenance"]["created"]},
                                   key="seconds")
    # every file atomic, inside out/, CSV cells escaped (studies.io)
    io.write_json(out / "summary.json", d, root=out)
    io.write_text(out / "summary.txt", summary_text(res) + "\n", root=out)
    io.write_csv(diag.to_frame(), out / "candidates.csv", root=out)
    io.write_csv(res.data.assign(predicted_deg=diag.baseline_pred,
                                 predicted_sd=diag.baseline_pred_sd,
                                 residual_deg=diag.baseline_residuals),
                 out / "baseline.csv", root=out, index=False)
    io.write_csv(diag.structure.to_frame(), out / "structure.csv", root=out)
    if diag.gain is not None:
        io.write_csv(diag.gain.to_frame(), out / "gain.csv", root=out, index=False)
    io.write_csv(pd.concat([c.loo_frame().assign(candidate=c.name, sample=res.sample_ids)
                            for c in diag.candidates]), out / "loo.csv", root=out, index=False)
    io.write_csv(pd.concat([g.to_frame(res.sample_ids) for g in res.grids.values()]),
                 out / "grids.csv", root=out, index=False)
    if res.config.angle_sd is not None or "angle_sd" in res.data.columns:
        io.write_csv(detectable_effects(res), out / "detectable_effects.csv", root=out)
    for fname, fn in (("residuals.png", dp.plot_residuals), ("ranking.png", dp.plot_ranking),
                      ("before_after.png", dp.plot_predicted_vs_observed)):
        io.save_figure(fn(diag), out / fname, root=out, dpi=100)


def summary_text(res: DiscrepancyResult) -> str:
    """The diagnosis summary plus the surrogate bookkeeping, as plain text."""
    lines = [res.diagnosis.summary]
    if res.grid_failures:
        lines.append(f"Failed FE solves in the surrogate grids: {res.grid_failures}.")
    for k, why in res.dropped.items():
        lines.append(f"Candidate {k} dropped: {why}.")
    chk = res.surrogate_check
    if chk.get("max_abs_deg") is not None:
        lines.append(f"Spline check ({chk['candidate']} = {chk['value']:.4g}, "
                     f"{len(chk['samples'])} samples): max |FE - spline| = "
                     f"{chk['max_abs_deg']:.3g} deg.")
    power = _power_text(res.diagnosis)
    if power:
        lines.append(power)
    return "\n".join(lines)


def _power_text(diag: disc.DiagnosisResult) -> str:
    """Detectable size of the best-ranked candidate at the evidence's power ('' if none)."""
    ev = diag.evidence
    if ev is None or ev.power is None or not diag.candidates:
        return ""
    top = diag.candidates[0]
    for name, lo, hi in ev.detectable:
        if name == top.name:
            sides = [f"{top.params[0]} <= {lo:.3g}" if math.isfinite(lo) else "",
                     f"{top.params[0]} >= {hi:.3g}" if math.isfinite(hi) else ""]
            sides = [x for x in sides if x]
            what = " or ".join(sides) if sides else "no effect inside the search range"
            return (f"Power: with {ev.n_samples} samples, {top.name} is detected with "
                    f"probability {100 * ev.power:.0f} % only at {what} (known-noise LR test, best "
                    f"case; detectable_effects.csv).")
    return ""


if __name__ == "__main__":
    import argparse

    from .paths import resolve

    ap = argparse.ArgumentParser(description="Discrepancy study of the fold model.")
    ap.add_argument("--bench", action="store_true",
                    help="time a 24-sample synthetic study; write <out>/bench.json")
    ap.add_argument("--out", default="foldq-results/discrepancy",
                    help="output folder (default ./foldq-results/discrepancy)")
    args = ap.parse_args()
    out_dir = resolve(args.out)
    logging.basicConfig(level=logging.INFO)
    if args.bench:
        from foldq.studies.discrepancy_bench import bench

        print(json.dumps(bench(out=out_dir / "bench.json"), indent=2))
    else:
        r = run(DiscrepancyConfig(out=out_dir, progress=True))
        print(summary_text(r))
