"""Caps on design sizes and an up-front cost estimate, checked before any FE solve.

Two kinds of limit (both name the field and the allowed range in one line):

* **hard caps** (:data:`CAPS`): sizes past which a study cannot work on this kind of machine
  (memory of the design arrays, a PCE basis that no longer fits, permutation arrays of
  gigabytes). Always refused.
* **a cost threshold**: the number of FE solves times the seconds per solve (the cold-solve
  median of ``results/bench_model.json``, else :data:`DEFAULT_SOLVE_S`), over the workers.
  Past :data:`MAX_HOURS` hours the study is refused unless the caller passes
  ``allow_large=True`` (``foldq ... --yes``).

The bundled configs are far below both (the full ``uq_fold`` study is about 5,200 solves,
about 16 min on one core).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = ["CAPS", "MAX_HOURS", "Estimate", "BudgetError", "estimate", "check"]

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_SOLVE_S = 0.2
MAX_HOURS = 2.0

#: Hard caps: field -> largest allowed value.
CAPS: dict[str, int] = {
    "design.n_mc": 1_000_000,
    "design.saltelli_n": 1 << 20,
    "design.saltelli_max_n": 1 << 20,
    "design.pce_runs": 1_000_000,
    "design.pce_max_order": 20,
    "design.band_n": 1_000_000,
    "design.band_values": 10_000,
    "candidates.grid_points": 1_000,
    "analysis.n_perm": 1_000_000,
    "analysis.n_boot": 100_000,
    "data.rows": 10_000,
}

# FE solves of the discrepancy baseline per sample: the angle and +/- 1 sd of each material
_BASELINE_SOLVES = 9


class BudgetError(ValueError):
    """A design size past a cap, or a study estimated to take longer than allowed."""


@dataclass(frozen=True)
class Estimate:
    """Cost of a study before it runs.

    Attributes
    ----------
    runs : int
        FE solves (upper bound: the sequential Saltelli may stop earlier).
    seconds_per_run : float
        Seconds per solve on one core.
    workers : int
        Workers sharing the solves.
    largest : str
        The field contributing most runs (named in a refusal).
    """

    runs: int
    seconds_per_run: float
    workers: int
    largest: str

    @property
    def hours(self) -> float:
        """Estimated wall time, h."""
        return self.runs * self.seconds_per_run / max(self.workers, 1) / 3600.0

    def text(self) -> str:
        """``about N FE solves x s = h on w worker(s)``."""
        return (f"about {self.runs:,} FE solves x {self.seconds_per_run:.2g} s = "
                f"{self.hours:.3g} h on {self.workers} worker(s)")


def _solve_seconds() -> float:
    try:
        d = json.loads((ROOT / "results" / "bench_model.json").read_text())
        s = float(d["median_s_cold"])
    except (OSError, ValueError, KeyError, TypeError):
        return DEFAULT_SOLVE_S
    return s if math.isfinite(s) and s > 0 else DEFAULT_SOLVE_S


def _workers(executor: Any) -> int:
    text = str(executor)
    if text == "serial":
        return 1
    if text.startswith("local:"):
        return int(text[6:])
    if text in ("local", "None"):
        return os.cpu_count() or 1
    return 1  # a remote scheduler of unknown size: count one


def _sizes(kind: str, cfg: Any, rows: int | None) -> dict[str, int]:
    if kind == "uq_fold":
        from . import uq_fold

        d = uq_fold.problem(cfg.inputs).dimension
        sal = max(cfg.saltelli_max_n, cfg.saltelli_n) * (d + 2)
        return {"design.n_mc": cfg.n_mc, "design.saltelli_max_n": sal,
                "design.pce_runs": cfg.pce_runs,
                "design.band_n": len(cfg.band_values) * cfg.band_n}
    if kind == "discrepancy":
        n = rows or 0
        return {"data.rows": n * _BASELINE_SOLVES,
                "candidates.grid_points": n * len(cfg.mechanisms) * cfg.grid_points}
    return {}


def _values(kind: str, cfg: Any, rows: int | None) -> dict[str, int]:
    if kind == "uq_fold":
        return {"design.n_mc": cfg.n_mc, "design.saltelli_n": cfg.saltelli_n,
                "design.saltelli_max_n": cfg.saltelli_max_n, "design.pce_runs": cfg.pce_runs,
                "design.pce_max_order": cfg.pce_max_order, "design.band_n": cfg.band_n,
                "design.band_values": len(cfg.band_values)}
    if kind == "discrepancy":
        out = {"candidates.grid_points": cfg.grid_points, "analysis.n_perm": cfg.n_perm,
               "analysis.n_boot": cfg.n_boot}
        if rows is not None:
            out["data.rows"] = rows
        return out
    return {}


def estimate(kind: str, cfg: Any, executor: Any = "serial", rows: int | None = None) -> Estimate:
    """The :class:`Estimate` of a study of ``kind`` with config ``cfg``."""
    sizes = _sizes(kind, cfg, rows)
    largest = max(sizes, key=sizes.get) if sizes else ""
    return Estimate(int(sum(sizes.values())), _solve_seconds(), _workers(executor), largest)


def check(kind: str, cfg: Any, executor: Any = "serial", rows: int | None = None,
          allow_large: bool = False, source: str = "foldq",
          labels: dict[str, str] | None = None) -> Estimate:
    """Refuse a study past a hard cap, or past :data:`MAX_HOURS` unless ``allow_large``.

    Raises
    ------
    BudgetError
        One line: ``<source>: <field>: ...`` with the limit and how to proceed.
    """
    labels = labels or {}
    for key, v in _values(kind, cfg, rows).items():
        if v > CAPS[key]:
            what = "rows" if key == "data.rows" else "must be"
            raise BudgetError(f"{source}: {labels.get(key, key)}: {what} <= {CAPS[key]:,}, "
                              f"got {v:,}")
    est = estimate(kind, cfg, executor, rows)
    if est.hours > MAX_HOURS and not allow_large:
        key = labels.get(est.largest, est.largest)
        raise BudgetError(f"{source}: {key}: {est.text()}, over the {MAX_HOURS:g} h limit; "
                          "reduce it, or pass --yes (allow_large=True) to run it anyway")
    return est
