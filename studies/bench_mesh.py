"""Mesh convergence of the fold angle at the paper's strain: ``mesh_convergence.json``
(``python -m foldq.studies.bench_mesh --out DIR``, default ``./foldq-results``; ``make bench``
writes ``results/``).

For the target geometry and the five printed samples, the fold angle at ``refine`` = 1, 2, 3
(each level subdivides the previous mesh by two in every direction), the difference of the
default mesh from the twice-refined one, and the observed convergence rate fitted with
``np.polyfit`` on log |theta_r - theta_finest| against log h for the coarser levels.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from foldq.model import FoldModel, defaults, model_version

from . import data, io
from .provenance import provenance

log = logging.getLogger(__name__)

GEOMETRIES = {"target": data.TARGET,
              **{f"sample {k}": h for k, h in enumerate(data.SAMPLES, start=1)}}


@dataclass(frozen=True)
class MeshBenchConfig:
    levels: tuple = (1, 2, 3)
    tolerance_deg: float = 0.3
    out: Path | None = None  # JSON file written (``python -m``: ./foldq-results/...)


def run(config: MeshBenchConfig | None = None) -> dict:
    """Solve every geometry at every level; returns (and writes) the table."""
    cfg = config or MeshBenchConfig()
    fm = FoldModel(warm=None)
    rows = []
    for name, (hg, hp) in GEOMETRIES.items():
        angles, secs, ndof = [], [], []
        for r in cfg.levels:
            t0 = time.perf_counter()
            try:
                res = fm.solve(h_gel=hg, h_pdms=hp, refine=r)
                angles.append(res.angle_deg)
                ndof.append(int(res.displacement.size))
            except Exception as err:  # recorded, the benchmark goes on
                log.warning("%s refine=%d failed: %s", name, r, err)
                angles.append(None)
                ndof.append(None)
            secs.append(time.perf_counter() - t0)
        a = [x for x in angles if x is not None]
        rate = None
        if len(a) == len(cfg.levels) >= 3:
            err = np.abs(np.array(a[:-1]) - a[-1])
            h = 1.0 / np.array(cfg.levels[:-1], dtype=float)
            if np.all(err > 0):
                rate = float(np.polyfit(np.log(h), np.log(err), 1)[0])
        diff = abs(angles[0] - angles[1]) if None not in angles[:2] else None
        rows.append({
            "geometry": name, "h_gel": hg, "h_pdms": hp, "levels": list(cfg.levels),
            "angle_deg": angles, "ndof": ndof, "seconds": secs,
            "default_minus_refine2_deg": diff,
            "within_tolerance": None if diff is None else bool(diff <= cfg.tolerance_deg),
            "observed_rate": rate,
        })
    out = {"rows": rows, "tolerance_deg": cfg.tolerance_deg, "model_version": model_version(),
           "provenance": provenance({"levels": list(cfg.levels), "params": defaults()})}
    if cfg.out is not None:
        cfg.out.parent.mkdir(parents=True, exist_ok=True)
        io.write_json(cfg.out, out)
    return out


if __name__ == "__main__":
    from .paths import main_out

    out = main_out(__doc__.splitlines()[0], "mesh_convergence.json")
    logging.basicConfig(level=logging.INFO)
    for row in run(MeshBenchConfig(out=out))["rows"]:
        print(row["geometry"], [None if x is None else round(x, 3) for x in row["angle_deg"]],
              row["default_minus_refine2_deg"], row["observed_rate"])
