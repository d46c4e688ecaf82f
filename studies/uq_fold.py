"""Fold-angle uncertainty study: ``uq`` wired to ``model.fold_angle``.

``run(config) -> UQFoldResult`` computes (never writes); ``write(result, out)`` writes the CSVs,
``summary.json`` and the figures (never computes). The stages:

1. Monte Carlo (``n_mc`` random runs): mean, sd, quantiles of the fold angle;
2. PCE on the Monte Carlo runs (``pce_on_mc``; or on its own Sobol design of ``pce_runs``
   runs), basis chosen by leave-one-out error: the primary Sobol indices;
3. sequential Saltelli on its own runs (``saltelli_n`` doubled up to ``saltelli_max_n`` or until
   every 95 % CI half-width is below ``saltelli_tol``), by default with the PCE as a control
   variate (``saltelli_control``, :mod:`uq.sobol_control`): the estimate is still one of the
   FE model's indices from the FE runs, the PCE only narrows its CIs, so what it checks is
   the PCE's error in each index;
4. the band: fold angle vs target gel thickness under printing + material scatter.

Inputs (:class:`InputSpec`, TOML ``[inputs.<name>]`` tables; presets :func:`preset_inputs`),
with the numbers of :mod:`studies.data` (Zhao et al., Soft Matter 2022, 18, 8771):

* printed thicknesses ``h_gel``, ``h_pdms`` (mm) fitted (normal, sample mean and sd) to the
  five printed samples (preset ``"printed"``), or the target 0.6 / 0.4 mm with the same
  scatter (``"target"``);
* ``E_gel`` 22 +/- 11 kPa truncated to [2, 60] kPa (Table 1's average, half its min-max
  range); ``E_pdms`` 2000 +/- 188 kPa; ``nu_gel`` 0.28 +/- 0.015 truncated to [0.2, 0.36];
* ``swelling_strain`` the model default with sd 0.02: the cubic fit of dL/L0 on six
  temperatures has a norm of residuals of 0.02325, i.e. a residual sd of 0.016; the 45 -> 22 C
  strain is the difference of the fit at the two ends, sd about sqrt(2) x 0.016 x 0.9 = 0.02.
  The choice *between* readings (0.69 / 0.82 / 0.90) is model-form uncertainty, studied in
  :mod:`studies.paper`, not sampled here.
"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from foldq import model, uq

from . import dependence
from .config_fields import check_bounds
from .dependence import DependenceResult
from .paths import default_store
from .progress import StudyProgress
from .provenance import model_store_id, provenance
from .runtime import open_store
from .uq_inputs import (
    LABELS,
    PRINTED_H_GEL,
    PRINTED_H_PDMS,
    SWELLING_SD,
    InputSpec,
    band_problem,
    preset_inputs,
    problem,
)

__all__ = ["InputSpec", "UQFoldConfig", "UQFoldResult", "preset_inputs", "problem",
           "band_problem", "run", "write", "fold", "fold_with_scatter", "model_id", "LABELS",
           "PRINTED_H_GEL", "PRINTED_H_PDMS", "SWELLING_SD"]

log = logging.getLogger(__name__)

def model_id() -> str:
    """Store identity of the fold model (version tag plus a hash of its source files)."""
    return model_store_id()


def fold(**params) -> float:
    """The black box handed to ``uq``: the fold angle (deg) for the given parameters."""
    return model.fold_angle(**params)


def fold_rows(X: np.ndarray, names: tuple[str, ...], **fixed) -> tuple[np.ndarray, list]:
    """Batch form of :func:`fold` for ``uq.Batch``: every row of ``X`` in one process, each
    solve warm-started from the nearest solved row (``model.solve_batch``; agrees with the
    from-rest :func:`fold` to about 1e-7 deg). Returns angles (NaN: failed) and reasons."""
    r = model.solve_batch(np.asarray(X, dtype=float), names, fixed, warm=True)
    return r.angle_deg, [x or None for x in r.reason]


def fold_with_scatter(h_gel_target: float, dh_gel: float = 0.0, dh_pdms: float = 0.0,
                      h_pdms_target: float = 0.4, **params) -> float:
    """Fold angle at a *target* thickness plus printing scatter (mm)."""
    return model.fold_angle(h_gel=h_gel_target + dh_gel, h_pdms=h_pdms_target + dh_pdms,
                            **params)


# ----------------------------------------------------------------------------- config
@dataclass(frozen=True)
class UQFoldConfig:
    """Inputs, sizes, seed, executor and run store of the study (``smoke()`` for tests).

    Attributes
    ----------
    inputs : tuple of InputSpec
        The uncertain inputs (default :func:`preset_inputs` ``("printed")``).
    correlation : tuple of (str, str, float)
        Correlated input pairs (needs dependent inputs in ``uq``).
    n_mc : int
        Monte Carlo runs.
    pce_on_mc : bool
        Fit the PCE on the Monte Carlo runs (default: no FE runs of its own); False: on a
        Sobol design of ``pce_runs`` runs.
    pce_runs, pce_max_order, pce_truncations
        PCE design size (``pce_on_mc=False`` only), highest order and hyperbolic truncations
        tried (LOO picks).
    saltelli_n, saltelli_max_n, saltelli_tol
        Saltelli cross-check: first base sample N, largest N, CI half-width tolerance.
    saltelli_control : bool
        Use the PCE as a control variate of the Saltelli estimators (default True); the
        plain estimators' half-widths on the same runs are kept beside them.
    band_values : tuple of float
        Target gel thicknesses of the band (mm); ``band_n`` runs each.
    seed : int
    executor : None, "serial" or an executor object
    store : Path or None
        SQLite run store (default ``./.foldq-runs/foldq.sqlite``); None: no store.
    progress : bool
        Overall bar and stage lines on stderr.
    batch : bool
        Solve the Monte Carlo, PCE and Saltelli designs as batches with warm starts
        (:func:`fold_rows`, about 1.5-3x faster; store id ``<model id>:batch``). The default
        False solves every point from rest (:func:`fold`): bit-identical numbers whatever
        the store holds. With batches the result depends on which rows are solved together:
        usually by ~1e-7 deg, but a warm start can reach another equilibrium (measured: 6 of
        512 Monte Carlo points moved by 0.01-3 deg between blocks of 256 and of 32 rows), so
        the report and the bundled configs solve from rest.
    """

    inputs: tuple[InputSpec, ...] = field(default_factory=lambda: preset_inputs("printed"))
    correlation: tuple[tuple[str, str, float], ...] = ()
    n_mc: int = field(default=512, metadata={"min": 2})
    saltelli_n: int = field(default=32, metadata={"min": 2})
    saltelli_max_n: int = field(default=256, metadata={"min": 2})
    saltelli_tol: float = field(default=0.05, metadata={"min": 0, "open": True})
    pce_runs: int = field(default=150, metadata={"min": 2})
    pce_on_mc: bool = True
    saltelli_control: bool = True
    pce_max_order: int = field(default=6, metadata={"min": 1})
    pce_truncations: tuple[float, ...] = field(default=(1.0, 0.75, 0.5),
                                               metadata={"min": 0, "open": True, "max": 1})
    band_values: tuple[float, ...] = field(default=(0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0),
                                           metadata={"min": 0, "open": True})
    band_n: int = field(default=48, metadata={"min": 2})
    seed: int = field(default=20221214, metadata={"min": 0})
    executor: Any = None
    store: Path | None = field(default_factory=default_store)
    progress: bool = True
    batch: bool = False

    def __post_init__(self):
        import inspect
        import math

        check_bounds(self)
        names = [s.name for s in self.inputs]
        if len(set(names)) != len(names):
            raise ValueError(f"inputs: duplicate names in {names}")
        for a, b, r in self.correlation:
            for n in (a, b):
                if n not in names:
                    raise ValueError(f"correlation: unknown input {n!r}; inputs are {names}")
            if not -1.0 < r < 1.0 or a == b:
                raise ValueError(f"correlation: ({a}, {b}) must be two inputs with -1 < r < 1,"
                                 f" got {r!r}")
        if self.correlation:
            raise ValueError("correlation: the study's Sobol indices (PCE and Saltelli) need "
                             "independent inputs; for dependent inputs use "
                             "uq_fold.problem(inputs, correlation) with uq.monte_carlo and "
                             "uq.shapley from Python")
        # uq.pce fits order 1 (1 + d terms) only with oversampling x that many runs
        over = inspect.signature(uq.pce).parameters["oversampling"].default
        need = math.ceil(over * (len(names) + 1))
        field_, n_pce = ("n_mc", self.n_mc) if self.pce_on_mc else ("pce_runs", self.pce_runs)
        if n_pce < need:
            raise ValueError(f"{field_} must be >= {need} (a PCE of order 1 in {len(names)} "
                             f"inputs needs {over:g} x {len(names) + 1} runs), got {n_pce}"
                             + (" (the PCE is fitted on the Monte Carlo runs: pce_on_mc)"
                                if self.pce_on_mc else ""))

    @classmethod
    def smoke(cls, **kw) -> UQFoldConfig:
        base = dict(n_mc=16, saltelli_n=4, saltelli_max_n=4, saltelli_tol=1.0, pce_runs=16,
                    pce_max_order=1, band_values=(0.5, 0.7), band_n=3, store=None,
                    progress=False)
        return cls(**{**base, **kw})

    def planned_runs(self) -> int:
        """Upper bound of the model evaluations (Saltelli at its largest N)."""
        d = len(self.inputs)
        return (self.n_mc + max(self.saltelli_max_n, self.saltelli_n) * (d + 2)
                + (0 if self.pce_on_mc else self.pce_runs)
                + len(self.band_values) * self.band_n)


# ----------------------------------------------------------------------------- result
@dataclass(frozen=True)
class UQFoldResult:
    """Everything the study computed (``write`` turns it into files)."""

    config: UQFoldConfig
    mc: uq.MonteCarloResult
    mc_eval: uq.Evaluation
    saltelli: uq.SobolResult
    pce: uq.PCEResult
    band: uq.BandResult
    wall_s: float
    store_stats: dict | None
    timing_kind: str | None = None
    stages: tuple[str, ...] = ()
    provenance: dict = field(default_factory=dict, repr=False)
    #: Shapley effects with and without the printed-thickness correlation, grouped indices
    #: of the ``printing`` group (:mod:`studies.dependence`, on the PCE surrogate)
    dependence: DependenceResult | None = None

    def indices_frame(self) -> pd.DataFrame:
        s, p = self.saltelli, self.pce
        return pd.DataFrame({
            "input": list(s.names),
            "saltelli_S1": s.S1, "saltelli_S1_ci": s.S1_ci,
            "saltelli_ST": s.ST, "saltelli_ST_ci": s.ST_ci,
            "pce_S1": p.S1, "pce_S1_ci": p.S1_ci, "pce_ST": p.ST, "pce_ST_ci": p.ST_ci,
        })

    def inputs_frame(self) -> pd.DataFrame:
        """One row per input: name, label, units, distribution, mean and sd."""
        prob = problem(self.config.inputs)
        rows = []
        for s, inp in zip(self.config.inputs, prob.inputs, strict=True):
            m, sd = _moments(inp.dist)
            label, units = LABELS.get(s.name, (s.name, s.units))
            rows.append({"input": s.name, "label": label, "units": s.units or units,
                         "distribution": s.describe(), "mean": m, "sd": sd})
        return pd.DataFrame(rows)

    def agreement(self) -> dict:
        """For each index: |PCE - Saltelli| <= the Saltelli CI half-width?"""
        f = self.indices_frame()
        return {
            row.input: {
                "S1": bool(abs(row.pce_S1 - row.saltelli_S1) <= row.saltelli_S1_ci),
                "ST": bool(abs(row.pce_ST - row.saltelli_ST) <= row.saltelli_ST_ci),
            }
            for row in f.itertuples()
        }

    def summary(self) -> dict:
        f = self.indices_frame()
        return {
            "pce_runs": int(self.pce.n_evals),
            "saltelli_runs": int(self.saltelli.n_evals),
            "pce_loo_error": float(self.pce.loo),
            "pce_order": int(self.pce.order),
            "pce_cross_truncation": float(self.pce.cross_truncation),
            "pce_loo_rmse_deg": float(self.pce.loo_rmse),
            "saltelli_stopped_by": self.saltelli.stopped_by,
            "saltelli_tol": self.config.saltelli_tol,
            "pce_design": "monte_carlo" if self.config.pce_on_mc else "sobol",
            "saltelli_control": self.saltelli.control,
            "saltelli_max_halfwidth": self.saltelli.max_halfwidth,
            "saltelli_max_halfwidth_plain": self.saltelli.max_halfwidth_plain,
            "indices": {
                row.input: {
                    "pce_S1": row.pce_S1, "pce_ST": row.pce_ST,
                    "saltelli_S1": row.saltelli_S1, "saltelli_ST": row.saltelli_ST,
                    "saltelli_S1_ci": row.saltelli_S1_ci, "saltelli_ST_ci": row.saltelli_ST_ci,
                    "pce_S1_ci": row.pce_S1_ci, "pce_ST_ci": row.pce_ST_ci,
                }
                for row in f.itertuples()
            },
            "pce_within_saltelli_ci": self.agreement(),
            "mc": self.mc.to_dict(),
            "inputs": self.inputs_frame().to_dict(orient="records"),
            "failed": {
                "mc": int(self.mc.n_failed), "saltelli": int(self.saltelli.n_failed),
                "pce": int(self.pce.n_failed), "band": [int(x) for x in self.band.n_failed],
            },
            "wall_s": self.wall_s,
            "store": self.store_stats,
            "dependence": None if self.dependence is None else {
                "thickness_correlation": self.dependence.correlation,
                "shapley": self.dependence.to_frame().to_dict(orient="index"),
                "grouped": self.dependence.grouped_frame().to_dict(orient="index"),
            },
        }

    def timing(self) -> dict:
        """Wall time of this run, as cold (empty store) or warm (nothing computed)."""
        return {"wall_s_cold": self.wall_s if self.timing_kind == "cold" else None,
                "wall_s_warm": self.wall_s if self.timing_kind == "warm" else None,
                "timing": {"kind": self.timing_kind, "stages": list(self.stages)}}


def _moments(dist) -> tuple[float, float]:
    """Mean and sd of a ``uq`` distribution (numerically, from its quantile function)."""
    if hasattr(dist, "moments"):
        m, sd = dist.moments()
        return float(m), float(sd)
    u = (np.arange(20000) + 0.5) / 20000
    x = dist.ppf(u)
    return float(np.mean(x)), float(np.std(x))


# ----------------------------------------------------------------------------- run
def fit_pce_by_loo(prob: uq.Problem, cfg: UQFoldConfig, common: dict,
                   f=None, ev: uq.Evaluation | None = None) -> uq.PCEResult:
    """PCE on the runs ``ev`` (the Monte Carlo runs) or, without them, on one Sobol design of
    ``cfg.pce_runs`` FE runs; basis chosen by LOO error.

    For each hyperbolic truncation q in ``cfg.pce_truncations`` ``uq.fit_pce`` picks the order
    by leave-one-out error; the (q, order) with the lowest LOO error is kept. The fits only
    re-analyse the same runs.
    """
    if ev is None:
        rng = np.random.default_rng(cfg.seed + 2)
        design = uq.make_design(prob, cfg.pce_runs, design="sobol", seed=rng)
        ev = uq.evaluate(f or fold, design, **common)
    fits, held = [], []
    for q in cfg.pce_truncations:  # warnings of each fit held: only the kept fit's are shown
        with uq.hold_warnings() as h:
            fits.append(uq.fit_pce(prob, ev, max_order=cfg.pce_max_order, cross_truncation=q,
                                   seed=cfg.seed + 2))
        held.append(h)
    for q, fit in zip(cfg.pce_truncations, fits, strict=True):
        log.info("PCE q=%g: order %d, LOO error %.4f", q, fit.order, fit.loo)
    best = min(range(len(fits)), key=lambda i: fits[i].loo)
    others = sum(bool(h) for i, h in enumerate(held) if i != best)
    held[best].emit(f"kept truncation q={cfg.pce_truncations[best]:g} of "
                    f"{len(fits)} tried" + (f"; {others} other(s) warned too" if others else ""),
                    always=True)
    return fits[best]


def run(config: UQFoldConfig | None = None, *,
        dependence_cache: Path | None = None) -> UQFoldResult:
    """Run MC, PCE, the Saltelli cross-check and the thickness band (writes nothing).

    ``dependence_cache``: a report-cache folder in which the Shapley / grouped indices of
    the PCE (:func:`studies.dependence.cached_run`) are kept, keyed on the surrogate.
    """
    cfg = config or UQFoldConfig()
    t0 = time.perf_counter()
    store = open_store(cfg.store)
    mid = model_id()
    prob = problem(cfg.inputs, cfg.correlation)
    f, fid = fold, mid
    if cfg.batch:
        import functools

        fid = mid + ":batch"
        # blocks of 32 rows: warm starts inside a block, the bar and the store advance per block
        f = uq.Batch(functools.partial(fold_rows, names=prob.names), names=prob.names,
                     model_id=fid, max_rows=32)
    n_before = _stored(store, mid, fid)
    bar = StudyProgress("uq_fold", cfg.planned_runs(), enabled=cfg.progress)
    common = {"store": store, "executor": cfg.executor, "progress": bar, "model_id": fid}
    try:
        with bar.stage(f"Monte Carlo {cfg.n_mc} runs", cfg.n_mc) as st, \
                uq.summarised_warnings(f"Monte Carlo {cfg.n_mc} runs"):
            mc_eval = uq.evaluate(f, uq.make_design(prob, cfg.n_mc, design="random",
                                                       seed=cfg.seed), **common)
            st.update(from_store=mc_eval.n - mc_eval.n_computed, failed=mc_eval.n_failed)
        mc = uq.summarize(mc_eval)
        if cfg.pce_on_mc:
            pc = fit_pce_by_loo(prob, cfg, common, f, ev=mc_eval)
            bar.note(f"PCE fitted on the {cfg.n_mc} Monte Carlo runs (no runs of its own): "
                     f"order {pc.order}, LOO error {pc.loo:.2g}")
        else:
            with bar.stage(f"PCE {cfg.pce_runs} runs", cfg.pce_runs) as st:
                pc = fit_pce_by_loo(prob, cfg, common, f)
                st.update(failed=int(pc.n_failed))
        # the thickness correlation of the prints, on the surrogate (no FE solves)
        dep = dependence.cached_run(pc, dependence.DependenceConfig(seed=cfg.seed + 4),
                                    dependence_cache, bar) \
            if set(dependence.THICKNESSES) <= set(prob.names) else None
        n_sal = max(cfg.saltelli_max_n, cfg.saltelli_n) * (prob.dimension + 2)
        label = (f"Saltelli N={cfg.saltelli_n}..{max(cfg.saltelli_max_n, cfg.saltelli_n)}"
                 + (" (PCE control variate)" if cfg.saltelli_control else ""))
        with bar.stage(label, n_sal) as st, uq.summarised_warnings(label):
            sal = uq.sobol(f, prob, n_start=cfg.saltelli_n, tol=cfg.saltelli_tol,
                           max_evals=n_sal, seed=cfg.seed + 1,
                           control=pc if cfg.saltelli_control else None, **common)
            st.update(runs=int(sal.n_evals), failed=int(sal.n_failed))
        n_band = len(cfg.band_values) * cfg.band_n
        with bar.stage(f"band {len(cfg.band_values)} x {cfg.band_n} runs", n_band) as st, \
                uq.summarised_warnings("band"):
            bd = uq.band(fold_with_scatter, band_problem(cfg.inputs), "h_gel_target",
                         cfg.band_values, n=cfg.band_n, seed=cfg.seed + 3, store=store,
                         executor=cfg.executor, progress=bar, model_id=mid + ":scatter")
            st.update(failed=int(np.sum(bd.n_failed)))
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    stats, kind = None, None
    if store is not None:
        st_ = store.stats()
        n_after = _stored(store, mid, fid)
        stats = {"n_ok": st_.n_ok, "n_failed": st_.n_failed,
                 "per_model": {k: list(v) for k, v in st_.per_model.items()},
                 "stored_before_run": n_before, "computed_this_run": n_after - n_before}
        # a run from an empty store is a cold timing, one that computed nothing a warm one
        kind = "cold" if n_before == 0 else ("warm" if n_after == n_before else None)
        if kind == "warm":
            bar.note("every evaluation came from the run store (warm run)")
    prov = provenance({**_config_dict(cfg), "model_id": mid}, seed=cfg.seed)
    return UQFoldResult(cfg, mc, mc_eval, sal, pc, bd, wall, stats, kind, tuple(bar.lines),
                        prov, dependence=dep)


def _stored(store, mid: str, fid: str) -> int:
    if store is None:
        return 0
    per = store.stats().per_model
    return sum(sum(per.get(m, (0, 0))) for m in {mid, fid, mid + ":scatter"})


def _config_dict(cfg: UQFoldConfig) -> dict:
    out = {}
    for f in fields(cfg):
        v = getattr(cfg, f.name)
        if f.name == "inputs":
            v = [asdict(s) for s in v]
        elif not isinstance(v, int | float | str | bool | tuple | None):
            v = str(v)
        out[f.name] = v
    return out


# ----------------------------------------------------------------------------- write
def write(res: UQFoldResult, out: Path, figures: bool = True) -> Path:
    """Write CSVs, figures and ``summary.json`` of ``res`` to ``out`` (only from ``res``)."""
    from . import io
    from .uq_plots import plot_band, plot_mc_hist, plot_sobol

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    summ = {**res.summary(), **res.timing(), "provenance": res.provenance}
    summ.update(kept_wall_times(out / "summary.json", res))
    io.write_csv(res.indices_frame(), out / "sobol.csv", root=out, index=False)
    io.write_csv(res.inputs_frame(), out / "inputs.csv", root=out, index=False)
    io.write_csv(res.band.to_frame().reset_index(), out / "band.csv", root=out, index=False)
    mc_rows = pd.DataFrame(res.mc_eval.inputs, columns=list(res.mc_eval.names))
    mc_rows["angle_deg"] = res.mc_eval.outputs
    mc_rows["failed"] = res.mc_eval.failed
    mc_rows["error"] = list(res.mc_eval.error_messages)
    io.write_csv(mc_rows, out / "mc_samples.csv", root=out, index=False)
    io.write_csv(res.mc.to_frame(), out / "mc.csv", root=out, index=False)
    if res.dependence is not None:
        io.write_csv(dependence.write_frame(res.dependence), out / "dependence.csv", root=out,
                     index=False)
    io.write_json(out / "summary.json", summ, root=out)
    if figures:
        plot_sobol(res, out / "sobol.png")
        plot_band(res.band, out / "band.png")
        plot_mc_hist(res, out / "mc_hist.png")
    return out


def kept_wall_times(path: Path, res: UQFoldResult) -> dict:
    """``timings`` (``{"cold": ..., "warm": ...}``) and ``wall_s_cold`` / ``wall_s_warm``:
    this run under its kind, the other kind kept from the summary at ``path`` (a warm run
    never blanks the cold wall time)."""
    from . import io

    try:
        old = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        old = {}
    legacy = {k: {"wall_s": old[f"wall_s_{k}"]} for k in ("cold", "warm")
              if isinstance(old, dict) and old.get(f"wall_s_{k}") is not None}
    entry = {"wall_s": res.wall_s, "stages": list(res.stages),
             "created": res.provenance.get("created")}
    kept = {**legacy, **io.kept_timings(path, res.timing_kind, entry)}
    return {"timings": kept,
            "wall_s_cold": (kept.get("cold") or {}).get("wall_s"),
            "wall_s_warm": (kept.get("warm") or {}).get("wall_s")}


def bench(config: UQFoldConfig | None = None) -> dict:
    """Wall time of the study from an empty store, then warm (nothing written)."""
    import tempfile

    cfg = config or UQFoldConfig()
    with tempfile.TemporaryDirectory() as tmp:
        cold_cfg = replace(cfg, store=Path(tmp) / "cold.sqlite")
        cold = run(cold_cfg)
        warm = run(cold_cfg)
    return {"wall_s_cold": cold.wall_s, "wall_s_warm": warm.wall_s}


if __name__ == "__main__":
    import argparse

    logging.basicConfig(level=logging.INFO)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bench", action="store_true", help="measure cold and warm wall times")
    a = ap.parse_args()
    if a.bench:
        print(json.dumps(bench(), indent=2))
    else:
        from . import io

        print(io.dumps_json(run().summary())[:3000])
