"""UQ-engine benchmark on analytic test functions: ``bench_uq.json`` (``--out DIR``, default
``./foldq-results``; ``make bench-uq-engine`` writes ``results/``).

``python -m foldq.studies.bench_uq`` (or ``make bench-uq-engine``) measures, with medians over
seeds:

* **PCE**: runs needed for a max Sobol'-index error (over all S1 and ST) <= 0.05 and <= 0.01 on
  Ishigami and Sobol' G (a = 0, 1, 4.5, 9, 99, 99, 99, 99), n on a grid from 50 to 1200,
  foldq's sparse PCE and, if the ``openturns`` package is importable, OpenTURNS' sparse LARS
  PCE (``FunctionalChaosAlgorithm`` with ``FunctionalChaosAlgorithm-Sparse`` on, its defaults
  otherwise) on the *same* points (scrambled Sobol' designs). Also on functions foldq was not
  tuned on: the borehole function and Sobol' G with a = (0, 0.5, 1, 2, 4, 8), whose reference
  indices come from a randomised-QMC Saltelli run with 2**16 base points (half-widths
  recorded). A method's grid stops once it has reached 0.01 (runs to a target are the first
  grid point that reaches it). The (case, seed) jobs run in two processes.
* **Saltelli**: coverage of the 95 % CIs and the ratio max half-width / max actual error at
  N = 256..4096 (16 randomised-QMC replicates), and the old single-scramble bootstrap ratio.
* **Sequential driver**: ``uq.sobol(tol=0.05)`` stop reason, runs and actual error.
* **Control variate** (``uq.SobolControl``): the same coverage and half-widths with a PCE of
  the function as control, for a good surrogate (sparse PCE up to order 6 on 300 Sobol' points)
  and a linear one (order 1, blind to interactions), at N = 32 (16 scrambles of 2 points, and
  8 of 4), 64 and 256; beside them the plain estimators' half-widths on the same runs.

OpenTURNS is optional and never a runtime dependency of foldq.
"""

from __future__ import annotations

import logging
import time
import warnings
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from foldq import uq
from foldq.uq import benchmarks as bm

from . import io
from .provenance import provenance

log = logging.getLogger(__name__)

G8_A = (0.0, 1.0, 4.5, 9.0, 99.0, 99.0, 99.0, 99.0)
G6_OTHER_A = (0.0, 0.5, 1.0, 2.0, 4.0, 8.0)


@dataclass(frozen=True)
class BenchUQConfig:
    """Sizes of the benchmark (the defaults take a few minutes on one core)."""

    seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    pce_grid: tuple[int, ...] = (50, 75, 100, 150, 200, 300, 400, 600, 800, 1200)
    targets: tuple[float, ...] = (0.05, 0.01)
    saltelli_n: tuple[int, ...] = (256, 512, 1024, 2048, 4096)
    coverage_seeds: int = 20
    replicates: int = 16
    seq_tol: float = 0.05
    reference_n: int = 2**16
    #: (N, replicates): 2 and 4 points per scramble at N = 32 (uq.sobol's default is 4)
    control_stages: tuple[tuple[int, int], ...] = ((32, 16), (32, 8), (64, 16), (256, 16))
    control_seeds: int = 100
    control_surrogates: tuple[tuple[str, int, int], ...] = (("good", 300, 6), ("linear", 300, 1))
    openturns: bool = True
    workers: int = 2

    @classmethod
    def smoke(cls) -> BenchUQConfig:
        """A seconds-long configuration for the tests."""
        return cls(seeds=(0,), pce_grid=(50, 100), saltelli_n=(256,), coverage_seeds=3,
                   reference_n=2**10, openturns=False, workers=1, control_stages=((32, 8),),
                   control_seeds=3, control_surrogates=(("good", 200, 6),))


@dataclass(frozen=True)
class Case:
    name: str
    problem: uq.Problem
    f: Callable[[np.ndarray], np.ndarray]
    S1: np.ndarray
    ST: np.ndarray
    reference: str


def _analytic_cases() -> list[Case]:
    g8 = bm.sobol_g_benchmark(G8_A)
    return [
        Case("ishigami", bm.ISHIGAMI.problem, bm.ishigami_array, bm.ISHIGAMI.S1,
             bm.ISHIGAMI.ST, "analytic"),
        Case("sobol_g8", g8.problem, lambda x: bm.sobol_g_array(x, G8_A), g8.S1, g8.ST,
             "analytic"),
    ]


def _reference_case(name: str, problem: uq.Problem, f: Callable, n: int, reps: int) -> Case:
    design = uq.saltelli_design(problem, n, seed=12345, replicates=reps)
    res = uq.analyze_sobol(problem, f(design.values), replicates=reps)
    return Case(name, problem, f, res.S1, res.ST,
                f"RQMC Saltelli N={n}, max 95% half-width {res.max_halfwidth:.2g}")


def _unseen_cases(cfg: BenchUQConfig) -> list[Case]:
    g6 = bm.sobol_g_benchmark(G6_OTHER_A)
    return [
        _reference_case("borehole", bm.borehole_problem(), bm.borehole_array, cfg.reference_n,
                        cfg.replicates),
        Case("sobol_g6_other_a", g6.problem, lambda x: bm.sobol_g_array(x, G6_OTHER_A), g6.S1,
             g6.ST, "analytic"),
    ]


def _max_error(s1: np.ndarray, st: np.ndarray, case: Case) -> float:
    return float(max(np.abs(s1 - case.S1).max(), np.abs(st - case.ST).max()))


def _openturns_indices(problem: uq.Problem, x: np.ndarray, y: np.ndarray):
    """OpenTURNS sparse LARS PCE indices (uniform inputs only), or None if unavailable."""
    try:
        import openturns as ot
    except ImportError:
        return None
    ot.Log.Show(ot.Log.NONE)
    ot.ResourceMap.SetAsBool("FunctionalChaosAlgorithm-Sparse", True)
    dist = ot.JointDistribution([ot.Uniform(i.dist.low, i.dist.high) for i in problem.inputs])
    algo = ot.FunctionalChaosAlgorithm(ot.Sample(x), ot.Sample(y[:, None]), dist)
    algo.run()
    si = ot.FunctionalChaosSobolIndices(algo.getResult())
    d = problem.dimension
    return (np.array([si.getSobolIndex(i) for i in range(d)]),
            np.array([si.getSobolTotalIndex(i) for i in range(d)]))


def _pce_seed(case: Case, seed: int, cfg: BenchUQConfig, use_ot: bool) -> list[dict]:
    """Errors along the n grid for one seed; a method stops once it reached min(targets)."""
    rows = []
    done = {"foldq": False, "openturns": not use_ot}
    for n in cfg.pce_grid:
        if all(done.values()):
            break
        design = uq.make_design(case.problem, n, design="sobol", seed=seed)
        y = case.f(design.values)
        row: dict[str, Any] = {"n": n}
        if not done["foldq"]:
            t0 = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)
                res = uq.fit_pce(case.problem, design.values, y, n_bootstrap=0,
                                 germ=case.problem.germ_ppf(design.unit))
            row.update(foldq=_max_error(res.S1, res.ST, case), foldq_loo=res.loo,
                       foldq_cv=res.cv_error, foldq_terms=res.n_terms,
                       foldq_s=time.perf_counter() - t0)
            done["foldq"] = row["foldq"] <= min(cfg.targets)
        if not done["openturns"]:
            got = _openturns_indices(case.problem, design.values, y)
            row["openturns"] = None if got is None else _max_error(*got, case)
            done["openturns"] = got is None or row["openturns"] <= min(cfg.targets)
        rows.append(row)
    return rows


def _pce_job(args: tuple[str, int, BenchUQConfig, bool]) -> tuple[str, int, list[dict]]:
    name, seed, cfg, use_ot = args
    case = next(c for c in _analytic_cases() + _unseen_cases(cfg) if c.name == name)
    return name, seed, _pce_seed(case, seed, cfg, use_ot)


def _runs_to(rows: list[dict], key: str, target: float) -> int | None:
    return next((r["n"] for r in rows if r.get(key) is not None and r[key] <= target), None)


def _median_runs(values: list[int | None]) -> float | None:
    """Median over seeds; a seed that never reached the target counts as infinite."""
    v = np.array([np.inf if x is None else x for x in values], dtype=float)
    m = float(np.median(v))
    return None if not np.isfinite(m) else m


def bench_pce(cases: list[Case], cfg: BenchUQConfig, use_ot: bool) -> dict[str, Any]:
    """Runs to each target error per case, method and seed, and their medians.

    The (case, seed) jobs run in ``cfg.workers`` processes (each job is deterministic).
    """
    jobs = [(c.name, s, cfg, use_ot) for c in cases for s in cfg.seeds]
    if cfg.workers > 1:
        with ProcessPoolExecutor(cfg.workers) as pool:
            done = list(pool.map(_pce_job, jobs))
    else:
        done = [_pce_job(j) for j in jobs]
    rows = {(name, seed): r for name, seed, r in done}
    out: dict[str, Any] = {}
    methods = ["foldq"] + (["openturns"] if use_ot else [])
    for case in cases:
        per_seed = {s: rows[(case.name, s)] for s in cfg.seeds}
        summary = {}
        for m in methods:
            for t in cfg.targets:
                runs = [_runs_to(per_seed[s], m, t) for s in cfg.seeds]
                summary[f"{m}_runs_to_{t:g}"] = {"per_seed": runs, "median": _median_runs(runs)}
        out[case.name] = {"reference": case.reference, "summary": summary,
                          "rows": {str(s): r for s, r in per_seed.items()}}
        log.info("PCE %s: %s", case.name, {k: v["median"] for k, v in summary.items()})
    return out


def bench_saltelli(cases: list[Case], cfg: BenchUQConfig) -> dict[str, Any]:
    """Coverage and max half-width / max error of the RQMC CIs, and the old bootstrap's."""
    out: dict[str, Any] = {}
    for case in cases:
        rows = []
        for n in cfg.saltelli_n:
            hits = total = 0
            ratios, hws, errs = [], [], []
            for seed in range(cfg.coverage_seeds):
                design = uq.saltelli_design(case.problem, n, seed, replicates=cfg.replicates)
                res = uq.analyze_sobol(case.problem, case.f(design.values),
                                       replicates=cfg.replicates)
                err = np.abs(np.concatenate([res.S1 - case.S1, res.ST - case.ST]))
                hw = np.concatenate([res.S1_ci, res.ST_ci])
                hits += int((err <= hw).sum())
                total += err.size
                ratios.append(float(hw.max() / err.max()))
                hws.append(float(hw.max()))
                errs.append(float(err.max()))
            rows.append({"n_base": n, "coverage": hits / total,
                         "median_halfwidth_over_error": float(np.median(ratios)),
                         "median_max_halfwidth": float(np.median(hws)),
                         "median_max_error": float(np.median(errs))})
        n_old = cfg.saltelli_n[-1]
        old = []
        for seed in range(min(5, cfg.coverage_seeds)):
            design = uq.saltelli_design(case.problem, n_old, seed)
            res = uq.analyze_sobol(case.problem, case.f(design.values), seed=seed)
            old.append(res.max_halfwidth / _max_error(res.S1, res.ST, case))
        out[case.name] = {"replicates": cfg.replicates, "rows": rows,
                          "single_scramble_bootstrap": {"n_base": n_old,
                                                        "median_halfwidth_over_error":
                                                        float(np.median(old))}}
    return out


def _surrogate(case: Case, n: int, order: int) -> uq.PCEResult:
    """A PCE of ``case.f`` on ``n`` scrambled Sobol' points (seed 7, not a coverage seed)."""
    design = uq.make_design(case.problem, n, design="sobol", seed=7)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # the linear one is poor on purpose
        return uq.fit_pce(case.problem, design.values, case.f(design.values),
                          max_order=order, seed=7)


def bench_control(cases: list[Case], cfg: BenchUQConfig) -> dict[str, Any]:
    """Coverage and half-widths of the Saltelli CIs with a PCE control variate."""
    out: dict[str, Any] = {}
    for case in cases:
        per: dict[str, Any] = {}
        for label, n_train, order in cfg.control_surrogates:
            pc = _surrogate(case, n_train, order)
            rows = []
            for n, reps in cfg.control_stages:
                hits = total = 0
                hws, plain, errs = [], [], []
                for seed in range(cfg.control_seeds):
                    design = uq.saltelli_design(case.problem, n, 1000 + seed, replicates=reps)
                    res = uq.analyze_sobol(case.problem, case.f(design.values),
                                           replicates=reps, control=pc, inputs=design.values)
                    err = np.abs(np.concatenate([res.S1 - case.S1, res.ST - case.ST]))
                    hw = np.concatenate([res.S1_ci, res.ST_ci])
                    hits += int((err <= hw).sum())
                    total += err.size
                    hws.append(float(hw.max()))
                    errs.append(float(err.max()))
                    plain.append(res.max_halfwidth_plain)
                rows.append({"n_base": n, "replicates": reps,
                             "runs": n * (case.problem.dimension + 2),
                             "coverage": hits / total,
                             "median_max_halfwidth": float(np.median(hws)),
                             "median_max_halfwidth_plain": float(np.median(plain)),
                             "median_max_error": float(np.median(errs))})
            per[label] = {"pce_runs": n_train, "pce_order": int(pc.order),
                          "pce_loo": float(pc.loo), "rows": rows}
        out[case.name] = {"seeds": cfg.control_seeds, "surrogates": per}
    return out


def bench_sequential(cfg: BenchUQConfig) -> dict[str, Any]:
    """``uq.sobol(tol=cfg.seq_tol)`` with its defaults on the per-point analytic models."""
    g8 = bm.sobol_g_benchmark(G8_A)
    models = {"ishigami": (bm.ishigami, bm.ISHIGAMI), "sobol_g8": (bm.sobol_g, g8)}
    out: dict[str, Any] = {}
    for name, (f, bench) in models.items():
        runs = []
        for seed in cfg.seeds:
            res = uq.sobol(f, bench.problem, tol=cfg.seq_tol, seed=seed, executor="serial",
                           progress=False)
            runs.append({"seed": seed, "stopped_by": res.stopped_by, "n_evals": res.n_evals,
                         "max_halfwidth": res.max_halfwidth,
                         "max_error": max(float(np.abs(res.S1 - bench.S1).max()),
                                          float(np.abs(res.ST - bench.ST).max()))})
        out[name] = {"tol": cfg.seq_tol, "runs": runs,
                     "stopped_by_tolerance": sum(r["stopped_by"] == "tolerance" for r in runs),
                     "median_n_evals": float(np.median([r["n_evals"] for r in runs]))}
    return out


def run(config: BenchUQConfig | None = None) -> dict[str, Any]:
    """All the benchmarks; returns the JSON-ready result (never writes)."""
    cfg = config or BenchUQConfig()
    use_ot = cfg.openturns and _has_openturns()
    t0 = time.perf_counter()
    analytic = _analytic_cases()
    result = {
        "pce": bench_pce(analytic, cfg, use_ot),
        "pce_unseen": bench_pce(_unseen_cases(cfg), cfg, use_ot),
        "saltelli": bench_saltelli(analytic, cfg),
        "sequential": bench_sequential(cfg),
        "control": bench_control(analytic, cfg),
        "openturns": _openturns_version() if use_ot else None,
        "config": asdict(cfg),
    }
    result["wall_s"] = time.perf_counter() - t0
    return result


def _has_openturns() -> bool:
    try:
        import openturns  # noqa: F401
    except ImportError:
        return False
    return True


def _openturns_version() -> str:
    import openturns

    return str(openturns.__version__)


def write(result: dict[str, Any], out: Path) -> Path:
    """Write the result with provenance (never computes)."""
    io.write_json(out, {**result, "provenance": provenance(result["config"])})
    return out


def main(argv: list[str] | None = None) -> None:
    from .paths import main_out

    out = main_out(__doc__.splitlines()[0], "bench_uq.json", argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    path = write(run(), out)
    log.info("wrote %s", path)


if __name__ == "__main__":
    main()
