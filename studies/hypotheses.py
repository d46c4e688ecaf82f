"""Model-form study: which hinge cross-section reproduces the paper's thickness sensitivity?

Each hypothesis is a selectable option of the fold model (``variant``, ``bond``,
``bridge_margin``, ``overlap``; see :mod:`model.geometry`). Every variant is calibrated on the
paper's theta_t = 52 deg alone (one unknown, normally the hinge width), or with two geometric
unknowns on theta_t and the paper's sample-2 avg-E angle 46 deg (:mod:`studies.calibrate`), and
then judged on data the calibration did not see: the ten Table-2 ratios and the five measured or
reconstructed experimental angles (:func:`experimental_angles`). A Timoshenko bilayer
(:func:`model.timoshenko_fold_angle`, nominal E and h, its length set by theta_t) is the
reference row.

``run(config) -> HypothesesResult`` computes (never writes); ``write(result, out)`` writes
``hypotheses.csv`` and ``hypotheses.png`` (never computes). :func:`choose_default` applies the
README's rule (written before the validation rows were computed). Run
``python -m foldq.studies.hypotheses [--out DIR]`` (writes ``DIR/paper/``, default
``./foldq-results``; ``make hypotheses`` writes the shipped ``results/paper``).
"""

from __future__ import annotations

import json
import logging
import statistics
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from foldq.model import (
    FoldModel,
    FoldSolveError,
    defaults,
    model_version,
    timoshenko_curvature,
    timoshenko_fold_angle,
)

from . import io as _io
from .calibrate import CalibrationConfig, calibrate
from .data import E_GEL_COLD as E_COLD
from .data import PAPER, SAMPLES, TARGET, THETA_A, theta_exp
from .paper import BAR
from .provenance import provenance

__all__ = [
    "Variant",
    "VARIANTS",
    "HypothesesConfig",
    "HypothesesResult",
    "experimental_angles",
    "choose_default",
    "load",
    "run",
    "write",
]

log = logging.getLogger(__name__)

#: Bar of the mean |error| vs the experimental angles: the paper's own 5.8 %.
ERROR_BAR = PAPER["mean_abs_error_avg"]
#: Relative margin by which a variant must beat the current default (README rule, step 4).
MARGIN = 0.10
#: The variant that is the fold model's default (README: round 2 the rule picked ``field_gel``,
#: not adopted because its fit fails at low swelling strains; with the panel rules it picks
#: ``groove_crown``, adopted: ``panel="crown"`` is the model default).
MODEL_DEFAULT = "groove_crown"
#: Mesh bar (deg): the target and sample 2 on the twice-refined mesh must converge and move by
#: at most this (README rule, step 2b; the default groove moves by 0.2-0.4 deg).
MESH_BAR = 0.5
#: Speed bar (s per solve from rest) and the allowance relative to the groove in the same run.
SPEED_BAR, SPEED_FACTOR = 0.3, 1.5


@dataclass(frozen=True)
class Variant:
    """One hypothesis: fold parameters fixed, one or two calibrated unknowns.

    Attributes
    ----------
    name : str
    description : str
    fixed : tuple of (str, object)
        Fold parameters that differ from ``model.defaults()``.
    unknowns : tuple of str
        Calibrated parameters (one: on theta_t; two: on theta_t and sample 2 = 46 deg).
    start, lower, upper : tuple of float
        Calibration start and bounds, one per unknown (mm).
    beam : bool
        Evaluate with the Timoshenko formula instead of the FE model (reference row).
    """

    name: str
    description: str
    fixed: tuple[tuple[str, object], ...] = ()
    unknowns: tuple[str, ...] = ("hinge_width",)
    start: tuple[float, ...] = (2.0,)
    lower: tuple[float, ...] = (0.5,)
    upper: tuple[float, ...] = (9.9,)
    beam: bool = False

    def __post_init__(self):
        if not 1 <= len(self.unknowns) <= 2:
            raise ValueError(f"unknowns: one or two names, got {self.unknowns!r}")
        for f in ("start", "lower", "upper"):
            if len(getattr(self, f)) != len(self.unknowns):
                raise ValueError(f"{f} must have one value per unknown ({self.unknowns})")


VARIANTS = (
    Variant("beam", "Timoshenko bilayer (plane strain, nominal E, h), length set by theta_t",
            beam=True, lower=(0.1,), upper=(50.0,)),
    Variant("groove", "groove, gel bonded to floor and walls, 0.8 mm panels (round-1 default)",
            (("variant", "groove"), ("bond", "full"), ("gel_model", "thermal"),
             ("panel", "fixed"))),
    Variant("groove_sliding", "groove, gel bonded to the floor, walls frictionless contact",
            (("variant", "groove"), ("bond", "floor"), ("gel_model", "thermal"),
             ("panel", "fixed"))),
    Variant("bridge", "thinned PDMS 0.5 mm longer than the gel each side, free gel ends",
            (("variant", "bridge"), ("bridge_margin", 0.5), ("gel_model", "thermal"),
             ("panel", "fixed"))),
    Variant("field_gel", "groove (bonded), Flory-Rehner field-theory gel (gel_model='field')",
            (("variant", "groove"), ("gel_model", "field"), ("panel", "fixed")), start=(1.5,)),
    Variant("overlap_cap", "over-printed bonded gel cap; hinge width + overhang on theta_t, s2",
            (("variant", "overlap"), ("gel_model", "thermal"), ("panel", "fixed")),
            ("hinge_width", "overlap"), (1.8, 0.25), (0.5, 0.02), (9.9, 2.0)),
    Variant("groove_scaled", "groove, panels printed to scale with h_pdms (panel='scaled')",
            (("variant", "groove"), ("bond", "full"), ("gel_model", "thermal"),
             ("panel", "scaled"))),
    Variant("groove_crown", "groove, walls at gel top - 0.2 mm, the design crown (panel='crown')",
            (("variant", "groove"), ("bond", "full"), ("gel_model", "thermal"),
             ("panel", "crown"))),
    Variant("field_crown", "groove, crown panel, field-theory gel (gel_model='field')",
            (("variant", "groove"), ("bond", "full"), ("gel_model", "field"),
             ("panel", "crown")), start=(1.5,)),
    Variant("groove_flush", "groove, walls raised to the gel top, no gel proud (panel='flush')",
            (("variant", "groove"), ("bond", "full"), ("gel_model", "thermal"),
             ("panel", "flush"))),
)


def experimental_angles() -> np.ndarray:
    """Measured (sample 2) or reconstructed (theta_a / (1 + error_avg)) angles, samples 1-5
    (:func:`studies.data.theta_exp`)."""
    return theta_exp()


@dataclass(frozen=True)
class HypothesesConfig:
    """What the study runs.

    Attributes
    ----------
    variants : tuple of Variant
    current_default : str
        Name of the variant that was the model default when the rule was written (the rule's
        baseline; "groove", the thermal-analogy groove, before this study).
    """

    variants: tuple[Variant, ...] = VARIANTS
    current_default: str = "groove"

    def __post_init__(self):
        names = [v.name for v in self.variants]
        if len(set(names)) != len(names):
            raise ValueError(f"variants: duplicate names in {names}")
        if self.current_default not in names:
            raise ValueError(f"current_default must be one of {names}, "
                             f"got {self.current_default!r}")


class _Beam:
    """``angle(**params)`` of the Timoshenko hinge (plane strain), for calibrate/evaluate."""

    def angle(self, **p) -> float:
        d = {**defaults(), **p}
        return timoshenko_fold_angle(
            h_gel=d["h_gel"], h_pdms=d["h_pdms"], E_gel=d["E_gel"], E_pdms=d["E_pdms"],
            swelling_strain=d["swelling_strain"], hinge_width=d["hinge_width"],
            nu_gel=d["nu_gel"], nu_pdms=d["nu_pdms"],
        )


def _calibrate(v: Variant, model) -> tuple[dict, str]:
    """Calibrated values of ``v`` (or NaNs) and the failure message ('' when fine)."""
    cc = CalibrationConfig(names=v.unknowns, start=v.start, lower=v.lower, upper=v.upper,
                           fixed=v.fixed)
    try:
        cal = calibrate(cc, model=model)
    except (FoldSolveError, ValueError) as err:
        return {k: float("nan") for k in v.unknowns}, f"calibration: {err}"
    msg = "" if cal.success else f"calibration missed targets by {cal.residual_deg}"
    if cal.at_bound:
        msg = (msg + "; " if msg else "") + f"at bound: {','.join(cal.at_bound)}"
    return cal.values, msg


def _solve(model, kw: dict, case: str, failures: list, times: list) -> float:
    t0 = time.perf_counter()
    try:
        a = float(model.angle(**kw))
    except (FoldSolveError, ValueError) as err:
        failures.append(f"{case} E={kw['E_gel']:g}: {getattr(err, 'reason', err)}")
        return float("nan")
    times.append(time.perf_counter() - t0)
    return a


def evaluate(v: Variant) -> dict:
    """Calibrate ``v`` and evaluate every row of the table (one flat dict)."""
    model = _Beam() if v.beam else FoldModel(warm=None)
    t0 = time.perf_counter()
    values, cal_msg = _calibrate(v, model)
    failures: list = [cal_msg] if cal_msg.startswith("calibration:") else []
    times: list = []
    base = {**dict(v.fixed), **values}
    row = {"variant": v.name, "description": v.description, "unknowns": ",".join(v.unknowns),
           "calibrated": json.dumps({k: round(x, 5) for k, x in values.items()}),
           "calibration_note": cal_msg}
    if failures:
        row.update(n_failed=1, failures=failures[0], converged_all=False)
        return row
    row["theta_t"] = _solve(model, {**base, "h_gel": TARGET[0], "h_pdms": TARGET[1],
                                    "E_gel": E_COLD[1]}, "target", failures, times)
    exp = experimental_angles()
    for k, (hg, hp) in enumerate(SAMPLES, start=1):
        th = [_solve(model, {**base, "h_gel": hg, "h_pdms": hp, "E_gel": E}, f"sample {k}",
                     failures, times) for E in E_COLD]
        row[f"theta_a[{k}]"] = th[1]
        row[f"ratio_min[{k}]"] = th[0] / th[1]
        row[f"ratio_max[{k}]"] = th[2] / th[1]
        row[f"error[{k}]"] = th[1] / exp[k - 1] - 1.0
        if k == 2:
            row["s2_min"], row["s2_avg"], row["s2_max"] = th
    row.update(_scores(row))
    if not v.beam:
        row.update(_mesh_check(model, base, (row["theta_t"], row["s2_avg"])))
    row["n_failed"] = len(failures)
    row["failures"] = "; ".join(failures)
    row["converged_all"] = not failures
    row["seconds_per_solve"] = statistics.median(times) if times else float("nan")
    row["seconds_total"] = time.perf_counter() - t0
    log.info("%s: %s theta_t %.2f s2 %.2f mean|err| %.3f V %.2f", v.name, values,
             row["theta_t"], row["s2_avg"], row["mean_abs_error"], row["score"])
    return row


def _mesh_check(model, base: dict, default_mesh: tuple[float, float]) -> dict:
    """The target and sample 2 (avg E) once more on the twice-refined mesh: largest change (deg)
    against their default-mesh angles ``default_mesh`` (already solved by :func:`evaluate`; NaN
    if that solve failed) and how many of the two failed (a crease or other mesh-dependent
    solution)."""
    gaps, failed = [], 0
    for (hg, hp), a1 in zip((TARGET, SAMPLES[1]), default_mesh, strict=True):
        kw = {**base, "h_gel": hg, "h_pdms": hp, "E_gel": E_COLD[1]}
        try:
            a2 = float(model.angle(**kw, refine=2))
        except (FoldSolveError, ValueError):
            failed += 1
            continue
        if np.isfinite(a1):
            gaps.append(abs(a2 - a1))
        else:
            failed += 1
    return {"refine2_gap": max(gaps) if gaps else float("nan"), "refine2_failed": failed}


def _scores(row: dict) -> dict:
    gaps = []
    for k in range(1, 6):
        gaps.append(row[f"ratio_min[{k}]"] - PAPER["ratio_min"][k - 1])
        gaps.append(row[f"ratio_max[{k}]"] - PAPER["ratio_max"][k - 1])
    gaps = np.abs(np.asarray(gaps, dtype=float))
    errs = np.abs(np.asarray([row[f"error[{k}]"] for k in range(1, 6)], dtype=float))
    return {
        "n_ratios_within": int(np.sum(gaps <= BAR["ratio"])),
        "mean_ratio_gap": float(np.mean(gaps)),
        "mean_abs_error": float(np.mean(errs)),
        "score": float(np.mean(gaps) / BAR["ratio"] + np.mean(errs) / ERROR_BAR),
    }


def goal_met(row: pd.Series) -> dict:
    """The issue's goal, item by item, for one row of the table."""
    return {
        "theta_t": bool(abs(row["theta_t"] - PAPER["theta_t"]) <= BAR["theta_t"]),
        "sample2": bool(abs(row["s2_avg"] - PAPER["sample2"][1]) <= BAR["sample2"]),
        "ratios": bool(row["n_ratios_within"] >= 8),
        "error": bool(row["mean_abs_error"] <= ERROR_BAR),
        "converged": bool(row["converged_all"]),
        "speed": bool(row["seconds_per_solve"] <= SPEED_BAR),
    }


def choose_default(frame: pd.DataFrame, current: str, beam: tuple[str, ...] = ("beam",)) -> dict:
    """Apply the README rule to the table; returns ``{"chosen", "reason", "eligible"}``.

    Parameters
    ----------
    frame : pandas.DataFrame
        One row per variant (``run(...).to_frame()``).
    current : str
        The current default variant (the baseline of step 4).
    beam : tuple of str
        Reference rows that are not model options.
    """
    f = frame.set_index("variant")
    if current not in f.index:
        raise ValueError(f"current must be a variant of the table, got {current!r}")
    t_ref = SPEED_FACTOR * float(f.loc[current, "seconds_per_solve"])
    fe = f.drop(index=[b for b in beam if b in f.index])
    ok = fe["converged_all"].astype(bool) & (
        (fe["seconds_per_solve"] <= SPEED_BAR) | (fe["seconds_per_solve"] <= t_ref))
    if "refine2_gap" in fe:  # step 2b (added in round 2, session 3; see the README)
        ok &= (fe["refine2_failed"] == 0) & (fe["refine2_gap"] <= MESH_BAR)
    cands = eligible = fe[ok]
    if cands.empty:
        return {"chosen": current, "reason": "no eligible variant", "eligible": []}
    best = cands["score"].idxmin()
    v_cur = float(f.loc[current, "score"]) if current in eligible.index else np.inf
    v_best = float(cands.loc[best, "score"])
    theta_ok = abs(float(cands.loc[best, "theta_t"]) - PAPER["theta_t"]) <= BAR["theta_t"]
    if best != current and theta_ok and v_best < v_cur - MARGIN * v_cur:
        reason = (f"{best}: V = {v_best:.2f} < {current}'s {v_cur:.2f} by more than "
                  f"{MARGIN:.0%}")
        chosen = best
    else:
        reason = (f"keep {current} (V = {v_cur:.2f}); best {best} V = {v_best:.2f} does not "
                  f"beat it by more than {MARGIN:.0%} with theta_t within 1 deg")
        chosen = current
    return {"chosen": chosen, "reason": reason, "eligible": list(eligible.index)}


@dataclass(frozen=True)
class HypothesesResult:
    """The model-form table and the default it implies.

    Attributes
    ----------
    rows : tuple of dict
        One flat row per variant (see :func:`evaluate`).
    choice : dict
        :func:`choose_default` on the table.
    config : HypothesesConfig
    """

    rows: tuple[dict, ...]
    choice: dict
    config: HypothesesConfig = field(repr=False)
    end_loss: pd.DataFrame | None = field(default=None, repr=False)

    def to_frame(self) -> pd.DataFrame:
        """One row per variant, with the goal checks and the chosen default marked."""
        df = pd.DataFrame(list(self.rows))
        goals = pd.DataFrame([goal_met(r) if "theta_t" in r and np.isfinite(r["theta_t"])
                              else {} for _, r in df.iterrows()])
        df = pd.concat([df, goals.add_prefix("goal_")], axis=1)
        df["chosen_default"] = df["variant"] == self.choice["chosen"]
        return df


def run(config: HypothesesConfig | None = None) -> HypothesesResult:
    """Calibrate and evaluate every variant (serial; nothing is written)."""
    config = config or HypothesesConfig()
    rows = tuple(evaluate(v) for v in config.variants)
    frame = pd.DataFrame(list(rows))
    choice = choose_default(frame, config.current_default)
    return HypothesesResult(rows=rows, choice=choice, config=config, end_loss=end_losses())


#: Cases of :func:`end_losses`: name, (h_gel, h_pdms), fold parameters.
END_LOSS_CASES = (
    ("target, fixed panel", TARGET, {"panel": "fixed"}),
    ("sample 2, fixed panel", SAMPLES[1], {"panel": "fixed"}),
    ("sample 2 gel on the target's PDMS, fixed panel", (SAMPLES[1][0], TARGET[1]),
     {"panel": "fixed"}),
    ("sample 2, walls at the gel top (flush)", SAMPLES[1], {"panel": "flush"}),
    ("sample 2, crown panel", SAMPLES[1], {"panel": "crown"}),
)


def end_losses(widths: tuple[float, float] = (2.0, 4.0)) -> pd.DataFrame:
    """The angle's decomposition angle = slope (w - loss) in the hinge width w (from rest, avg E).

    Two widths give the slope (deg/mm: the bilayer's curvature) and the loss (mm of hinge length
    the end zones take); ``beam_ratio`` is the Timoshenko curvature relative to the target's,
    to set against ``slope`` relative to the first row's. Needs no validation data.
    """
    fm, d = FoldModel(warm=None), defaults()

    def beam(h_gel: float, h_pdms: float) -> float:  # at the solves' default moduli and strain
        return timoshenko_curvature(h_gel, h_pdms, d["E_gel"], d["E_pdms"], d["swelling_strain"])

    rows = []
    for name, (hg, hp), kw in END_LOSS_CASES:
        a1, a2 = (fm.angle(h_gel=hg, h_pdms=hp, hinge_width=w, **kw) for w in widths)
        slope = (a2 - a1) / (widths[1] - widths[0])
        rows.append({"case": name, "h_gel": hg, "h_pdms": hp, **kw,
                     f"angle_w{widths[0]:g}": a1, f"angle_w{widths[1]:g}": a2,
                     "slope_deg_per_mm": slope, "loss_mm": widths[0] - a1 / slope,
                     "beam_ratio": beam(hg, hp) / beam(*TARGET)})
    df = pd.DataFrame(rows)
    df["slope_ratio"] = df["slope_deg_per_mm"] / df["slope_deg_per_mm"].iloc[0]
    return df


def plot(result: HypothesesResult, path) -> None:
    """Angle vs sample: experiment, the paper's Abaqus, the beam and every variant.

    ``path`` is a file name (written atomically) or a binary file object (PNG written to it).
    """
    from matplotlib.figure import Figure

    df = result.to_frame()
    k = np.arange(1, 6)
    fig = Figure(figsize=(9, 4.2))
    ax = fig.add_subplot()
    ax.plot(k, experimental_angles(), "ks", ms=8, label="experiment (s2 measured)")
    ax.plot(k, THETA_A, "k--", marker="o", mfc="none", label="paper (Abaqus)")
    for _, r in df.iterrows():
        y = [r.get(f"theta_a[{i}]", np.nan) for i in k]
        style = "-" if r["variant"] != "beam" else ":"
        lw = 2.5 if r["chosen_default"] else 1.2
        tag = " (rule's pick)" if r["chosen_default"] else ""
        if r["variant"] == MODEL_DEFAULT:
            tag += " (model default)"
        ax.plot(k, y, style, marker=".", lw=lw, label=f"{r['variant']}{tag}")
    ax.set_xticks(k)
    ax.set_xlabel("printed sample")
    ax.set_ylabel("fold angle, avg E (deg)")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    _io.save_figure(fig, path, dpi=120)


def load(path: Path) -> HypothesesResult:
    """A written ``hypotheses.csv`` read back (for re-plotting without solving)."""
    df = _io.read_csv(path)
    drop = [c for c in df.columns if c.startswith("goal_")] + ["chosen_default", "choice_reason"]
    rows = tuple(r.to_dict() for _, r in df.drop(columns=drop).iterrows())
    chosen = df.loc[df["chosen_default"].astype(bool), "variant"]
    choice = {"chosen": str(chosen.iloc[0]) if len(chosen) else "",
              "reason": str(df["choice_reason"].iloc[0]), "eligible": []}
    return HypothesesResult(rows=rows, choice=choice, config=HypothesesConfig())


def write(result: HypothesesResult, out: Path, figure: bool = True) -> Path:
    """Write ``hypotheses.csv`` (and ``hypotheses.png``) into ``out``; returns the csv path."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "hypotheses.csv"
    df = result.to_frame()
    df["choice_reason"] = result.choice["reason"]
    prov = provenance(config={"variants": [v.name for v in result.config.variants],
                              "current_default": result.config.current_default})
    prov.update(model_version=model_version(), model_default=MODEL_DEFAULT)
    _io.write_csv(df, path, provenance=prov, index=False, float_format="%.6g")
    if result.end_loss is not None:
        _io.write_csv(result.end_loss, out / "end_loss.csv", provenance=prov, index=False,
                      float_format="%.6g")
    if figure:
        plot(result, out / "hypotheses.png")
    return path


def main(argv: list[str] | None = None) -> None:  # pragma: no cover - command line
    from .paths import main_out

    out = main_out(__doc__.splitlines()[0], "paper", argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    res = run()
    print(write(res, out))
    cols = ["variant", "calibrated", "theta_t", "s2_avg", "n_ratios_within", "mean_abs_error",
            "score", "n_failed", "seconds_per_solve"]
    print(res.to_frame()[cols].to_string())
    print(res.choice)


if __name__ == "__main__":  # pragma: no cover
    main()
