"""Fold-angle uncertainty study: ``uq`` wired to ``model.fold_angle``.

Inputs (Zhao et al. 2022, ``shared/paper/REFERENCE.md``):

* printed thicknesses: ``h_gel`` and ``h_pdms`` fitted (normal, sample mean and sd) to the five
  printed samples (``inputs="printed"``), or the target 0.6 / 0.4 mm plus the printing scatter
  (the same sd around the target, ``inputs="target"``);
* ``E_gel`` 22 +/- 11 kPa, truncated normal bounded to [2, 60] kPa (positive; the lower bound
  keeps the gel stiffer than 1/1000 of the PDMS);
* ``E_pdms`` 2000 +/- 188 kPa; ``nu_gel`` 0.28 +/- 0.015;
* the swelling strain: the default reading with sd 0.02. Justification: the cubic fit of
  dL/L0 on six temperatures has a norm of residuals of 0.02325, i.e. a residual sd of
  0.02325 / sqrt(6 - 4) = 0.016 in dL/L0; the 45 -> 22 C strain is the difference of the fit
  at the two ends of the range, whose sd is about sqrt(2) x 0.016 x (end-point leverage
  ~0.9) = 0.02. The choice *between* readings (0.69 / 0.82 / 0.90) is model-form
  uncertainty and is studied in ``studies.paper``, not sampled here.

Outputs in ``results/uq/``: ``summary.json`` (keys required by the issue), ``mc.csv``,
``band.csv``, ``sobol.csv`` and figures.
"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import dataclass, fields, replace
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from foldq import (
    model,  # noqa: E402
    uq,  # noqa: E402
)

from . import data  # noqa: E402
from .provenance import model_store_id, provenance  # noqa: E402

log = logging.getLogger(__name__)

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "results" / "uq"
DEFAULT_STORE = ROOT / ".runs" / "foldq.sqlite"

#: Printed thicknesses (mm) of the paper's five samples (:data:`studies.data.SAMPLES`).
PRINTED_H_GEL = tuple(h[0] for h in data.SAMPLES)
PRINTED_H_PDMS = tuple(h[1] for h in data.SAMPLES)
SWELLING_SD = 0.02


def model_id() -> str:
    """Store identity of the fold model (version tag plus a hash of its source files)."""
    return model_store_id()


def fold(**params) -> float:
    """The black box handed to ``uq``: the fold angle (deg) for the given parameters."""
    return model.fold_angle(**params)


def fold_with_scatter(h_gel_target: float, dh_gel: float = 0.0, dh_pdms: float = 0.0,
                      h_pdms_target: float = 0.4, **params) -> float:
    """Fold angle at a *target* thickness plus printing scatter (mm)."""
    return model.fold_angle(h_gel=h_gel_target + dh_gel, h_pdms=h_pdms_target + dh_pdms,
                            **params)


def material_inputs() -> list:
    eps = model.defaults()["swelling_strain"]
    return [
        uq.Input("E_gel", uq.truncnormal(*data.E_GEL, 2.0, 60.0)),
        uq.Input("E_pdms", uq.normal(*data.E_PDMS)),
        uq.Input("nu_gel", uq.truncnormal(*data.NU_GEL, 0.2, 0.36)),
        uq.Input("swelling_strain", uq.normal(eps, SWELLING_SD)),
    ]


def problem(inputs: str = "printed") -> uq.Problem:
    """The fold-angle UQ problem: printed thicknesses or target-plus-scatter."""
    if inputs == "printed":
        geo = [
            uq.Input("h_gel", uq.fitted(PRINTED_H_GEL, low=0.3)),
            uq.Input("h_pdms", uq.fitted(PRINTED_H_PDMS, low=0.2, high=0.75)),
        ]
    elif inputs == "target":
        geo = [
            uq.Input("h_gel", uq.truncnormal(0.6, float(np.std(PRINTED_H_GEL, ddof=1)), 0.3, 1.5)),
            uq.Input("h_pdms", uq.truncnormal(0.4, float(np.std(PRINTED_H_PDMS, ddof=1)),
                                              0.2, 0.75)),
        ]
    else:
        raise ValueError(f"inputs must be 'printed' or 'target', got {inputs!r}")
    return uq.Problem(inputs=tuple(geo + material_inputs()))


def band_problem() -> uq.Problem:
    """Scatter around a swept target gel thickness (the band's random inputs)."""
    sd_g = float(np.std(PRINTED_H_GEL, ddof=1))
    sd_p = float(np.std(PRINTED_H_PDMS, ddof=1))
    return uq.Problem(inputs=(
        uq.Input("dh_gel", uq.truncnormal(0.0, sd_g, -0.25, 0.5)),
        uq.Input("dh_pdms", uq.truncnormal(0.0, sd_p, -0.15, 0.25)),
        *material_inputs(),
    ))


@dataclass(frozen=True)
class UQFoldConfig:
    """Sizes, seed, executor and store of the study (``smoke()`` for tests)."""

    inputs: str = "printed"
    n_mc: int = 512
    saltelli_n: int = 128
    saltelli_max_n: int = 512
    saltelli_tol: float = 0.01
    pce_runs: int = 150
    pce_max_order: int = 6
    pce_truncations: tuple = (1.0, 0.75, 0.5)
    band_values: tuple = (0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
    band_n: int = 64
    seed: int = 20221214
    executor: object = None
    store: Path | None = DEFAULT_STORE
    out: Path | None = RESULTS
    progress: bool = True

    @classmethod
    def smoke(cls, **kw) -> UQFoldConfig:
        base = dict(n_mc=8, saltelli_n=4, saltelli_max_n=4, saltelli_tol=1.0, pce_runs=16,
                    pce_max_order=1, band_values=(0.5, 0.7), band_n=3, store=None, out=None,
                    progress=False)
        return cls(**{**base, **kw})


@dataclass(frozen=True)
class UQFoldResult:
    config: UQFoldConfig
    mc: uq.MonteCarloResult
    mc_eval: uq.Evaluation
    saltelli: uq.SobolResult
    pce: uq.PCEResult
    band: uq.BandResult
    wall_s: float
    store_stats: dict | None

    def indices_frame(self) -> pd.DataFrame:
        s, p = self.saltelli, self.pce
        return pd.DataFrame({
            "input": list(s.names),
            "saltelli_S1": s.S1, "saltelli_S1_ci": s.S1_ci,
            "saltelli_ST": s.ST, "saltelli_ST_ci": s.ST_ci,
            "pce_S1": p.S1, "pce_S1_ci": p.S1_ci, "pce_ST": p.ST, "pce_ST_ci": p.ST_ci,
        })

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
            "mc": self.mc.to_dict() if hasattr(self.mc, "to_dict") else None,
            "failed": {
                "mc": int(self.mc.n_failed), "saltelli": int(self.saltelli.n_failed),
                "pce": int(self.pce.n_failed), "band": [int(x) for x in self.band.n_failed],
            },
            "wall_s": self.wall_s,
            "store": self.store_stats,
        }


def _executor(cfg: UQFoldConfig):
    return cfg.executor


def fit_pce_by_loo(prob: uq.Problem, cfg: UQFoldConfig, common: dict) -> uq.PCEResult:
    """PCE on one Sobol design of ``cfg.pce_runs`` FE runs; basis chosen by LOO error.

    For each hyperbolic truncation q in ``cfg.pce_truncations`` (terms with
    ``(sum alpha_i^q)^(1/q) <= order``) ``uq.fit_pce`` picks the order by leave-one-out error;
    the (q, order) with the lowest LOO error is kept. The fits only re-analyse the same runs.
    """
    rng = np.random.default_rng(cfg.seed + 2)
    design = uq.make_design(prob, cfg.pce_runs, design="sobol", seed=rng)
    ev = uq.evaluate(fold, design, **common)
    fits = [uq.fit_pce(prob, ev, max_order=cfg.pce_max_order, cross_truncation=q,
                       seed=cfg.seed + 2) for q in cfg.pce_truncations]
    for q, f in zip(cfg.pce_truncations, fits, strict=True):
        log.info("PCE q=%g: order %d, LOO error %.4f", q, f.order, f.loo)
    return min(fits, key=lambda f: f.loo)


def run(config: UQFoldConfig | None = None) -> UQFoldResult:
    """Run MC, sequential Saltelli, PCE and the thickness band; write ``config.out``."""
    cfg = config or UQFoldConfig()
    t0 = time.perf_counter()
    store = uq.SQLiteStore(cfg.store) if cfg.store is not None else None
    if cfg.store is not None:
        Path(cfg.store).parent.mkdir(parents=True, exist_ok=True)
    mid = model_id()
    ours = (mid, mid + ":scatter")

    def stored() -> int:
        if store is None:
            return 0
        per = store.stats().per_model
        return sum(sum(per.get(m, (0, 0))) for m in ours)

    n_before = stored()
    prob = problem(cfg.inputs)
    common = {"store": store, "executor": _executor(cfg), "progress": cfg.progress,
              "model_id": mid}
    mc_eval = uq.evaluate(fold, uq.make_design(prob, cfg.n_mc, design="random", seed=cfg.seed),
                          **common)
    mc = uq.summarize(mc_eval)
    sal = uq.sobol(fold, prob, n_start=cfg.saltelli_n, tol=cfg.saltelli_tol,
                   max_evals=max(cfg.saltelli_max_n, cfg.saltelli_n) * (prob.dimension + 2),
                   seed=cfg.seed + 1, **common)
    pc = fit_pce_by_loo(prob, cfg, common)
    bd = uq.band(fold_with_scatter, band_problem(), "h_gel_target", cfg.band_values,
                 n=cfg.band_n, seed=cfg.seed + 3, store=store, executor=_executor(cfg),
                 progress=cfg.progress, model_id=mid + ":scatter")
    stats = None
    wall = time.perf_counter() - t0
    timing = None
    if store is not None:
        st = store.stats()
        n_after = stored()
        stats = {"n_ok": st.n_ok, "n_failed": st.n_failed,
                 "per_model": {k: list(v) for k, v in st.per_model.items()},
                 "stored_before_run": n_before, "computed_this_run": n_after - n_before}
        # a run from an empty store is a cold timing, one that computed nothing a warm one
        kind = "cold" if n_before == 0 else ("warm" if n_after == n_before else None)
        if kind:
            prov = provenance()
            timing = {f"wall_s_{kind}": wall,
                      "timing": {kind: {"code_version": prov["code_version"],
                                        "created": prov["created"], "store": str(cfg.store)}}}
    res = UQFoldResult(cfg, mc, mc_eval, sal, pc, bd, wall, stats)
    if cfg.out is not None:
        write(res, Path(cfg.out), timing)
    return res


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    return str(o)


def write(res: UQFoldResult, out: Path, timing: dict | None = None) -> None:
    """Write CSVs, figures and ``summary.json`` (keeping earlier cold/warm timings)."""
    out.mkdir(parents=True, exist_ok=True)
    summary_path = out / "summary.json"
    old = json.loads(summary_path.read_text()) if summary_path.exists() else {}
    summ = res.summary()
    summ["wall_s_cold"] = old.get("wall_s_cold")
    summ["wall_s_warm"] = old.get("wall_s_warm")
    summ["timing"] = old.get("timing", {})
    if timing:
        summ.update({k: v for k, v in timing.items() if k.startswith("wall_s_")})
        summ["timing"] = {**summ["timing"], **timing.get("timing", {})}
    cfg = {f.name: getattr(res.config, f.name) for f in fields(res.config)}
    cfg = {k: (v if isinstance(v, int | float | str | bool | tuple | None) else str(v))
           for k, v in cfg.items()}
    summ["provenance"] = provenance({**cfg, "model_id": model_id()}, seed=res.config.seed)
    res.indices_frame().to_csv(out / "sobol.csv", index=False)
    res.band.to_frame().reset_index().to_csv(out / "band.csv", index=False)
    mc_rows = pd.DataFrame(res.mc_eval.inputs, columns=list(res.mc_eval.names))
    mc_rows["angle_deg"] = res.mc_eval.outputs
    mc_rows["failed"] = res.mc_eval.failed
    mc_rows["error"] = list(res.mc_eval.error_messages)
    mc_rows.to_csv(out / "mc_samples.csv", index=False)
    res.mc.to_frame().to_csv(out / "mc.csv", index=False)
    summary_path.write_text(json.dumps(summ, indent=2, default=_json_default))
    _figures(res, out)


def _figures(res: UQFoldResult, out: Path) -> None:
    f = res.indices_frame()
    x = np.arange(len(f))
    fig, axs = plt.subplots(1, 2, figsize=(10, 3.6), sharey=True)
    for ax, idx in zip(axs, ("S1", "ST"), strict=True):
        ax.bar(x - 0.2, f[f"saltelli_{idx}"], 0.4, yerr=f[f"saltelli_{idx}_ci"],
               label=f"Saltelli ({res.saltelli.n_evals} runs)", capsize=3)
        ax.bar(x + 0.2, f[f"pce_{idx}"], 0.4, yerr=f[f"pce_{idx}_ci"],
               label=f"PCE ({res.pce.n_evals} runs)", capsize=3)
        ax.set_xticks(x, f["input"], rotation=30)
        ax.set_title(f"{idx} (95 % CI)")
    axs[0].set_ylabel("Sobol index")
    axs[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "sobol.png", dpi=110)
    plt.close(fig)

    b = res.band.to_frame().reset_index()
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    sv = b[res.band.sweep_name]
    qcols = [c for c in b.columns if c.startswith("q")]
    if len(qcols) >= 3:
        ax.fill_between(sv, b[qcols[0]], b[qcols[-1]], alpha=0.3, label="5-95 %")
        ax.plot(sv, b[qcols[len(qcols) // 2]], "k-", label="median")
    ax.plot(sv, b["mean"], "C1--", label="mean")
    ax.fill_between(sv, b["mean"] - b["sd"], b["mean"] + b["sd"], alpha=0.2, color="C1",
                    label="mean +/- sd")
    ax.set_xlabel("target gel thickness h_gel (mm)")
    ax.set_ylabel("fold angle (deg)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "band.png", dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(5, 3.5))
    y = np.asarray(res.mc_eval.outputs, dtype=float)
    ax.hist(y[np.isfinite(y)], bins=30, color="C0", alpha=0.8)
    ax.set_xlabel("fold angle (deg)")
    ax.set_ylabel("count")
    ax.set_title(f"Monte Carlo, n = {res.config.n_mc}")
    fig.tight_layout()
    fig.savefig(out / "mc_hist.png", dpi=110)
    plt.close(fig)


def bench(config: UQFoldConfig | None = None) -> dict:
    """Measure the study from an empty store and then warm; write both into summary.json."""
    import tempfile

    cfg = config or UQFoldConfig()
    with tempfile.TemporaryDirectory() as tmp:
        cold_cfg = replace(cfg, store=Path(tmp) / "cold.sqlite", out=None)
        t0 = time.perf_counter()
        run(cold_cfg)
        cold = time.perf_counter() - t0
        t0 = time.perf_counter()
        res = run(cold_cfg)
        warm = time.perf_counter() - t0
    stamp = {"code_version": provenance()["code_version"],
             "created": provenance()["created"]}
    timing = {"wall_s_cold": cold, "wall_s_warm": warm,
              "timing": {"cold": stamp, "warm": stamp}}
    if cfg.out is not None:
        write(res, Path(cfg.out), timing)
    return timing


if __name__ == "__main__":
    import argparse

    logging.basicConfig(level=logging.INFO)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bench", action="store_true", help="measure cold and warm wall times")
    a = ap.parse_args()
    if a.bench:
        print(json.dumps(bench(), indent=2))
    else:
        r = run()
        print(json.dumps(r.summary(), indent=2, default=_json_default)[:3000])
