"""Reproduction of the simulations of Zhao et al., Soft Matter 2022, 18, 8771, side by side.

``run(config) -> PaperResult`` evaluates the fold model at its defaults (``model.defaults()``:
groove hinge with gel-panel contact, secant swelling strain 0.9016, energy per swollen volume,
hyperelastic, plane strain, hinge width calibrated on theta_t = 52 deg alone) and reports, as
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

Run ``python -m studies.paper`` for the full study; it writes ``results/paper/``.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import json
import logging
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd
from foldq.model import FoldModel, FoldSolveError, defaults, model_version
from foldq.model.materials import ALPHA_TABLE, ALPHA_TABLE_T, SWELLING_READINGS
from foldq.model.materials import swelling_strain as reading_strain
from foldq.model.path import CoolingPath, PathModel

from . import io
from .calibrate import CalibrationConfig, CalibrationResult, calibrate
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
from .paper_tables import (
    BAR,
    PaperResult,
    bar_table,
    solid3d_row,
    summary_rows,
    sweeps_table,
    swelling_tables,
    table2,
    theta_a_table,
)
from .paths import default_out
from .provenance import provenance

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
    "reproduce",
    "run",
    "write",
]

log = logging.getLogger(__name__)

#: Printed samples, target, moduli, temperatures and the paper's numbers: :mod:`studies.data`.
E_COLD = E_GEL_COLD
E_HOT = E_GEL_HOT


#: The closest setting found by the two-parameter groove calibration (used when the
#: calibration is not run, e.g. at smoke size): hinge width on its 9.9 mm bound.
CLOSEST_FALLBACK = (("hinge_width", 9.9), ("swelling_strain", 0.153))


@dataclass(frozen=True)
class Setting:
    """One model setting of the reproduction: the defaults with some parameters changed.

    Attributes
    ----------
    name : str
    params : tuple of (str, object)
        Fold parameters (``model.defaults()`` keys) that differ from the defaults.
    path : bool
        Temperature-path (incremental) elasticity instead of hyperelasticity.
    hot_rule : {"covary", "fixed"}
        Path only: the 45 C modulus used with min / max E at 22 C: ``"covary"`` takes Table 1's
        min / max at 45 C too (230 / 418 kPa), ``"fixed"`` keeps 324 kPa.
    reading : str
        Path only: shape of the free-swelling curve along the path (scaled to the setting's
        swelling strain).
    defensible : bool
        Whether the setting is a physically defensible reading of the paper (False for
        settings whose swelling strain contradicts the measured free swelling).
    note : str
        Why the setting is (not) defensible.
    """

    name: str
    params: tuple[tuple[str, object], ...] = ()
    path: bool = False
    hot_rule: str = "covary"
    reading: str = "secant"
    defensible: bool = True
    note: str = ""

    def __post_init__(self):
        if self.hot_rule not in ("covary", "fixed"):
            raise ValueError(f"hot_rule must be 'covary' or 'fixed', got {self.hot_rule!r}")
        if self.reading not in SWELLING_READINGS:
            raise ValueError(f"reading must be one of {SWELLING_READINGS}, got {self.reading!r}")

    def kwargs(self) -> dict:
        """Fold parameters that differ from the defaults."""
        return dict(self.params)

    def with_params(self, name: str, **params) -> Setting:
        """A copy named ``name`` with ``params`` changed too."""
        d = self.kwargs()
        d.update(params)
        return replace(self, name=name, params=tuple(sorted(d.items())))

    def noted(self, note: str) -> Setting:
        """A copy with ``note`` (why the setting is measured / defensible)."""
        return replace(self, note=note)

    def on_path(self, rule: str) -> Setting:
        """A copy with temperature-path elasticity and 45 C-modulus rule ``rule``."""
        return replace(self, path=True, hot_rule=rule,
                       note=f"temperature-path elasticity, E(45 C) {rule}")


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

    @classmethod
    def smoke_size(cls) -> PaperConfig:
        """The smoke configuration used by the tests (< 60 s)."""
        return cls(
            smoke=True, samples=(2, 5), hinge_widths=(), path_steps=6, sweep_points=3,
            solid3d=False, calibrate_closest=False, calibration_starts=(), recalibrate=False,
            calibration_hinge=replace(CalibrationConfig.hinge_width_only(), xtol=1e-6),
            workers=1,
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


_LOW_EPS = ("swelling strain {eps:.3f} is far below every reading of the measured free "
            "swelling (0.69-0.90)")


def default_settings(config: PaperConfig, closest: dict) -> list[Setting]:
    """The settings measured: the defaults, then one change at a time from them.

    Parameters
    ----------
    config : PaperConfig
    closest : dict
        Parameters of the two-parameter groove calibration (hinge width, swelling strain).
    """
    base = Setting("defaults", note="groove, contact, secant 0.9016, swollen volume, "
                   "hyperelastic, plane strain, hinge calibrated on theta_t")
    eps = {r: reading_strain(r) for r in SWELLING_READINGS}
    cl_eps = float(closest.get("swelling_strain", np.nan))
    s = [
        base,
        base.with_params("variant overlap", variant="overlap")
        .noted("over-printed gel cap bonded to the panels (creases)"),
        base.with_params("path (45 C E covary 230/324/418)").on_path("covary"),
        Setting("closest: 2-parameter groove calibration", tuple(sorted(closest.items())),
                defensible=False, note=_LOW_EPS.format(eps=cl_eps)),
    ]
    if config.smoke:
        return s
    s += [
        *[base.with_params(f"hinge width {w:g} mm", hinge_width=w)
          .noted("hinge width not published") for w in config.hinge_widths],
        base.with_params("integrated reading", swelling_strain=eps["integrated"])
        .noted(f"swelling strain {eps['integrated']:.4f}"),
        base.with_params("table reading", swelling_strain=eps["table"])
        .noted(f"swelling strain {eps['table']:.4f}"),
        base.with_params("energy per reference volume", energy="reference")
        .noted("energy density per unswollen volume"),
        base.with_params("generalised plane strain", generalized_plane_strain=True)
        .noted("uniform out-of-plane stretch, zero resultant (10 mm wide strip)"),
        base.with_params("path (45 C E fixed 324)").on_path("fixed"),
        Setting("clue: groove 6 mm, strain 0.3", (("hinge_width", 6.0),
                                                  ("swelling_strain", 0.3)),
                defensible=False, note=_LOW_EPS.format(eps=0.3)),
    ]
    return s


@dataclass(frozen=True)
class Reproduction:
    """The paper's rows for one setting.

    Attributes
    ----------
    setting : Setting
    theta_t : float
        Target thickness, average E (deg); NaN if the solve failed.
    theta : pandas.DataFrame
        One row per solved sample: ``sample, h_gel, h_pdms, theta_min, theta_avg, theta_max,
        ratio_min, ratio_max`` (angles in deg, NaN for failed solves).
    failures : tuple of dict
        ``case, E_gel, reason, load_fraction`` of every failed solve.
    seconds : float
        Wall time of the setting (s).
    """

    setting: Setting
    theta_t: float
    theta: pd.DataFrame = field(repr=False)
    failures: tuple[dict, ...]
    seconds: float

    def sample(self, k: int) -> pd.Series:
        """Row of sample ``k`` (1-based)."""
        return self.theta.set_index("sample").loc[k]

    def ratio_gaps(self) -> dict:
        """``ratio_min[k]``, ``ratio_max[k]`` minus the paper's, per solved sample."""
        out = {}
        for _, r in self.theta.iterrows():
            k = int(r["sample"])
            out[f"ratio_min[{k}]"] = r["ratio_min"] - PAPER["ratio_min"][k - 1]
            out[f"ratio_max[{k}]"] = r["ratio_max"] - PAPER["ratio_max"][k - 1]
        return out

    def to_dict(self) -> dict:
        """One flat row: theta_t, sample 2 min/avg/max, the ratios, worst ratio gap, failures."""
        s2 = self.sample(2)
        gaps = np.array(list(self.ratio_gaps().values()), dtype=float)
        row = {
            "setting": self.setting.name,
            "defensible": self.setting.defensible,
            "theta_t": self.theta_t,
            "s2_min": s2["theta_min"],
            "s2_avg": s2["theta_avg"],
            "s2_max": s2["theta_max"],
        }
        for _, r in self.theta.iterrows():
            k = int(r["sample"])
            row[f"theta_a[{k}]"] = r["theta_avg"]
        for _, r in self.theta.iterrows():
            k = int(r["sample"])
            row[f"ratio_min[{k}]"] = r["ratio_min"]
            row[f"ratio_max[{k}]"] = r["ratio_max"]
        finite = gaps[np.isfinite(gaps)]
        row["max_ratio_gap"] = float(np.max(np.abs(finite))) if finite.size else np.nan
        row["n_failed"] = len(self.failures)
        row["failures"] = "; ".join(
            f"{f['case']} E={f['E_gel']:g}: {f['reason']}" for f in self.failures
        )
        row["seconds"] = self.seconds
        row["params"] = json.dumps(dict(self.setting.params))
        row["path"] = self.setting.path
        row["note"] = self.setting.note
        return row

    def to_frame(self) -> pd.DataFrame:
        """The per-sample angles and ratios."""
        return self.theta.copy()


def _angle(setting: Setting, fm: FoldModel, pm: PathModel, path_steps: int, h, level: int,
           case: str, failures: list) -> float:
    """One angle (deg); NaN, with the failure recorded in ``failures``, when it fails."""
    kw = setting.kwargs()
    kw.update(h_gel=h[0], h_pdms=h[1], E_gel=E_COLD[level])
    try:
        if not setting.path:
            return fm.angle(**kw)
        E_hot = E_HOT[level] if setting.hot_rule == "covary" else E_HOT[1]
        path = CoolingPath(E_gel_hot=E_hot, reading=setting.reading, n_steps=path_steps)
        return pm.angle(path, **kw)
    except (FoldSolveError, ValueError) as err:
        reason = getattr(err, "reason", str(err))
        lf = getattr(err, "load_fraction", np.nan)
        failures.append({"case": case, "E_gel": E_COLD[level], "reason": str(reason),
                         "load_fraction": float(lf)})
        log.warning("%s: no equilibrium for %s (%s); angle set to NaN", setting.name, kw, err)
        return float("nan")


def reproduce(setting: Setting, samples=(1, 2, 3, 4, 5), path_steps: int = 23) -> Reproduction:
    """Solve theta_t and min / avg / max E of ``samples`` for one setting.

    Every solve starts from rest (``FoldModel(warm=None)``): deterministic, and the overlap
    variant can have more than one equilibrium. Failed solves are recorded, not raised.
    """
    t0 = time.perf_counter()
    fm, pm = FoldModel(warm=None), PathModel()
    failures: list = []
    theta_t = _angle(setting, fm, pm, path_steps, TARGET, 1, "target", failures)
    rows = []
    for k in samples:
        h = SAMPLES[k - 1]
        th = [_angle(setting, fm, pm, path_steps, h, lv, f"sample {k}", failures)
              for lv in range(3)]
        rows.append({
            "sample": k, "h_gel": h[0], "h_pdms": h[1],
            "theta_min": th[0], "theta_avg": th[1], "theta_max": th[2],
            "ratio_min": th[0] / th[1], "ratio_max": th[2] / th[1],
        })
    rep = Reproduction(setting, float(theta_t), pd.DataFrame(rows), tuple(failures),
                       time.perf_counter() - t0)
    log.info("%s: theta_t %.2f, s2 %.2f, %d failed (%.1f s)", setting.name, theta_t,
             rep.sample(2)["theta_avg"], len(failures), rep.seconds)
    return rep


class _PathAngle:
    """``angle(**params)`` of the path model, for the calibration (average E path)."""

    def __init__(self, setting: Setting, path_steps: int):
        self.setting, self.steps, self.pm = setting, path_steps, PathModel()

    def angle(self, **params) -> float:
        path = CoolingPath(E_gel_hot=E_HOT[1], reading=self.setting.reading, n_steps=self.steps)
        return self.pm.angle(path, **params)


def recalibrated(setting: Setting, config: PaperConfig) -> tuple[Setting, CalibrationResult]:
    """``setting`` with its hinge width re-calibrated on theta_t = 52 deg."""
    fixed = {k: v for k, v in setting.params if k != "hinge_width"}
    cc = CalibrationConfig.hinge_width_only(**fixed)
    model = _PathAngle(setting, config.path_steps) if setting.path else None
    cal = calibrate(cc, model=model)
    w = cal.values["hinge_width"]
    new = setting.with_params(f"{setting.name}, hinge re-calibrated ({w:.3f} mm)",
                              hinge_width=w)
    return new, cal


def _recalibrated_row(setting: Setting, config: PaperConfig):
    """Task: re-calibrate the hinge width of ``setting`` and reproduce it (or record why not)."""
    try:
        new, c = recalibrated(setting, config)
    except (FoldSolveError, ValueError) as err:
        return {"setting": setting.name, "hinge_width": np.nan, "theta_t": np.nan,
                "n_evaluations": np.nan, "at_bound": "", "failure": str(err)}, None
    row = {"setting": setting.name, "hinge_width": c.values["hinge_width"],
           "theta_t": c.theta_t, "n_evaluations": c.n_evaluations,
           "at_bound": ",".join(c.at_bound), "failure": ""}
    return row, reproduce(new, config.samples, config.path_steps)


def _reproduce_task(setting: Setting, config: PaperConfig) -> Reproduction:
    return reproduce(setting, config.samples, config.path_steps)


def run(config: PaperConfig | None = None) -> PaperResult:
    """Run the reproduction study (writes nothing; :func:`write` turns it into files).

    Parameters
    ----------
    config : PaperConfig, optional
        ``PaperConfig()`` is the full study; ``PaperConfig.smoke_size()`` the test size.

    Returns
    -------
    PaperResult
    """
    config = config or PaperConfig()
    t_start = time.perf_counter()
    timings: dict[str, float] = {}
    readings, free = swelling_tables()
    if config.workers > 1:
        pool = cf.ProcessPoolExecutor(max_workers=config.workers)
    else:  # one worker thread: the same code path, solves in submission order
        pool = cf.ThreadPoolExecutor(max_workers=1)
    with pool:
        # the 3D solves are the longest tasks: queue them first
        fut3d = ([pool.submit(solid3d_row, c, config.solid3d_nz, config.solid3d_z_ratio)
                  for c in ("target", "sample 2")] if config.solid3d else [])
        t0 = time.perf_counter()
        cal_h, cal, others = _calibrations(pool, config)
        timings["calibration"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        closest = dict(cal.values) if cal is not None else dict(CLOSEST_FALLBACK)
        settings = default_settings(config, closest) + _start_settings(others)
        reps, recal_rows = _reproductions(pool, settings, config)
        timings["settings_and_recalibrated"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        fut_sw = pool.submit(sweeps_table, config.sweep_points)
        fut_def = pool.submit(_deformed)
        sweeps, deformed = fut_sw.result(), fut_def.result()
        timings["sweeps_and_shapes"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        sol3 = pd.DataFrame([f.result() for f in fut3d])
        timings["solid3d_wait"] = time.perf_counter() - t0
    effects = pd.DataFrame([r.to_dict() for r in reps])
    failures = pd.DataFrame(
        [{"setting": r.setting.name, **f} for r in reps for f in r.failures],
        columns=["setting", "case", "E_gel", "reason", "load_fraction"],
    )
    d = reps[0]
    th = table2(d.theta)
    model_a = np.full(5, np.nan)
    model_a[th["sample"].to_numpy() - 1] = th["theta_avg"].to_numpy()
    summary = summary_rows(d, th, free, model_a, cal_h, sol3)
    timings["total"] = time.perf_counter() - t_start
    prov = provenance(config=jsonable(dataclasses.asdict(config)), seed=config.seed)
    prov.update({
        "git_describe": prov["code_version"],
        "model_version": model_version(),
        "model_defaults": jsonable(defaults()),
        "alpha_table": {"T": list(ALPHA_TABLE_T), "alpha": list(ALPHA_TABLE)},
        "theta_a_reading": {"name": THETA_A_READING, "values": list(THETA_A)},
        "seconds": timings,
    })
    return PaperResult(
        summary=summary, readings=readings, free_swelling=free, table2=th,
        theta_a_readings=theta_a_table(d.theta_t, model_a), effects=effects,
        failures=failures, bar=bar_table(effects), calibration_hinge=cal_h, calibration=cal,
        calibration_other=tuple(others), recalibrations=pd.DataFrame(recal_rows),
        solid3d=sol3, sweeps=sweeps, provenance=prov, deformed=deformed,
    )


def _calibrations(pool, config: PaperConfig):
    """Hinge width alone (the default) and the two-parameter groove calibration(s)."""
    fut_cal = pool.submit(calibrate, config.calibration) if config.calibrate_closest else None
    fut_oth = [pool.submit(calibrate, replace(config.calibration, start=tuple(st)))
               for st in config.calibration_starts] if config.calibrate_closest else []
    cal_h = calibrate(config.calibration_hinge)
    cal = fut_cal.result() if fut_cal is not None else None
    return cal_h, cal, [f.result() for f in fut_oth]


def _start_settings(others: list[CalibrationResult]) -> list[Setting]:
    """The two-parameter calibration from its other starts, as (non-defensible) settings."""
    return [Setting(
        f"2-parameter calibration from start {tuple(round(x, 4) for x in c.config.start)}",
        tuple(sorted(c.values.items())), defensible=False,
        note=f"ends on the bound of {', '.join(c.at_bound) or 'none'}; swelling strain "
             f"{c.values['swelling_strain']:.3f} outside the measured readings 0.69-0.90",
    ) for c in others]


def _reproductions(pool, settings: list[Setting], config: PaperConfig):
    """Every setting, then the defensible ones with the hinge width re-calibrated."""
    fut_rep = [pool.submit(_reproduce_task, st, config) for st in settings]
    fut_rec = []
    if config.recalibrate:
        fut_rec = [pool.submit(_recalibrated_row, st, config) for st in settings[1:]
                   if st.defensible and "hinge_width" not in st.kwargs()]
    reps = [f.result() for f in fut_rep]
    recal_rows = []
    for f in fut_rec:
        row, rep = f.result()
        recal_rows.append(row)
        if rep is not None:
            reps.append(rep)
    return reps, recal_rows


def _deformed() -> dict:
    """Solved hinges for the deformed-shape figure (from rest: the branch of the tables)."""
    solve_fold = FoldModel(warm=None).solve
    return {"target": solve_fold(h_gel=TARGET[0], h_pdms=TARGET[1]),
            "sample 2": solve_fold(h_gel=SAMPLES[1][0], h_pdms=SAMPLES[1][1])}


def write(result: PaperResult, out_dir: Path | None = None, figures: bool = True) -> Path:
    """Write the CSV tables, ``summary.json`` and the figures of ``result`` to ``out_dir``.

    Every CSV starts with a ``# provenance:`` line (config, ``git describe``, versions).
    Nothing is computed here (the deformed shapes are solved by :func:`run`).
    """
    from .paper_plots import plot_deformed, plot_thickness

    out = Path(out_dir) if out_dir is not None else default_out("paper")
    out.mkdir(parents=True, exist_ok=True)
    prov = io.dumps_json(result.provenance, indent=None)
    for name, df in result.tables().items():  # atomic, inside out/, cells escaped (studies.io)
        text = io.escape_frame(df).to_csv(index=False, float_format="%.6g")
        io.write_text(out / f"{name}.csv", f"# provenance: {prov}\n{text}", root=out)
    io.write_json(out / "summary.json", result.to_dict(), root=out, indent=1)
    if figures:
        plot_thickness(result, out / "fold_vs_thickness.png")
        if result.deformed:
            plot_deformed(result.deformed, out / "deformed_target_sample2.png")
    return out


if __name__ == "__main__":
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
    res = run(PaperConfig())
    where = write(res)
    log.info("wrote %s\n%s", where, res.summary.to_string())
