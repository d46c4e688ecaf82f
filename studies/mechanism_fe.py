"""FE side of the discrepancy study: baseline sensitivities, mechanism grids, spline candidates.

Each mechanism of :data:`model.mechanisms.MECHANISMS` is solved for every sample on a grid of
its parameter spanning its physical bounds, sweeping outward from the null value with warm
starts (one solver, previous solution as initial guess; a failed solve is retried once from
rest and otherwise recorded as NaN); a cubic spline through the converged grid points is the
per-sample surrogate the fits call (:func:`build_candidate`). The baseline's predictive sd comes
from the material uncertainty :data:`MATERIAL_SD` propagated by central differences at +/- 1 sd
(:func:`baseline_sensitivity`). Used by :mod:`studies.discrepancy`.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from foldq import model
from foldq.model.mechanisms import MECHANISMS, mechanism_params
from foldq.uq import discrepancy as disc
from scipy.interpolate import CubicSpline

log = logging.getLogger(__name__)

__all__ = [
    "MATERIAL_SD",
    "MIN_GRID_POINTS",
    "MechanismGrid",
    "baseline_sensitivity",
    "build_candidate",
    "fe_angle",
    "grid_values",
    "mechanism_grid",
]

#: Material uncertainty propagated into the baseline's predictive sd (1 sd each).
MATERIAL_SD = {"E_gel": 11.0, "E_pdms": 188.0, "nu_gel": 0.015, "swelling_strain": 0.02}
#: Fewest converged grid points per sample a spline surrogate is built from.
MIN_GRID_POINTS = 4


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
