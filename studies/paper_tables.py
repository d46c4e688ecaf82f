"""Tables of the paper reproduction (:mod:`studies.paper`): the result object, Table 2 with
the reconstructed experimental angles, the ``quantity, paper, foldq, gap`` summary rows, the
bar, the thickness sweeps and the 3D row."""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from foldq.model import FoldSolveError
from foldq.model.materials import SWELLING_READINGS, free_swelling_curve
from foldq.model.materials import swelling_strain as reading_strain

from .calibrate import CalibrationResult
from .data import PAPER, SAMPLES, T_MEASURED, TARGET, THETA_A, THETA_A_READING, THETA_A_READINGS

__all__ = ["BAR", "PaperResult", "Reproduction", "swelling_tables", "table2", "summary_rows",
           "bar_table", "theta_a_table", "sweep_grid", "sweeps_frame", "solid3d_solve",
           "solid3d_row", "solid3d_thickness", "solid3d_record", "solid3d_from_record",
           "H_PDMS_PRINTED"]

#: The bar: tolerance of each row family (deg for angles, - for ratios).
BAR = {"theta_t": 1.0, "sample2": 2.0, "ratio": 0.04}


@dataclass(frozen=True)
class PaperResult:
    """Everything the reproduction computes (tables as DataFrames).

    Attributes
    ----------
    summary : DataFrame
        ``quantity, paper, foldq, gap`` rows for the defaults (see the module docstring).
    readings : DataFrame
        ``reading, swelling_strain, paper``.
    free_swelling : DataFrame
        ``T`` (deg C) and dL/L0 under each reading.
    table2 : DataFrame
        Defaults, per solved sample: angles (deg), ratios with the paper's, the paper's
        theta_a (:data:`THETA_A`), reconstructed theta_exp and the errors (foldq and paper).
    theta_a_readings : DataFrame
        Each reading of the garbled theta_a list with its manufacturing error.
    effects : DataFrame
        One row per setting (:meth:`Reproduction.to_dict`), one change at a time from the
        defaults, then the defensible alternatives with the hinge width re-calibrated.
    failures : DataFrame
        ``setting, case, E_gel, reason, load_fraction`` of every failed solve.
    bar : DataFrame
        ``row, paper, tol, defaults, gap, pass, closest_setting, closest_value, closest_pass,
        closest_defensible, best_defensible_setting, best_defensible_value, reason``.
    calibration_hinge : CalibrationResult
        One-parameter hinge width on theta_t (reproduces ``model.DEFAULT_HINGE_WIDTH``).
    calibration : CalibrationResult or None
        Two-parameter groove calibration (None at smoke size).
    calibration_other : tuple of CalibrationResult
        The same from the other starts.
    recalibrations : DataFrame
        Hinge width re-calibrated per alternative.
    solid3d : DataFrame
        Plane strain, generalised plane strain and 3D angles (target, sample 2), or failures.
    sweeps : DataFrame
        ``kind, h_gel, h_pdms, theta`` (defaults): angle vs h_gel at the target h_pdms and
        at the mean h_pdms of the printed samples, angle vs h_pdms at the target h_gel.
    provenance : dict
    deformed : dict of str to FoldResult
        Solved hinges (target, sample 2) for the deformed-shape figure.
    """

    summary: pd.DataFrame
    readings: pd.DataFrame
    free_swelling: pd.DataFrame
    table2: pd.DataFrame
    theta_a_readings: pd.DataFrame
    effects: pd.DataFrame
    failures: pd.DataFrame
    bar: pd.DataFrame
    calibration_hinge: CalibrationResult
    calibration: CalibrationResult | None
    calibration_other: tuple[CalibrationResult, ...]
    recalibrations: pd.DataFrame
    solid3d: pd.DataFrame
    sweeps: pd.DataFrame
    provenance: dict
    deformed: dict = field(default_factory=dict, repr=False)

    def tables(self) -> dict[str, pd.DataFrame]:
        """Every table, by file stem (what :func:`studies.paper.write` writes)."""
        cals = [("hinge_width_only", self.calibration_hinge), ("two_parameter", self.calibration),
                *[(f"two_parameter_start_{i + 2}", c)
                  for i, c in enumerate(self.calibration_other)]]
        return {
            "summary": self.summary, "bar": self.bar, "effects": self.effects,
            "failures": self.failures, "table2": self.table2,
            "swelling_readings": self.readings, "free_swelling": self.free_swelling,
            "theta_a_readings": self.theta_a_readings, "solid3d": self.solid3d,
            "sweeps": self.sweeps, "recalibrations": self.recalibrations,
            "calibration": pd.concat([c.to_frame().assign(calibration=name)
                                      for name, c in cals if c is not None],
                                     ignore_index=True),
        }

    def to_frame(self) -> pd.DataFrame:
        """The summary rows (``quantity, paper, foldq, gap``)."""
        return self.summary.copy()

    def to_dict(self) -> dict:
        """Summary, bar, effects, calibrations and provenance as plain containers."""
        return {
            "summary": self.summary.to_dict(orient="records"),
            "bar": self.bar.to_dict(orient="records"),
            "effects": self.effects.to_dict(orient="records"),
            "failures": self.failures.to_dict(orient="records"),
            "calibration_hinge": self.calibration_hinge.to_dict(),
            "calibration": None if self.calibration is None else self.calibration.to_dict(),
            "calibration_other": [c.to_dict() for c in self.calibration_other],
            "recalibrations": self.recalibrations.to_dict(orient="records"),
            "solid3d": self.solid3d.to_dict(orient="records"),
            "theta_a_reading": THETA_A_READING,
            "provenance": dict(self.provenance),
        }


@dataclass(frozen=True)
class Reproduction:
    """The paper's rows for one setting.

    Attributes
    ----------
    setting : studies.paper.Setting
    theta_t : float
        Target thickness, average E (deg); NaN if the solve failed.
    theta : pandas.DataFrame
        One row per solved sample: ``sample, h_gel, h_pdms, theta_min, theta_avg, theta_max,
        ratio_min, ratio_max`` (angles in deg, NaN for failed solves).
    failures : tuple of dict
        ``case, E_gel, reason, load_fraction`` of every failed solve.
    seconds : float
        Solve time of the setting's points (s, each point as first solved; a point shared
        with other settings or a calibration counts in each).
    """

    setting: object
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


def theta_a_table(theta_t: float, model_a: np.ndarray) -> pd.DataFrame:
    """Manufacturing error of each reading of the theta_a list (paper's and foldq's theta_t)."""
    rows = []
    for name, vals in THETA_A_READINGS.items():
        v = np.asarray(vals)
        rows.append({
            "reading": name, "used": name == THETA_A_READING,
            **{f"theta_a_{k + 1}": v[k] for k in range(5)},
            "mean": v.mean(),
            "manufacturing_error_paper": (PAPER["theta_t"] - v.mean()) / v.mean(),
            "rms_foldq_minus_paper": float(np.sqrt(np.nanmean((model_a - v) ** 2))),
        })
    return pd.DataFrame(rows)


#: h_pdms (mm) of the second gel-thickness sweep: the mean of the printed samples, so that
#: the samples (h_pdms 0.37-0.49 mm) are compared with a curve near their own PDMS thickness.
H_PDMS_PRINTED = round(float(np.mean([h[1] for h in SAMPLES])), 3)


def sweep_grid(n: int) -> list[tuple[str, tuple[float, float]]]:
    """``(kind, (h_gel, h_pdms))`` of the thickness sweeps (defaults): angle vs h_gel at the
    target h_pdms (kind ``h_gel``) and at the printed samples' mean h_pdms
    (``h_gel@printed``), and vs PDMS thickness at the target h_gel (``h_pdms``)."""
    g = np.linspace(0.45, 1.0, n)
    grid = {"h_gel": [(v, TARGET[1]) for v in g],
            "h_pdms": [(TARGET[0], v) for v in np.linspace(0.3, 0.6, n)],
            "h_gel@printed": [(v, H_PDMS_PRINTED) for v in g]}
    return [(kind, h) for kind, points in grid.items() for h in points]


def sweeps_frame(grid: list, angles: list[float]) -> pd.DataFrame:
    """The sweep table ``kind, h_gel, h_pdms, theta`` (NaN where the solve failed)."""
    return pd.DataFrame([{"kind": kind, "h_gel": h[0], "h_pdms": h[1], "theta": th}
                         for (kind, h), th in zip(grid, angles, strict=True)])


def solid3d_solve(label: str, nz: int, z_ratio: float) -> dict:
    """One 3D solve (defaults, contact on) of ``label`` (``"target"`` or ``"sample 2"``)."""
    from foldq.model.solid3d import solve_fold_3d

    h = solid3d_thickness(label)
    t0 = time.perf_counter()
    try:
        r3 = solve_fold_3d(n_z=nz, z_ratio=z_ratio, h_gel=h[0], h_pdms=h[1])
        row = dict(solid3d=r3.angle_deg, solid3d_mid=r3.angle_mid_deg,
                   solid3d_edge=r3.angle_edge_deg, max_penetration=r3.max_penetration,
                   ndof_3d=r3.ndof, failure="")
    except FoldSolveError as err:
        row = dict(solid3d=np.nan, solid3d_mid=np.nan, solid3d_edge=np.nan,
                   max_penetration=np.nan, ndof_3d=np.nan, failure=str(err))
    row["seconds_3d"] = time.perf_counter() - t0
    return row


_SOLID3D_KEYS = ("solid3d", "solid3d_mid", "solid3d_edge", "max_penetration", "ndof_3d")


def solid3d_record(row: dict) -> dict:
    """Run-store keywords (``RunStore.put``) of a :func:`solid3d_solve` row."""
    if row["failure"]:
        return {"error_type": "FoldSolveError", "error_message": row["failure"],
                "duration": row["seconds_3d"]}
    return {"output": [float(row[k]) for k in _SOLID3D_KEYS], "duration": row["seconds_3d"]}


def solid3d_from_record(rec) -> dict:
    """The :func:`solid3d_solve` row of a stored record (the same numbers and seconds)."""
    if rec.ok:
        row = dict(zip(_SOLID3D_KEYS, rec.output, strict=True), failure="")
        row["ndof_3d"] = int(row["ndof_3d"])
    else:
        row = {**dict.fromkeys(_SOLID3D_KEYS, np.nan), "failure": rec.error_message}
    row["seconds_3d"] = float(rec.duration)
    return row


def solid3d_thickness(label: str) -> tuple[float, float]:
    """(h_gel, h_pdms) of a 3D case."""
    return TARGET if label == "target" else SAMPLES[1]


def solid3d_row(label: str, nz: int, z_ratio: float, plane_strain: float,
                generalized_plane_strain: float, solved: dict) -> dict:
    """The 3D row: the 2D plane-strain and GPS angles beside the 3D solve ``solved``."""
    return {"case": label, "plane_strain": plane_strain,
            "generalized_plane_strain": generalized_plane_strain, "n_z": nz,
            "z_ratio": z_ratio, **solved}


def _row(quantity, paper, foldq):
    def f(x):
        return None if x is None or not np.isfinite(float(x)) else float(x)
    p, q = f(paper), f(foldq)
    return {"quantity": quantity, "paper": p, "foldq": q,
            "gap": None if p is None or q is None else q - p}


def bar_table(effects: pd.DataFrame) -> pd.DataFrame:
    """The bar rows with the closest setting where the defaults miss."""
    e = effects.set_index("setting")
    d = e.loc["defaults"]
    rows = [("theta_t", PAPER["theta_t"], BAR["theta_t"], "theta_t")]
    rows += [(f"sample2_theta_{lv}", PAPER["sample2"][i], BAR["sample2"], f"s2_{lv}")
             for i, lv in enumerate(("min", "avg", "max"))]
    for k in range(1, 6):
        for kind in ("min", "max"):
            col = f"ratio_{kind}[{k}]"
            if col in e.columns:
                rows.append((col, PAPER[f"ratio_{kind}"][k - 1], BAR["ratio"], col))
    # candidates must keep theta_t within its bar (a setting that folds everything more
    # would otherwise "meet" the sample-2 rows by missing the calibration target)
    ok_t = (e["theta_t"] - PAPER["theta_t"]).abs() <= BAR["theta_t"]
    out = []
    for name, paper, tol, col in rows:
        gap = d[col] - paper
        cand = e[ok_t & e[col].notna()]
        err = (cand[col] - paper).abs()
        best = err.idxmin() if len(err) else "defaults"
        defe = cand[cand["defensible"].astype(bool)]
        derr = (defe[col] - paper).abs()
        bestd = derr.idxmin() if len(derr) else "defaults"
        passed = bool(abs(gap) <= tol)
        if passed:
            best = bestd = "defaults"
        if name == "theta_t":
            reason = "met by construction: the default hinge width is calibrated on theta_t"
        elif passed:
            reason = "met by the defaults"
        elif name.startswith("sample2"):
            reason = (
                f"defaults {d[col]:.2f} deg, {abs(gap) - tol:.2f} deg beyond the {tol:g} deg "
                f"bar. With theta_t held at 52, no defensible setting folds sample 2 enough "
                f"(best: {bestd}, {e.loc[bestd, col]:.2f}); {best} gets "
                f"{e.loc[best, col]:.2f} but with {e.loc[best, 'note']}"
            )
        else:
            reason = (
                f"defaults {d[col]:.3f}, {abs(gap) - tol:.3f} beyond the {tol:g} bar: the "
                f"modulus sensitivity of the model at sample {name[-2]} differs from the "
                f"paper's (best defensible with theta_t held: {bestd}, "
                f"{e.loc[bestd, col]:.3f})"
            )
        out.append({
            "row": name, "paper": paper, "tol": tol, "defaults": float(d[col]),
            "gap": float(gap), "pass": passed,
            "closest_setting": best, "closest_value": float(e.loc[best, col]),
            "closest_pass": bool(abs(e.loc[best, col] - paper) <= tol),
            "closest_defensible": bool(e.loc[best, "defensible"]),
            "best_defensible_setting": bestd,
            "best_defensible_value": float(e.loc[bestd, col]),
            "reason": reason,
        })
    return pd.DataFrame(out)



def swelling_tables() -> tuple[pd.DataFrame, pd.DataFrame]:
    """The swelling strain under each reading, and dL/L0 vs T (measured T marked)."""
    readings = pd.DataFrame([
        {"reading": r, "swelling_strain": reading_strain(r),
         "paper": PAPER["swelling_strain"][r]} for r in SWELLING_READINGS
    ])
    T = np.array(sorted(set(np.linspace(45.0, 22.0, 24)) | set(T_MEASURED), reverse=True))
    free = pd.DataFrame({"T": T, **{r: free_swelling_curve(T, r) for r in SWELLING_READINGS}})
    free["measured_T"] = np.isin(np.round(T, 6), np.round(T_MEASURED, 6))
    return readings, free


def table2(theta: pd.DataFrame) -> pd.DataFrame:
    """Table 2 for one setting, with the experimental angles reconstructed from the paper.

    ``theta_exp = theta_a(paper) / (1 + error_avg(paper))``; sample 2 is the measured 48.1.
    """
    th = theta.copy()
    k = th["sample"].to_numpy() - 1
    err = np.asarray(PAPER["error"])
    theta_a = np.asarray(THETA_A)
    th["theta_a_paper"] = theta_a[k]
    th["theta_exp"] = theta_a[k] / (1.0 + err[k, 1])
    th.loc[th["sample"] == 2, "theta_exp"] = PAPER["sample2_exp"]
    th["ratio_min_paper"] = [PAPER["ratio_min"][i] for i in k]
    th["ratio_max_paper"] = [PAPER["ratio_max"][i] for i in k]
    for j, lv in enumerate(("min", "avg", "max")):
        th[f"error_{lv}"] = th[f"theta_{lv}"] / th["theta_exp"] - 1.0
        th[f"error_{lv}_paper"] = err[k, j]
    return th


def summary_rows(d, th: pd.DataFrame, free: pd.DataFrame, model_a: np.ndarray,
                 cal_h: CalibrationResult, sol3: pd.DataFrame) -> pd.DataFrame:
    """The ``quantity, paper, foldq, gap`` rows of the defaults ``d`` (a Reproduction)."""
    rows = [_row(f"swelling_strain[{r}]", PAPER["swelling_strain"][r], reading_strain(r))
            for r in SWELLING_READINGS]
    for _, r in free[free["measured_T"]].iterrows():
        for rd in SWELLING_READINGS:
            rows.append(_row(f"free_swelling[{rd}](T={r['T']:g} C)", None, r[rd]))
    rows.append(_row("theta_t", PAPER["theta_t"], d.theta_t))
    for _, r in th.iterrows():
        rows.append(_row(f"theta_a[{int(r['sample'])}]", r["theta_a_paper"], r["theta_avg"]))
    for lv, i in (("min", 0), ("avg", 1), ("max", 2)):
        rows.append(_row(f"sample2_theta_{lv}", PAPER["sample2"][i],
                         d.sample(2)[f"theta_{lv}"]))
    for _, r in th.iterrows():
        s = int(r["sample"])
        rows.append(_row(f"ratio_min[{s}]", r["ratio_min_paper"], r["ratio_min"]))
        rows.append(_row(f"ratio_max[{s}]", r["ratio_max_paper"], r["ratio_max"]))
    for _, r in th.iterrows():
        s = int(r["sample"])
        for lv in ("min", "avg", "max"):
            rows.append(_row(f"error_{lv}[{s}]", r[f"error_{lv}_paper"], r[f"error_{lv}"]))
    full = bool(np.all(np.isfinite(model_a)))
    if full:
        rows.append(_row("mean_abs_error_avg", PAPER["mean_abs_error_avg"],
                         float(np.mean(np.abs(th["error_avg"])))))
    manuf = (d.theta_t - model_a.mean()) / model_a.mean() if full else None
    rows.append(_row("manufacturing_error", PAPER["manufacturing_error"], manuf))
    rows.append(_row("hinge_width calibrated on theta_t (mm)", None,
                     cal_h.values["hinge_width"]))
    for _, r in sol3.iterrows():
        rows.append(_row(f"solid3d theta[{r['case']}]", None, r["solid3d"]))
    return pd.DataFrame(rows)
