"""Model discrepancy of the fold model against measured fold angles.

Wires the generic engine :mod:`uq.discrepancy` to the physical mechanisms of
:mod:`model.mechanisms`:

1. *Baseline*: the fold angle of every sample at its measured thicknesses, with a predictive
   sd from the material uncertainty (E_gel 22 +/- 11 kPa, E_pdms 2000 +/- 188 kPa, nu_gel
   0.28 +/- 0.015, swelling strain +/- 0.02) propagated by central differences at +/- 1 sd
   (delta method), plus the measurement noise.
2. *Candidates*: for each mechanism and sample the FE model is solved on a grid of the
   mechanism parameter spanning its physical bounds, sweeping outward from the null value
   with warm starts (one solver, previous solution as initial guess; a failed solve is
   retried once from rest and otherwise recorded as NaN); a cubic spline through the
   converged grid points is the per-sample surrogate that the fits call. Each candidate is
   fitted on the range of its parameter where every sample has converged grid points on
   both sides (``bounds`` in :attr:`DiscrepancyResult.mechanisms`); a candidate with fewer
   than :data:`MIN_GRID_POINTS` converged points in that range for some sample, or whose
   range excludes the null, is dropped with the reason recorded. The surrogate error is
   checked against fresh FE solves at the fitted value of the best candidate.
3. :func:`uq.discrepancy.diagnose` does structure tests, fits, LOO, AICc, LR tests, the
   verdict and the gain.

Covariates tested: every numeric column of the input except the angles, plus
``h_ratio = h_gel / h_pdms``, ``h_sum = h_gel + h_pdms`` and ``predicted_deg``.

Every FE solve goes through :func:`uq.evaluate`, so with a run store (``config.store``) a
rerun, or another data set on the same sample geometries, repeats no solve.

Synthetic campaigns (:func:`synthetic_campaign`, :func:`synthetic_truth`) generate data with a
known cause for the tests and the benchmark (:func:`bench`).
"""

from __future__ import annotations

import json
import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from foldq import model, uq
from foldq.model.mechanisms import MECHANISMS, mechanism_params
from foldq.uq import discrepancy as disc
from scipy.interpolate import CubicSpline

from . import io, measured
from .io import jsonable
from .measured import read_measurements
from .provenance import model_store_id, provenance

log = logging.getLogger(__name__)

__all__ = [
    "DiscrepancyConfig",
    "DiscrepancyResult",
    "MechanismGrid",
    "run",
    "write",
    "read_measurements",
    "bench",
    "mechanism_grid",
    "baseline_sensitivity",
    "fe_angle",
    "grid_values",
    "build_candidate",
    "check_samples",
    "detectable_effects",
    "simulated_power",
    "synthetic_campaign",
    "synthetic_truth",
]

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "results" / "discrepancy"
PAPER_DATA = Path(__file__).resolve().parent / "data" / "paper_samples.csv"

#: Material uncertainty propagated into the baseline's predictive sd (1 sd each).
MATERIAL_SD = {"E_gel": 11.0, "E_pdms": 188.0, "nu_gel": 0.015, "swelling_strain": 0.02}
#: Keywords of a sample passed to the model (besides thicknesses) when present as columns.
SAMPLE_KEYS = measured.SAMPLE_KEYS
#: Fewest converged grid points per sample a spline surrogate is built from.
MIN_GRID_POINTS = 4
#: Fewest samples a study accepts (the engine's minimum for one-parameter candidates).
MIN_SAMPLES = disc.MIN_SAMPLES


# ------------------------------------------------------------------------ FE functions
_MODELS: dict[str, model.FoldModel] = {}


def _fold_model(warm: str) -> model.FoldModel:
    """One cached :class:`model.FoldModel` per warm-start mode and process."""
    fm = _MODELS.get(warm)
    if fm is None:
        fm = _MODELS[warm] = model.FoldModel(warm=warm)
    return fm


def _solve_robust(fm: model.FoldModel, kw: dict) -> float:
    """Fold angle (deg) with ``fm``; on failure retry once from rest (raises if that fails)."""
    try:
        return fm.solve(**kw).angle_deg
    except model.FoldSolveError:
        log.info("warm-started solve failed for %s; retrying from rest", kw)
        return model.FoldModel(warm=None).solve(**kw).angle_deg


def fe_angle(mechanism: str | None = None, value: float = 0.0, **sample: Any) -> float:
    """FE fold angle (deg) of one sample with ``mechanism`` at ``value`` (None: baseline).

    Starts Newton from the solution of the default parameters (``warm="reference"``), so the
    number depends on the inputs only, and retries from rest if that fails.

    Parameters
    ----------
    mechanism : str or None
        A key of :data:`model.mechanisms.MECHANISMS`.
    value : float
        The mechanism's parameter (ignored when ``mechanism`` is None).
    **sample
        Keywords of :meth:`model.FoldModel.solve` (``h_gel``, ``h_pdms`` in mm, ...).
    """
    kw = mechanism_params(mechanism, float(value), sample) if mechanism else dict(sample)
    return _solve_robust(_fold_model("reference"), kw)


def mechanism_grid(name: str, values: Sequence[float], **sample: Any) -> np.ndarray:
    """Fold angles (deg) of one sample on a grid of mechanism ``name``'s parameter.

    The grid is solved outward from the point nearest the null value, each solve warm-started
    from its neighbour (deterministic: the sweep order depends on ``values`` only). A failed
    solve is retried once from rest; if that fails too the angle is NaN and the sweep goes on
    from the last converged neighbour.

    Returns
    -------
    numpy.ndarray, shape (len(values),)
    """
    values = np.asarray(values, dtype=float)
    null = MECHANISMS[name].null
    start = int(np.argmin(np.abs(values - null)))
    order = list(range(start, len(values))) + list(range(start - 1, -1, -1))
    out = np.full(len(values), np.nan)
    fm = model.FoldModel(warm="previous")
    for i in order:
        if i == start - 1:  # second branch: restart the warm chain from the null solution
            fm = model.FoldModel(warm="previous")
            try:
                fm.solve(**mechanism_params(name, float(values[start]), sample))
            except model.FoldSolveError:
                fm = model.FoldModel(warm="previous")
        try:
            out[i] = _solve_robust(fm, mechanism_params(name, float(values[i]), sample))
        except (model.FoldSolveError, ValueError) as err:
            log.warning("mechanism %s=%g failed for %s: %s", name, values[i], sample, err)
    return out


def baseline_sensitivity(**sample: Any) -> np.ndarray:
    """Angle and one-sd perturbations of one sample (deg).

    Returns
    -------
    numpy.ndarray, shape (1 + 2 len(MATERIAL_SD),)
        ``[angle, angle(p + sd), angle(p - sd) for p in MATERIAL_SD]``; a failed perturbed
        solve gives NaN (that input then contributes nothing to the predictive sd), a failed
        central solve raises.
    """
    d = model.defaults()
    fm = model.FoldModel(warm="previous")
    out = [_solve_robust(fm, dict(sample))]
    for p, sd in MATERIAL_SD.items():
        for sgn in (1.0, -1.0):
            try:
                out.append(_solve_robust(fm, {**sample, p: d[p] + sgn * sd}))
            except (model.FoldSolveError, ValueError) as err:
                log.warning("baseline %s %+g sd failed for %s: %s", p, sgn, sample, err)
                out.append(float("nan"))
    return np.asarray(out)


def grid_values(name: str, n: int) -> tuple[float, ...]:
    """``n`` grid values across the mechanism's bounds, always containing the null."""
    if n < MIN_GRID_POINTS:
        raise ValueError(f"grid_points must be >= {MIN_GRID_POINTS}, got {n}")
    m = MECHANISMS[name]
    lo, hi = m.bounds
    g = np.linspace(lo, hi, n)
    g[np.argmin(np.abs(g - m.null))] = m.null
    return tuple(float(v) for v in g)


# -------------------------------------------------------------------------- candidates
@dataclass(frozen=True, eq=False)
class MechanismGrid:
    """FE grid of one mechanism over all samples, and what became of it.

    Attributes
    ----------
    name : str
    values : numpy.ndarray, shape (g,)
        Grid of the mechanism parameter.
    angles : numpy.ndarray, shape (n, g)
        Fold angles (deg); NaN where the FE solve failed.
    bounds : (float, float) or None
        Parameter range the candidate is fitted on (every sample has converged grid points
        at both ends); None when dropped.
    dropped : str or None
        Why the candidate was not scored (None if it was).
    """

    name: str
    values: np.ndarray
    angles: np.ndarray
    bounds: tuple[float, float] | None
    dropped: str | None

    @property
    def n_failed(self) -> int:
        """Number of failed FE solves in the grid."""
        return int(np.isnan(self.angles).sum())

    def failed_points(self, sample_ids: Sequence[str]) -> list[dict[str, Any]]:
        """``[{"sample": id, "value": v}, ...]`` of the failed solves."""
        rows, cols = np.nonzero(np.isnan(self.angles))
        return [{"sample": str(sample_ids[i]), "value": float(self.values[j])}
                for i, j in zip(rows, cols, strict=True)]

    def to_dict(self, sample_ids: Sequence[str]) -> dict[str, Any]:
        """JSON-serialisable summary (no grid arrays)."""
        m = MECHANISMS[self.name]
        return {
            "param": m.param,
            "unit": m.unit,
            "physical_bounds": list(m.bounds),
            "bounds": None if self.bounds is None else [float(b) for b in self.bounds],
            "grid_points": int(self.values.size),
            "fe_solves": int(self.angles.size),
            "n_failed": self.n_failed,
            "failed": self.failed_points(sample_ids),
            "dropped": self.dropped,
        }

    def to_frame(self, sample_ids: Sequence[str]) -> pd.DataFrame:
        """Long table: mechanism, sample, value, angle_deg."""
        n, g = self.angles.shape
        return pd.DataFrame({
            "mechanism": self.name,
            "sample": np.repeat(np.asarray(sample_ids, dtype=str), g),
            "value": np.tile(self.values, n),
            "angle_deg": self.angles.ravel(),
        })


def build_candidate(name: str, values: Any, angles: Any,
                    sample_ids: Sequence[str] | None = None,
                    ) -> tuple[disc.Candidate | None, MechanismGrid]:
    """Spline surrogate candidate of mechanism ``name`` from its FE grid.

    Parameters
    ----------
    name : str
        A key of :data:`model.mechanisms.MECHANISMS`.
    values : array_like, shape (g,)
        Increasing grid of the parameter (containing the null).
    angles : array_like, shape (n, g)
        FE angles (deg), NaN where a solve failed.
    sample_ids : sequence of str, optional
        For messages.

    Returns
    -------
    candidate : uq.discrepancy.Candidate or None
        None when the grid cannot support a surrogate (reason in ``grid.dropped``).
    grid : MechanismGrid

    Notes
    -----
    The fitting range is ``[max_i lo_i, min_i hi_i]`` where ``lo_i``/``hi_i`` are the
    smallest/largest converged grid values of sample ``i``; inside it each sample's spline
    interpolates its converged points (an interior failure is bridged, nothing is
    extrapolated). The candidate is dropped if that range excludes the null or holds fewer
    than :data:`MIN_GRID_POINTS` converged points for some sample.
    """
    m = MECHANISMS[name]
    vals = np.asarray(values, dtype=float)
    rows = np.atleast_2d(np.asarray(angles, dtype=float))
    n = rows.shape[0]
    ids = [str(s) for s in sample_ids] if sample_ids is not None else [str(i) for i in range(n)]
    ok = np.isfinite(rows)

    def dropped(reason: str) -> tuple[None, MechanismGrid]:
        log.warning("candidate %s dropped: %s", name, reason)
        return None, MechanismGrid(name, vals, rows, None, reason)

    empty = [ids[i] for i in range(n) if not ok[i].any()]
    if empty:
        return dropped(f"no converged grid point for sample(s) {empty}")
    lo = max(float(vals[ok[i]].min()) for i in range(n))
    hi = min(float(vals[ok[i]].max()) for i in range(n))
    if not lo <= m.null <= hi:
        return dropped(f"converged range [{lo:g}, {hi:g}] excludes the null {m.null:g}")
    inside = (vals >= lo) & (vals <= hi)
    counts = (ok & inside).sum(axis=1)
    few = [ids[i] for i in range(n) if counts[i] < MIN_GRID_POINTS]
    if few:
        return dropped(f"fewer than {MIN_GRID_POINTS} converged grid points in "
                       f"[{lo:g}, {hi:g}] for sample(s) {few}")
    if (lo, hi) != tuple(m.bounds):
        log.info("candidate %s fitted on [%g, %g] (physical bounds %s: failed FE solves)",
                 name, lo, hi, m.bounds)
    splines = [CubicSpline(vals[ok[i]], rows[i, ok[i]]) for i in range(n)]

    def predict(theta: np.ndarray, _s=tuple(splines), _lo=lo, _hi=hi) -> np.ndarray:
        t = float(np.clip(theta[0], _lo, _hi))
        return np.array([float(s(t)) for s in _s])

    cand = disc.Candidate(name=name, params=(m.param,), x0=(m.null,), bounds=((lo, hi),),
                          null=(m.null,), predict=predict, story=m.story)
    return cand, MechanismGrid(name, vals, rows, (lo, hi), None)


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
        FE solves implied by the study (baseline, grids, check) and how many this call
        computed (the rest came from the store).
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


def _samples(df: pd.DataFrame, fixed: dict) -> list[dict]:
    return [
        {**fixed, **{k: float(row[k]) for k in SAMPLE_KEYS if k in df.columns}}
        for _, row in df.iterrows()
    ]


def _store(store: Any) -> uq.RunStore | None:
    if store is None or isinstance(store, uq.RunStore):
        return store
    return uq.SQLiteStore(store)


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
    samples = _samples(df, fixed or {})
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
    """Baseline angles, material sd, predictive sd, noise sd (or None) and solves computed."""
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
    return sens[:, 0], mat_sd, pred_sd, noise, ev.n_computed


def _candidates(cfg: DiscrepancyConfig, samples: list[dict], ids: list[str], common: dict,
                ) -> tuple[dict[str, MechanismGrid], list[disc.Candidate], int]:
    """FE grids of every mechanism, their spline candidates and the grids computed."""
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
    return grids, cands, evg.n_computed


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
    common = {"executor": cfg.executor, "store": _store(cfg.store), "progress": cfg.progress}
    pred, mat_sd, pred_sd, noise, n_base = _baseline(df, cfg, samples, common)
    t_base = time.perf_counter() - t0
    t1 = time.perf_counter()
    grids, cands, n_grid = _candidates(cfg, samples, ids, common)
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
    diag = _with_power(diag, cands, _noise_sd(df, cfg))
    t_fit = time.perf_counter() - t2
    t3 = time.perf_counter()
    check, n_check_computed = _surrogate_check(diag, cands, samples, cfg.n_check, common)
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
        return {}, 0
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
             "max_abs_deg": max(finite) if finite else None}, int(ev.n_computed))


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
    return "\n".join(lines)


# ------------------------------------------------------------------------------ power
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
        noise_sd = _noise_sd(res.data, res.config)
    if noise_sd is None:
        raise ValueError("noise_sd is needed when the study estimated the noise scale")
    return _detectable(res.diagnosis, res.candidates, noise_sd, power, n_scan)


def _noise_sd(df: pd.DataFrame, cfg: DiscrepancyConfig) -> float | None:
    """The study's angle noise sd (deg): the data's mean ``angle_sd`` or ``cfg.angle_sd``."""
    return float(df["angle_sd"].mean()) if "angle_sd" in df.columns else cfg.angle_sd


def _detectable(diag: disc.DiagnosisResult, cands: Sequence[disc.Candidate], noise_sd: float,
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


def _with_power(diag: disc.DiagnosisResult, cands: Sequence[disc.Candidate],
                noise_sd: float | None, power: float = 0.8) -> disc.DiagnosisResult:
    """``diag`` whose evidence carries the detectable effects at ``power`` (if sd known)."""
    if noise_sd is None or diag.evidence is None:
        return diag
    tab = _detectable(diag, cands, noise_sd, power)
    det = tuple((str(k), float(r["lower"]), float(r["upper"])) for k, r in tab.iterrows())
    return replace(diag, evidence=replace(diag.evidence, power=power, detectable=det))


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
             for s in _samples(campaign, fixed or {})]
    ev = uq.evaluate(fe_angle, tasks, executor=executor, store=_store(store), progress=False,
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
          out: str | PathLike[str] | None = RESULTS / "bench.json",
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
    import os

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


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description="Discrepancy study of the fold model.")
    ap.add_argument("--bench", action="store_true",
                    help="time a 24-sample synthetic study; write results/discrepancy/bench.json")
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO)
    if args.bench:
        print(json.dumps(bench(), indent=2))
    else:
        r = run(DiscrepancyConfig(out=RESULTS, progress=True))
        print(summary_text(r))
