"""What the paper study measures: model settings and their rows.

A :class:`Setting` is the model defaults with some parameters changed (or the temperature-path
formulation); :func:`default_settings` lists the settings of the study (the defaults, then one
change at a time); :func:`setting_points` names the FE points of a setting (the target, then
min / avg / max gel modulus of each sample) and :func:`assemble` turns their solved outcomes
(:class:`studies.paper_solves.Solves`) into the setting's :class:`Reproduction`.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd
from foldq.model.materials import SWELLING_READINGS
from foldq.model.materials import swelling_strain as reading_strain
from foldq.model.path import CoolingPath

from .calibrate import CalibrationConfig, CalibrationResult, calibrate
from .data import E_GEL_COLD as E_COLD
from .data import E_GEL_HOT as E_HOT
from .data import SAMPLES, TARGET
from .paper_solves import MemoAngle, Point, Solves, solve_point
from .paper_tables import Reproduction

__all__ = ["CLOSEST_FALLBACK", "Setting", "default_settings", "setting_points", "assemble",
           "reproduce", "recalibration", "recalibrated", "with_width", "start_settings",
           "to_recalibrate"]

log = logging.getLogger(__name__)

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


_LOW_EPS = ("swelling strain {eps:.3f} is far below every reading of the measured free "
            "swelling (0.69-0.90)")


def default_settings(config, closest: dict) -> list[Setting]:
    """The settings measured: the defaults, then one change at a time from them.

    Parameters
    ----------
    config : studies.paper.PaperConfig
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


def _point(setting: Setting, h, level: int, path_steps: int) -> Point:
    """The point of one angle of ``setting`` at thickness ``h`` and modulus level ``level``."""
    kw = setting.kwargs()
    kw.update(h_gel=h[0], h_pdms=h[1], E_gel=E_COLD[level])
    if not setting.path:
        return Point.of(kw)
    E_hot = E_HOT[level] if setting.hot_rule == "covary" else E_HOT[1]
    return Point.of(kw, CoolingPath(E_gel_hot=E_hot, reading=setting.reading,
                                    n_steps=path_steps))


def setting_points(setting: Setting, samples=(1, 2, 3, 4, 5),
                   path_steps: int = 23) -> list[tuple[str, float, Point]]:
    """``(case, E_gel, point)`` of every angle of ``setting``: the target (average E), then
    min / avg / max E of each sample."""
    cases = [("target", TARGET, 1)] + [(f"sample {k}", SAMPLES[k - 1], lv)
                                       for k in samples for lv in range(3)]
    return [(case, E_COLD[lv], _point(setting, h, lv, path_steps)) for case, h, lv in cases]


def assemble(setting: Setting, solves: Solves, samples=(1, 2, 3, 4, 5),
             path_steps: int = 23) -> Reproduction:
    """The :class:`Reproduction` of ``setting`` from solved points (failures recorded)."""
    failures: list = []
    angles, seconds = [], 0.0
    for case, E, p in setting_points(setting, samples, path_steps):
        o = solves[p]
        seconds += o.seconds
        angles.append(o.angle if o.ok else float("nan"))
        if not o.ok:
            failures.append({"case": case, "E_gel": E, "reason": o.reason,
                             "load_fraction": float(o.load_fraction)})
    rows = []
    for i, k in enumerate(samples):
        h, th = SAMPLES[k - 1], angles[1 + 3 * i: 4 + 3 * i]
        rows.append({
            "sample": k, "h_gel": h[0], "h_pdms": h[1],
            "theta_min": th[0], "theta_avg": th[1], "theta_max": th[2],
            "ratio_min": th[0] / th[1], "ratio_max": th[2] / th[1],
        })
    rep = Reproduction(setting, float(angles[0]), pd.DataFrame(rows), tuple(failures), seconds)
    if failures:  # once per setting, not once per solve
        log.warning("%s: %d of %d solves found no equilibrium (%s); angles set to NaN",
                    setting.name, len(failures), len(angles),
                    ", ".join(f"{f['case']} E={f['E_gel']:g}" for f in failures))
    log.info("%s: theta_t %.2f, s2 %.2f, %d failed (%.1f s of solves)", setting.name,
             rep.theta_t, rep.sample(2)["theta_avg"], len(failures), rep.seconds)
    return rep


def reproduce(setting: Setting, samples=(1, 2, 3, 4, 5), path_steps: int = 23,
              solves: Solves | None = None) -> Reproduction:
    """Solve theta_t and min / avg / max E of ``samples`` for one setting (serially).

    Every solve starts from rest (``FoldModel(warm=None)``): deterministic, and the overlap
    variant can have more than one equilibrium. Failed solves are recorded, not raised.
    Points already in ``solves`` are not solved again.
    """
    solves = solves if solves is not None else Solves()
    for _, _, p in setting_points(setting, samples, path_steps):
        if p not in solves:
            solves.add(p, solve_point(p)[0])
    return assemble(setting, solves, samples, path_steps)


def recalibration(setting: Setting, config):
    """The hinge-width calibration of ``setting`` on theta_t = 52 deg: ``(config, path)``."""
    fixed = {k: v for k, v in setting.params if k != "hinge_width"}
    path = CoolingPath(E_gel_hot=E_HOT[1], reading=setting.reading,
                       n_steps=config.path_steps) if setting.path else None
    return CalibrationConfig.hinge_width_only(**fixed), path


def recalibrated(setting: Setting, config) -> tuple[Setting, CalibrationResult]:
    """``setting`` with its hinge width re-calibrated on theta_t = 52 deg."""
    cc, path = recalibration(setting, config)
    cal = calibrate(cc, model=MemoAngle(path=path))
    return with_width(setting, cal), cal


def with_width(setting: Setting, cal: CalibrationResult) -> Setting:
    w = cal.values["hinge_width"]
    return setting.with_params(f"{setting.name}, hinge re-calibrated ({w:.3f} mm)",
                               hinge_width=w)


def start_settings(others: list[CalibrationResult]) -> list[Setting]:
    """The two-parameter calibration from its other starts, as (non-defensible) settings."""
    return [Setting(
        f"2-parameter calibration from start {tuple(round(x, 4) for x in c.config.start)}",
        tuple(sorted(c.values.items())), defensible=False,
        note=f"ends on the bound of {', '.join(c.at_bound) or 'none'}; swelling strain "
             f"{c.values['swelling_strain']:.3f} outside the measured readings 0.69-0.90",
    ) for c in others]


def to_recalibrate(settings: list[Setting]) -> list[Setting]:
    """The defensible alternatives whose hinge width is re-calibrated."""
    return [st for st in settings[1:] if st.defensible and "hinge_width" not in st.kwargs()]
