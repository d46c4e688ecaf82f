"""Calibration of (at most) two unpublished quantities on the paper's two headline angles.

The targets are theta_t = 52 deg (target thickness, average E) and theta_a(sample 2) = 46 deg
(Fig. 4B) ONLY. Everything else the paper reports (the ten Table 2 ratios, the other samples,
the min/max-E angles of sample 2) is left for validation in :mod:`studies.paper`.

Two calibrations are provided:

``CalibrationConfig()`` (default)
    The two-parameter groove calibration: hinge width (gel length along the strip, 0.5-9.9 mm,
    below half the 10 mm strip width) and the gel's free swelling strain from 45 C to 22 C
    (0.1-1.2) on theta_t = 52 and sample 2 = 46. It ends on the hinge-width bound with a
    swelling strain (about 0.15) five times below every reading of the measured free swelling
    (0.69-0.90): the "closest setting" of :mod:`studies.paper`, not a defensible default.
``CalibrationConfig.hinge_width_only()``
    The one-parameter calibration of the hinge width on theta_t = 52 alone, everything else at
    ``model.defaults()``; it reproduces ``model.DEFAULT_HINGE_WIDTH`` (1.9562 mm).

The rest of the model setting (variant, energy convention, plane strain ...) is
``model.defaults()`` updated with ``CalibrationConfig.fixed``. The solve is a 2x2 root problem
(``scipy.optimize.least_squares`` with bounds, trust-region reflective, finite-difference
Jacobian) from a fixed start: deterministic and reproducible (the fold model is solved from rest
at every evaluation, ``FoldModel(warm=None)``, so the result does not depend on the order of
evaluations).
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass, field

import numpy as np
import pandas as pd
from foldq.model import DEFAULT_HINGE_WIDTH, FoldModel
from scipy.optimize import least_squares

from . import data

__all__ = ["CalibrationConfig", "CalibrationResult", "calibrate", "TARGET", "SAMPLE_2"]

log = logging.getLogger(__name__)

#: Target printed thickness (mm) and the paper's simulated angle there (deg).
TARGET = {"h_gel": data.TARGET[0], "h_pdms": data.TARGET[1], "theta": data.THETA_T}
#: Sample 2 as printed (mm) and the paper's simulated angle with average E (deg).
SAMPLE_2 = {"h_gel": data.SAMPLES[1][0], "h_pdms": data.SAMPLES[1][1],
            "theta": data.SAMPLE2_ANGLES[1]}


@dataclass(frozen=True)
class CalibrationConfig:
    """What is calibrated, from where, with which fixed model setting.

    Attributes
    ----------
    names : tuple of str
        One or two fold parameters to calibrate (default hinge width, mm, and swelling
        strain, -). With one name only theta_t is a target.
    start : tuple of float
        Starting values (same order as ``names``); default the model defaults.
    lower, upper : tuple of float
        Bounds; the hinge width is kept below half the strip width (10 mm) to stay physical.
    fixed : tuple of (str, object) pairs
        Other fold parameters of the setting (default ``("variant", "groove")``, the model
        default, stated explicitly).
    xtol : float
        Tolerance on the parameters (relative).
    """

    names: tuple[str, ...] = ("hinge_width", "swelling_strain")
    start: tuple[float, ...] = (DEFAULT_HINGE_WIDTH, 0.9016)
    lower: tuple[float, ...] = (0.5, 0.1)
    upper: tuple[float, ...] = (9.9, 1.2)
    fixed: tuple[tuple[str, object], ...] = (("variant", "groove"),)
    xtol: float = 1e-6

    @classmethod
    def hinge_width_only(cls, **fixed) -> CalibrationConfig:
        """The one-parameter calibration of the hinge width (mm) on theta_t = 52 deg.

        Parameters
        ----------
        **fixed
            Fold parameters that differ from ``model.defaults()`` (default none: reproduces
            ``model.DEFAULT_HINGE_WIDTH``).
        """
        fx = {"variant": "groove", **fixed}
        return cls(names=("hinge_width",), start=(2.0,), lower=(0.5,), upper=(9.9,),
                   fixed=tuple(sorted(fx.items())))

    def __post_init__(self):
        if not 1 <= len(self.names) <= 2:
            raise ValueError("names: calibrate one or two quantities")
        for f in ("start", "lower", "upper"):
            if len(getattr(self, f)) != len(self.names):
                raise ValueError(f"{f} must have one value per name in names")
        if any(lo >= hi for lo, hi in zip(self.lower, self.upper, strict=True)):
            raise ValueError("lower must be < upper")


@dataclass(frozen=True)
class CalibrationResult:
    """Calibrated values and how well the two targets are met.

    Attributes
    ----------
    values : dict
        Calibrated parameter -> value.
    theta_t, theta_s2 : float
        Model angles (deg) at the calibrated values; targets 52 and 46 (sample 2 is a target
        only for a two-parameter calibration, otherwise just reported).
    residual_deg : tuple of float
        ``(theta_t - 52, theta_s2 - 46)``.
    success : bool
        The targets met to 0.01 deg.
    at_bound : tuple of str
        Calibrated names that ended on a bound (the optimum is outside the bounds).
    n_evaluations : int
        Residual evaluations (each one fold solve per target).
    config : CalibrationConfig
    """

    values: dict
    theta_t: float
    theta_s2: float
    residual_deg: tuple[float, float]
    success: bool
    n_evaluations: int
    config: CalibrationConfig = field(repr=False)
    at_bound: tuple[str, ...] = ()

    def params(self) -> dict:
        """Fold parameters of the calibrated setting (fixed ones plus calibrated values)."""
        return {**dict(self.config.fixed), **self.values}

    def to_dict(self) -> dict:
        return {
            "values": dict(self.values),
            "theta_t": self.theta_t,
            "theta_s2": self.theta_s2,
            "residual_deg": list(self.residual_deg),
            "success": self.success,
            "n_evaluations": self.n_evaluations,
            "at_bound": list(self.at_bound),
            "targets": {"theta_t": TARGET["theta"], "theta_s2": SAMPLE_2["theta"]},
            "config": asdict(self.config),
        }

    def to_frame(self) -> pd.DataFrame:
        rows = [{"quantity": k, "value": v} for k, v in self.values.items()]
        rows += [
            {"quantity": "theta_t", "value": self.theta_t},
            {"quantity": "theta_s2", "value": self.theta_s2},
            {"quantity": "success", "value": float(self.success)},
            {"quantity": "n_evaluations", "value": float(self.n_evaluations)},
        ]
        return pd.DataFrame(rows)


def calibrate(config: CalibrationConfig | None = None, model=None) -> CalibrationResult:
    """Fit ``config.names`` so that theta_t = 52 deg (and theta(sample 2) = 46 deg).

    Only these two angles enter; the Table 2 ratios and samples 1, 3, 4, 5 validate.

    Parameters
    ----------
    config : CalibrationConfig, optional
    model : object with ``angle(**params)``, optional
        Default ``FoldModel(warm=None)`` (solves from rest: order-independent).

    Returns
    -------
    CalibrationResult
    """
    config = config or CalibrationConfig()
    model = model or FoldModel(warm=None)
    fixed = dict(config.fixed)
    n_eval = 0

    two = len(config.names) == 2

    def kwargs(x):
        return {**fixed, **dict(zip(config.names, map(float, x), strict=True))}

    def theta_t(x):
        return model.angle(h_gel=TARGET["h_gel"], h_pdms=TARGET["h_pdms"], **kwargs(x))

    def theta_s2(x):
        return model.angle(h_gel=SAMPLE_2["h_gel"], h_pdms=SAMPLE_2["h_pdms"], **kwargs(x))

    def resid(x):
        nonlocal n_eval
        n_eval += 1
        r = [theta_t(x) - TARGET["theta"]]
        if two:
            r.append(theta_s2(x) - SAMPLE_2["theta"])
        return np.array(r)

    sol = least_squares(
        resid, np.asarray(config.start, float), bounds=(config.lower, config.upper),
        xtol=config.xtol, ftol=1e-10, gtol=1e-10, diff_step=1e-4, method="trf",
    )
    t, s = theta_t(sol.x), theta_s2(sol.x)
    res = (t - TARGET["theta"], s - SAMPLE_2["theta"])
    values = {k: float(v) for k, v in zip(config.names, sol.x, strict=True)}
    span = np.asarray(config.upper) - np.asarray(config.lower)
    at_bound = tuple(
        k for k, v, lo, hi, w in zip(config.names, sol.x, config.lower, config.upper, span,
                                     strict=True)
        if min(v - lo, hi - v) < 1e-4 * w
    )
    ok = bool(abs(res[0]) < 0.01 and (not two or abs(res[1]) < 0.01))
    log.info("calibration %s -> theta_t %.3f, theta_s2 %.3f (%d evaluations)", values, t, s,
             n_eval)
    return CalibrationResult(
        values=values, theta_t=float(t), theta_s2=float(s), residual_deg=res, success=ok,
        n_evaluations=n_eval, config=config, at_bound=at_bound,
    )
