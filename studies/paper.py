"""Reproduction of the simulations of Zhao et al., Soft Matter 2022, 18, 8771, side by side.

``run(config) -> PaperResult`` evaluates the fold model at its defaults (``model.defaults()``:
groove hinge with the crown panel rule and gel-panel contact, secant swelling strain 0.9016,
energy per swollen volume, hyperelastic, plane strain, hinge width calibrated on theta_t = 52
deg alone) and reports, as
``quantity, paper, foldq, gap`` rows:

1. the swelling strain from the alpha(T) table under each reading and the free-swelling curve
   at the temperatures of the paper's measurement (the raw lengths are not published);
2. theta_t (target thickness) and theta_a of the five printed samples (average E);
3. sample 2 with min / avg / max gel modulus (11 / 22 / 33 kPa; paper 30 / 46 / 56 deg);
4. Table 2: theta(min E)/theta(avg E) and theta(max E)/theta(avg E) for the five samples, and
   the errors against experimental angles reconstructed from Table 2 as
   theta_exp = theta_a(paper) / (1 + error_avg(paper)) (sample 2: the measured 48.1 deg). The
   paper's theta_a list is garbled; this study uses the reading of the previous version of
   the study, samples 1-5 = 46, 46, 48, 66, 60 deg (:data:`THETA_A`, "drop_last": the four
   named samples take the first four numbers, the trailing 62 is dropped);
5. the manufacturing error (theta_t - mean theta_a) / mean theta_a (paper 4.9 %) with
   foldq's theta_t and theta_a.

Then one change at a time from the defaults (:func:`default_settings`), each with theta_t,
sample 2 min / avg / max, the ten ratios, the worst ratio gap and the failed solves (recorded
with their reason, never raised); the same alternatives with the hinge width re-calibrated on
theta_t (so that they can be judged on the sample-2 and ratio rows); the bar table (theta_t
within 1 deg, sample 2 within 2 deg, every ratio within 0.04) with the closest setting and the
reason where the defaults miss; a 3D bound (:mod:`model.solid3d`) and the figures.

The FE solves are shared between settings, calibrations and figures and spread over
``workers`` processes (:mod:`studies.paper_solves`); the numbers are those of solving each
setting on its own, from rest. Run ``python -m foldq.studies.paper --help`` for the full
study (it writes ``./foldq-results/paper/`` unless given ``--out``).
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import functools
import logging
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd
from foldq.model import defaults, model_version
from foldq.model.materials import ALPHA_TABLE, ALPHA_TABLE_T

from . import io
from .calibrate import CalibrationConfig, CalibrationResult
from .data import (
    E_GEL_COLD,
    E_GEL_HOT,
    PAPER,
    SAMPLES,
    TARGET,
    THETA_A,
    THETA_A_READING,
    THETA_A_READINGS,
)
from .io import jsonable
from .paper_settings import (
    CLOSEST_FALLBACK,
    Setting,
    assemble,
    default_settings,
    recalibrated,
    recalibration,
    reproduce,
    setting_points,
    start_settings,
    to_recalibrate,
    with_width,
)
from .paper_solves import Point, Scheduler, Solves, calibration_task
from .paper_tables import (
    BAR,
    PaperResult,
    Reproduction,
    bar_table,
    solid3d_from_record,
    solid3d_record,
    solid3d_row,
    solid3d_solve,
    solid3d_thickness,
    summary_rows,
    sweep_grid,
    sweeps_frame,
    swelling_tables,
    table2,
    theta_a_table,
)
from .paths import default_out
from .progress import StudyProgress
from .provenance import provenance
from .runtime import open_store

__all__ = [
    "PAPER",
    "SAMPLES",
    "THETA_A",
    "THETA_A_READINGS",
    "BAR",
    "Setting",
    "PaperConfig",
    "Reproduction",
    "PaperResult",
    "default_settings",
    "setting_points",
    "assemble",
    "reproduce",
    "recalibrated",
    "run",
    "write",
]

log = logging.getLogger(__name__)

#: Printed samples, target, moduli, temperatures and the paper's numbers: :mod:`studies.data`.
E_COLD = E_GEL_COLD
E_HOT = E_GEL_HOT


@dataclass(frozen=True)
class PaperConfig:
    """Size and content of the reproduction study.

    Attributes
    ----------
    smoke : bool
        Fast run for the tests: fewer samples, settings, sweep points; no two-parameter
        calibration (:data:`CLOSEST_FALLBACK` is used), no re-calibrated settings, no 3D.
    samples : tuple of int
        Samples (1-based) solved for Table 2 (all five in full mode); must include 2.
    hinge_widths : tuple of float
        Hinge widths (mm) measured around the default.
    path_steps : int
        Temperature increments of the cooling-path settings.
    sweep_points : int
        Points of each thickness sweep (figures).
    solid3d : bool
        Run the 3D hexahedral solves (target and sample 2, defaults).
    solid3d_nz : int
        Quadratic hexahedra across the half strip width.
    calibration : CalibrationConfig
        The two-parameter groove calibration ("closest setting"), run when
        ``calibrate_closest``.
    calibrate_closest : bool
        Run ``calibration`` (about a minute); otherwise use :data:`CLOSEST_FALLBACK`.
    calibration_starts : tuple of tuple of float
        Extra starts of the two-parameter calibration (its optimum depends on the start:
        two ends on two different bounds).
    calibration_hinge : CalibrationConfig
        The one-parameter hinge-width calibration (reproduces ``model.DEFAULT_HINGE_WIDTH``).
    recalibrate : bool
        Also measure the defensible alternatives with the hinge width re-calibrated on
        theta_t.
    solid3d_z_ratio : float
        Grading of the 3D layers towards the strip's free edge (1: uniform).
    workers : int
        Processes for the independent solves (settings, calibrations, 3D); 1 runs serially.
        The numbers do not depend on it (every solve starts from rest).
    seed : int
        Unused by the deterministic solves; recorded for provenance.
    store : Path or None
        Run store (SQLite) of the 2D solves (:mod:`studies.paper_solves`): a rerun of the
        same model version solves nothing again. None: the solves are shared within the run
        only.
    progress : bool
        One progress bar with an ETA and a line per finished calibration / 3D solve and for
        the settings (stderr); False prints nothing.
    """

    smoke: bool = False
    samples: tuple[int, ...] = (1, 2, 3, 4, 5)
    hinge_widths: tuple[float, ...] = (1.5, 2.5, 3.0)
    path_steps: int = 23
    sweep_points: int = 9
    solid3d: bool = True
    solid3d_nz: int = 2
    calibration: CalibrationConfig = field(
        default_factory=lambda: CalibrationConfig(start=(3.0, 0.5))
    )
    calibrate_closest: bool = True
    calibration_starts: tuple[tuple[float, ...], ...] = ((1.9562, 0.9016),)
    calibration_hinge: CalibrationConfig = field(
        default_factory=CalibrationConfig.hinge_width_only
    )
    recalibrate: bool = True
    solid3d_z_ratio: float = 1.0
    workers: int = 2
    seed: int = 0
    store: Path | None = None
    progress: bool = True

    @classmethod
    def smoke_size(cls) -> PaperConfig:
        """The smoke configuration used by the tests (< 60 s)."""
        return cls(
            smoke=True, samples=(2, 5), hinge_widths=(), path_steps=6, sweep_points=3,
            solid3d=False, calibrate_closest=False, calibration_starts=(), recalibrate=False,
            calibration_hinge=replace(CalibrationConfig.hinge_width_only(), xtol=1e-6),
            workers=1, progress=False,
        )

    def __post_init__(self):
        if 2 not in self.samples:
            raise ValueError("samples must include sample 2 (the paper's worked example)")
        if any(s not in (1, 2, 3, 4, 5) for s in self.samples):
            raise ValueError("samples must be numbers in 1..5")
        if self.path_steps < 1:
            raise ValueError(f"path_steps must be >= 1, got {self.path_steps!r}")
        if self.sweep_points < 2:
            raise ValueError(f"sweep_points must be >= 2, got {self.sweep_points!r}")
        if self.workers < 1:
            raise ValueError(f"workers must be >= 1, got {self.workers!r}")


def _deformed_points() -> dict[str, Point]:
    """Hinges of the deformed-shape figure (from rest: the branch of the tables)."""
    return {"target": Point.of({"h_gel": TARGET[0], "h_pdms": TARGET[1]}),
            "sample 2": Point.of({"h_gel": SAMPLES[1][0], "h_pdms": SAMPLES[1][1]})}


def _solid3d_points(label: str) -> tuple[Point, Point]:
    h = solid3d_thickness(label)
    kw = {"h_gel": h[0], "h_pdms": h[1]}
    return Point.of(kw), Point.of({**kw, "generalized_plane_strain": True})


#: Progress weights of the tasks (about the number of 2D solves they take).
_WEIGHT = {"calibration": 60, "hinge": 10, "solid3d": 150}


class _Plan:
    """What one run solves, in the order that keeps both cores busy, and its results.

    Long chains first (the two-parameter calibrations, the 3D solves, the hinge-width
    re-calibrations), then every point of the settings known in advance, the figures'
    points; the settings that need a calibration's result are queued when it is done.
    """

    def __init__(self, config: PaperConfig, sch: Scheduler, bar: StudyProgress):
        self.c, self.sch, self.bar = config, sch, bar
        self.cal_h = self.cal = None
        self.others: dict[int, CalibrationResult] = {}
        self.recal: dict = {}
        self.sol3: dict[str, dict] = {}
        self.n3d_computed = 0
        self.seconds: dict[str, float] = {}
        closest = dict(CLOSEST_FALLBACK) if not config.calibrate_closest else {}
        self.base = [s for s in default_settings(config, closest)
                     if closest or not s.name.startswith("closest")]

    def start(self) -> None:
        c, sch = self.c, self.sch
        known = dict(sch.solves.outcomes)
        if c.calibrate_closest:
            sch.task(calibration_task, c.calibration, None, known, then=self._closest_done,
                     weight=2 * _WEIGHT["calibration"])
        for label in ("sample 2", "target") if c.solid3d else ():
            rec = sch.solves.record("solid3d", self._solid3d_key(label))
            if rec is not None:  # a 3D solve of this model version is in the run store
                self.sol3[label] = solid3d_from_record(rec)
                self.bar.note(f"3D {label}: from the run store")
                continue
            sch.task(solid3d_solve, label, c.solid3d_nz, c.solid3d_z_ratio,
                     then=functools.partial(self._solid3d_done, label),
                     weight=_WEIGHT["solid3d"])
        for i, st in enumerate(c.calibration_starts if c.calibrate_closest else ()):
            sch.task(calibration_task, replace(c.calibration, start=tuple(st)), None, known,
                     then=functools.partial(self._start_done, i), weight=_WEIGHT["calibration"])
        for st in to_recalibrate(self.base) if c.recalibrate else ():
            key = recalibration(st, c)
            if key not in self.recal:
                self.recal[key] = None
                sch.task(calibration_task, *key, known, weight=_WEIGHT["hinge"],
                         then=functools.partial(self._recal_done, key))
        sch.task(calibration_task, c.calibration_hinge, None, known, then=self._hinge_done,
                 weight=_WEIGHT["hinge"])
        sch.need(_deformed_points().values(), full=True)
        pts = [p for s in self.base for _, _, p in setting_points(s, c.samples, c.path_steps)]
        sch.need(sorted(pts, key=lambda p: p.kind != "path"))  # the slower path solves first
        if c.solid3d:
            sch.need([p for lb in ("target", "sample 2") for p in _solid3d_points(lb)])
        sch.need(Point.of({"h_gel": h[0], "h_pdms": h[1]}) for _, h in
                 sweep_grid(c.sweep_points))

    def _merge(self, name: str, result):
        res, new, seconds = result
        for p, o in new.items():
            self.sch.solves.add(p, o)
        self.seconds[name] = seconds
        return res

    def _settings_of(self, setting: Setting) -> None:
        self.sch.need(p for _, _, p in setting_points(setting, self.c.samples,
                                                     self.c.path_steps))

    def _closest_done(self, result) -> None:
        self.cal = _raise(self._merge("calibration two-parameter", result))
        self.bar.note(_cal_line("two-parameter calibration", self.cal, result[2]))
        self._settings_of(default_settings(self.c, dict(self.cal.values))[3])

    def _start_done(self, i: int, result) -> None:
        cal = _raise(self._merge(f"calibration start {i + 2}", result))
        self.others[i] = cal
        self.bar.note(_cal_line(f"two-parameter calibration from start {i + 2}", cal,
                                result[2]))
        self._settings_of(start_settings([cal])[0])

    def _hinge_done(self, result) -> None:
        self.cal_h = _raise(self._merge("calibration hinge width", result))
        self.bar.note(_cal_line("hinge-width calibration", self.cal_h, result[2]))

    def _recal_done(self, key, result) -> None:
        cc, _ = key
        res = self._merge(f"re-calibration {dict(cc.fixed)}", result)
        self.recal[key] = res
        if isinstance(res, CalibrationResult):
            for st in to_recalibrate(self.base):
                if recalibration(st, self.c) == key:
                    self._settings_of(with_width(st, res))

    def _solid3d_key(self, label: str) -> dict:
        h = solid3d_thickness(label)
        return {"case": label, "h_gel": h[0], "h_pdms": h[1], "n_z": self.c.solid3d_nz,
                "z_ratio": self.c.solid3d_z_ratio}

    def _solid3d_done(self, label: str, row: dict) -> None:
        self.sol3[label] = row
        self.n3d_computed += 1
        self.sch.solves.put_record("solid3d", self._solid3d_key(label), **solid3d_record(row))
        self.bar.note(f"3D {label}: {row['seconds_3d']:.1f} s"
                      + (f" (failed: {row['failure']})" if row["failure"] else ""))

    def recalibrated_rows(self, settings: list[Setting], solves: Solves):
        """Rows of the re-calibration table and the re-calibrated reproductions."""
        rows, reps = [], []
        for st in to_recalibrate(settings) if self.c.recalibrate else ():
            c = self.recal[recalibration(st, self.c)]
            if not isinstance(c, CalibrationResult):
                rows.append({"setting": st.name, "hinge_width": np.nan, "theta_t": np.nan,
                             "n_evaluations": np.nan, "at_bound": "", "failure": str(c)})
                continue
            rows.append({"setting": st.name, "hinge_width": c.values["hinge_width"],
                         "theta_t": c.theta_t, "n_evaluations": c.n_evaluations,
                         "at_bound": ",".join(c.at_bound), "failure": ""})
            reps.append(assemble(with_width(st, c), solves, self.c.samples,
                                 self.c.path_steps))
        return rows, reps


def _raise(res):
    if isinstance(res, Exception):
        raise res
    return res


def _cal_line(name: str, cal: CalibrationResult, seconds: float) -> str:
    bound = f", on the bound of {', '.join(cal.at_bound)}" if cal.at_bound else ""
    return f"{name}: {cal.n_evaluations} evaluations{bound} ({seconds:.1f} s)"


def _solve_all(config: PaperConfig, solves: Solves, bar: StudyProgress) -> _Plan:
    """Run every solve of the study on ``config.workers`` processes (1: one thread)."""
    if config.workers > 1:
        pool = cf.ProcessPoolExecutor(max_workers=config.workers)
    else:  # one worker thread: the same code path, solves in submission order
        pool = cf.ThreadPoolExecutor(max_workers=1)
    with pool:
        sch = Scheduler(pool, solves, bar)
        plan = _Plan(config, sch, bar)
        plan.start()
        sch.run()
    return plan


def run(config: PaperConfig | None = None, *, progress_position: int = 0) -> PaperResult:
    """Run the reproduction study (writes nothing; :func:`write` turns it into files).

    Parameters
    ----------
    config : PaperConfig, optional
        ``PaperConfig()`` is the full study; ``PaperConfig.smoke_size()`` the test size.
    progress_position : int
        Terminal line of the progress bar (``foldq report`` puts it under the UQ study's).

    Returns
    -------
    PaperResult
    """
    config = config or PaperConfig()
    t_start = time.perf_counter()
    readings, free = swelling_tables()
    solves = Solves(open_store(config.store))
    solves.preload()
    bar = StudyProgress("paper", 0, enabled=config.progress, position=progress_position)
    try:
        bar.label("calibrations, settings, 3D and figures")
        plan = _solve_all(config, solves, bar)
    finally:
        bar.close()
        solves.close()
    closest = dict(plan.cal.values) if plan.cal is not None else dict(CLOSEST_FALLBACK)
    others = [plan.others[i] for i in sorted(plan.others)]
    settings = default_settings(config, closest) + start_settings(others)
    reps = [assemble(s, solves, config.samples, config.path_steps) for s in settings]
    recal_rows, recal_reps = plan.recalibrated_rows(settings, solves)
    reps += recal_reps
    effects = pd.DataFrame([r.to_dict() for r in reps])
    failures = pd.DataFrame(
        [{"setting": r.setting.name, **f} for r in reps for f in r.failures],
        columns=["setting", "case", "E_gel", "reason", "load_fraction"],
    )
    sol3 = pd.DataFrame([solid3d_row(lb, config.solid3d_nz, config.solid3d_z_ratio,
                                     *(solves[p].value() for p in _solid3d_points(lb)),
                                     plan.sol3[lb])
                         for lb in ("target", "sample 2") if config.solid3d])
    grid = sweep_grid(config.sweep_points)
    sweeps = sweeps_frame(grid, [_sweep_angle(solves[Point.of({"h_gel": h[0],
                                                               "h_pdms": h[1]})])
                                 for _, h in grid])
    deformed = {k: _full(solves, p) for k, p in _deformed_points().items()}
    d = reps[0]
    th = table2(d.theta)
    model_a = np.full(5, np.nan)
    model_a[th["sample"].to_numpy() - 1] = th["theta_avg"].to_numpy()
    summary = summary_rows(d, th, free, model_a, plan.cal_h, sol3)
    stats = {**_solve_stats(solves), "solid3d_computed": plan.n3d_computed}
    bar.note(f"{len(reps)} settings, {stats['computed']} solves computed, "
             f"{stats['from_store']} from the run store, {stats['failed']} failed "
             f"(recorded as NaN) ({time.perf_counter() - t_start:.1f} s)")
    timings = {**plan.seconds, "solid3d": {k: v["seconds_3d"] for k, v in plan.sol3.items()},
               "total": time.perf_counter() - t_start}
    prov = provenance(config=jsonable(dataclasses.asdict(config)), seed=config.seed)
    prov.update({
        "git_describe": prov["code_version"],
        "model_version": model_version(),
        "model_defaults": jsonable(defaults()),
        "alpha_table": {"T": list(ALPHA_TABLE_T), "alpha": list(ALPHA_TABLE)},
        "theta_a_reading": {"name": THETA_A_READING, "values": list(THETA_A)},
        "seconds": timings,
        "solves": stats,
        "timing_kind": ("warm" if stats["computed"] + plan.n3d_computed == 0
                        else "cold" if not solves.stored else "partial"),
    })
    return PaperResult(
        summary=summary, readings=readings, free_swelling=free, table2=th,
        theta_a_readings=theta_a_table(d.theta_t, model_a), effects=effects,
        failures=failures, bar=bar_table(effects), calibration_hinge=plan.cal_h,
        calibration=plan.cal, calibration_other=tuple(others),
        recalibrations=pd.DataFrame(recal_rows), solid3d=sol3, sweeps=sweeps,
        provenance=prov, deformed=deformed,
    )


def _sweep_angle(o) -> float:
    if not o.ok and o.error_type != "FoldSolveError":
        raise o.error()
    return o.angle if o.ok else float("nan")


def _full(solves: Solves, p: Point):
    if p not in solves.results:
        raise solves[p].error()
    return solves.results[p]


def _solve_stats(solves: Solves) -> dict:
    """Distinct 2D points of this run: computed, read from the run store, failed."""
    return {"points": len(solves.outcomes), "computed": solves.computed,
            "from_store": len(solves.stored),
            "failed": sum(not o.ok for o in solves.outcomes.values()),
            "solve_seconds": sum(o.seconds for p, o in solves.outcomes.items()
                                 if p not in solves.stored)}

def write(result: PaperResult, out_dir: Path | None = None, figures: bool = True) -> Path:
    """Write the CSV tables, ``summary.json`` and the figures of ``result`` to ``out_dir``.

    Every CSV starts with a ``# provenance:`` line (config, ``git describe``, versions).
    Nothing is computed here (the deformed shapes are solved by :func:`run`).
    """
    from .paper_plots import plot_deformed, plot_thickness

    out = Path(out_dir) if out_dir is not None else default_out("paper")
    out.mkdir(parents=True, exist_ok=True)
    for name, df in result.tables().items():  # atomic, inside out/, cells escaped (studies.io)
        io.write_csv(df, out / f"{name}.csv", root=out, provenance=result.provenance,
                     index=False, float_format="%.6g")
    d = result.to_dict()
    kind = result.provenance.get("timing_kind")  # the other kinds kept from the last summary
    d["timings"] = io.kept_timings(out / "summary.json", None if kind == "partial" else kind, {
        "seconds": result.provenance.get("seconds"), "solves": result.provenance.get("solves"),
        "created": result.provenance.get("created")})
    io.write_json(out / "summary.json", d, root=out, indent=1)
    if figures:
        plot_thickness(result, out / "fold_vs_thickness.png")
        if result.deformed:
            plot_deformed(result.deformed, out / "deformed_target_sample2.png")
    return out


def main(argv: list[str] | None = None) -> int:
    """``python -m foldq.studies.paper``: the full study into ``--out`` (default
    ``./foldq-results/paper``, under the working directory)."""
    import argparse

    from .paths import resolve

    ap = argparse.ArgumentParser(prog="python -m foldq.studies.paper",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--out", help="output folder (default ./foldq-results/paper)")
    ap.add_argument("--store", help="run store of the 2D solves (SQLite file; default none: "
                                    "solves shared within the run only)")
    ap.add_argument("--workers", type=int, default=PaperConfig.workers,
                    help="processes (default %(default)s)")
    ap.add_argument("--smoke", action="store_true", help="the test size (seconds)")
    ap.add_argument("--quiet", action="store_true", help="no progress bar, no stage lines")
    ap.add_argument("-v", "--verbose", action="store_true", help="log at INFO")
    a = ap.parse_args(argv)
    level = logging.INFO if a.verbose else logging.ERROR if a.quiet else logging.WARNING
    logging.basicConfig(level=level, format="%(asctime)s %(name)s %(message)s")
    base = PaperConfig.smoke_size() if a.smoke else PaperConfig()
    cfg = replace(base, workers=a.workers, progress=not a.quiet,
                  store=None if a.store is None else resolve(a.store))
    res = run(cfg)
    where = write(res, None if a.out is None else resolve(a.out))
    if not a.quiet:
        print(f"wrote {where}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
