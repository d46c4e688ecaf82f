"""Speed benchmark of the fold model: ``bench_model.json`` (``--out DIR``, default
``./foldq-results``; ``make bench`` writes ``results/``).

Measures, in one process on this machine:

* the median wall time of ``fold_angle`` from rest (no initial guess) at the default mesh;
* the median time of a warm-started solve of a nearby parameter set (a :class:`FoldModel`
  that keeps mesh, sparse pattern and the previous solution);
* Newton iterations and DOFs;
* the time of one sparse factorisation + solve of the same tangent (the floor a Newton solve
  cannot beat) and the ratio ``time per solve / (iterations x factorisation time)``.
"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from foldq.model import FoldModel, defaults, model_version
from foldq.model.fold import material_field
from foldq.model.mesh import build_mesh
from foldq.model.solver import FoldSolver
from foldq.model.spec import FoldSpec

from . import io
from .provenance import provenance

log = logging.getLogger(__name__)

@dataclass(frozen=True)
class BenchConfig:
    """Benchmark settings: ``repeats`` timed runs of each kind (median reported)."""

    repeats: int = 7
    warm_steps: int = 10
    out: Path | None = None


@dataclass(frozen=True)
class BenchResult:
    median_s_cold: float
    median_s_warm: float
    newton_iterations_cold: int
    newton_iterations_warm: float
    ndof: int
    factorization_s: float
    floor_ratio_cold: float
    angle_deg: float
    times_cold: list
    times_warm: list
    targets: dict

    def to_dict(self) -> dict:
        return asdict(self)


def _median_time(fn, repeats):
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts)), ts


def run(config: BenchConfig | None = None) -> BenchResult:
    """Run the benchmark (and write ``config.out`` if set)."""
    cfg = config or BenchConfig()
    cold = FoldModel(warm=None)
    res = cold.solve()  # builds the solver (excluded from timing, as for any reused model)
    t_cold, ts_cold = _median_time(lambda: cold.solve(), cfg.repeats)
    iters = res.stats.iterations

    warm = FoldModel(warm="previous")
    warm.solve()
    hs = 0.6 + 0.005 * np.arange(1, cfg.warm_steps + 1)
    ts_warm, its_warm = [], []
    for h in hs:
        t0 = time.perf_counter()
        r = warm.solve(h_gel=float(h))
        ts_warm.append(time.perf_counter() - t0)
        its_warm.append(r.stats.iterations)

    # factorisation floor: one LU + solve of the converged tangent of the same system
    fs = FoldSpec.from_params({})
    geom, mats, opts, spec = fs.geometry, fs.materials, fs.options, fs.mesh
    solver = FoldSolver(build_mesh(geom, spec), opts)
    fld = material_field(solver, mats)
    u, _ = solver.solve(fld)
    R, K = solver.residual_and_tangent(u, fld, 1.0)
    rhs = np.ones(solver.ndof)

    def fact():
        solver.factorize(K).solve(rhs)

    t_fact, _ = _median_time(fact, max(cfg.repeats, 15))
    result = BenchResult(
        median_s_cold=t_cold,
        median_s_warm=float(np.median(ts_warm)),
        newton_iterations_cold=int(iters),
        newton_iterations_warm=float(np.median(its_warm)),
        ndof=int(solver.ndof),
        factorization_s=t_fact,
        floor_ratio_cold=t_cold / (max(iters, 1) * t_fact),
        angle_deg=res.angle_deg,
        times_cold=ts_cold,
        times_warm=ts_warm,
        targets={"cold_s": 0.3, "warm_s": 0.1, "floor_ratio": 4.0},
    )
    if cfg.out is not None:
        cfg.out.parent.mkdir(parents=True, exist_ok=True)
        payload = {
            **result.to_dict(),
            "provenance": provenance(
                {"repeats": cfg.repeats, "warm_steps": cfg.warm_steps, "params": defaults()}
            ),
            "model_version": model_version(),
        }
        io.write_json(cfg.out, payload)
        log.info("wrote %s", cfg.out)
    return result


if __name__ == "__main__":
    from .paths import main_out

    out = main_out(__doc__.splitlines()[0], "bench_model.json")
    logging.basicConfig(level=logging.INFO)
    r = run(BenchConfig(out=out))
    print(json.dumps({k: v for k, v in r.to_dict().items() if not k.startswith("times")},
                     indent=2))
