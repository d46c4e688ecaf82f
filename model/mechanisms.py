"""Physical model extensions (candidate causes of model discrepancy).

Each mechanism adds one physical parameter to the fold model and has a *null* value at which it
reduces to the baseline. :func:`mechanism_params` turns a sample's parameters and a mechanism
value into the keyword arguments of :meth:`model.FoldModel.solve`.

Mechanisms
----------
``gel_modulus_scale`` (c, null 1)
    The tensile-test modulus is biased: ``E_eff = c E_gel``.
``swelling_scale`` (c, null 1)
    The free-swelling calibration is biased: ``eps_eff = c eps``.
``hinge_spread`` (k, null 0)
    The printed hinge widens with the printed gel thickness (over-extrusion):
    ``w = w0 (1 + k (h_gel - 0.6) / 0.6)``.
``gel_thickness_bias`` (b mm, null 0)
    The measured gel thickness is off by a constant: ``h_true = h_meas + b``.
``crosslink_gradient`` (1/delta in 1/mm, null 0)
    UV light attenuates through the gel, so the modulus decays with depth ``d`` from the top
    surface, ``E(d) = E_top exp(-d / delta)``, normalised so that a 0.6 mm tensile specimen
    has the measured mean modulus: ``E_top = E_mean t / (delta (1 - exp(-t / delta)))``,
    ``t = 0.6 mm``.
``pdms_swelling`` (eps_pdms, null 0)
    The PDMS is not inert and swells with its own linear strain.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .params import defaults

__all__ = ["Mechanism", "MECHANISMS", "mechanism_params", "gradient_modulus"]

#: Thickness of the tensile specimens the gel modulus was measured on (mm; paper, Methods).
TENSILE_THICKNESS = 0.6
#: Target gel thickness (mm) about which ``hinge_spread`` is defined.
TARGET_H_GEL = 0.6


@dataclass(frozen=True)
class Mechanism:
    """A one-parameter extension of the fold model.

    Attributes
    ----------
    name : str
    param : str
        Name of its parameter.
    null : float
        Value at which the model is the baseline.
    bounds : tuple of float
        Physically admissible range searched by fits.
    unit : str
    story : str
        One-line physical explanation.
    """

    name: str
    param: str
    null: float
    bounds: tuple[float, float]
    unit: str
    story: str


MECHANISMS: dict[str, Mechanism] = {
    m.name: m
    for m in (
        Mechanism("gel_modulus_scale", "c_E", 1.0, (0.3, 3.0), "-",
                  "the tensile-test gel modulus is biased: E_eff = c E"),
        Mechanism("swelling_scale", "c_eps", 1.0, (0.5, 1.5), "-",
                  "the free-swelling calibration is biased: eps_eff = c eps"),
        Mechanism("hinge_spread", "k", 0.0, (-0.8, 2.0), "-",
                  "the printed hinge widens with the gel thickness (over-extrusion): "
                  "w = w0 (1 + k (h_gel - 0.6)/0.6)"),
        Mechanism("gel_thickness_bias", "b", 0.0, (-0.2, 0.2), "mm",
                  "the measured gel thickness is off by a constant: h_true = h_meas + b"),
        Mechanism("crosslink_gradient", "inv_delta", 0.0, (0.0, 6.0), "1/mm",
                  "UV attenuation through the gel: E decays with depth, "
                  "E(d) = E_top exp(-d/delta), mean over a 0.6 mm specimen = measured E"),
        Mechanism("pdms_swelling", "eps_pdms", 0.0, (-0.05, 0.1), "-",
                  "the PDMS is not inert and swells with its own linear strain"),
    )
}


def gradient_modulus(E_mean: float, inv_delta: float, depth):
    """Modulus (kPa) at ``depth`` (mm) below the gel's top surface for a UV gradient.

    ``E_top`` is set so that the thickness average over a ``TENSILE_THICKNESS`` specimen is
    ``E_mean``; ``inv_delta = 0`` gives the uniform ``E_mean``.
    """
    depth = np.asarray(depth, dtype=float)
    if inv_delta == 0.0:
        return np.full_like(depth, E_mean)
    t = TENSILE_THICKNESS
    x = inv_delta * t
    E_top = E_mean * x / (-math.expm1(-x))
    return E_top * np.exp(-inv_delta * np.clip(depth, 0.0, None))


def mechanism_params(name: str, value: float, params: dict) -> dict:
    """Solve keywords for the sample ``params`` with mechanism ``name`` at ``value``.

    Parameters
    ----------
    name : str
        A key of :data:`MECHANISMS`.
    value : float
        The mechanism's parameter.
    params : dict
        Baseline keywords of the sample (``h_gel``, ``h_pdms`` and any other
        :func:`model.fold_angle` parameter); missing ones take :func:`model.defaults`.

    Returns
    -------
    dict
        Keywords for :meth:`model.FoldModel.solve` (may include ``E_gel_field``).
    """
    if name not in MECHANISMS:
        raise ValueError(f"mechanism must be one of {sorted(MECHANISMS)}, got {name!r}")
    lo, hi = MECHANISMS[name].bounds
    if not (np.isfinite(value) and lo - 1e-12 <= value <= hi + 1e-12):
        raise ValueError(f"{MECHANISMS[name].param} of {name} must be in [{lo}, {hi}], "
                         f"got {value!r}")
    base = {**defaults(), **params}
    out = dict(params)
    if name == "gel_modulus_scale":
        out["E_gel"] = value * base["E_gel"]
    elif name == "swelling_scale":
        out["swelling_strain"] = value * base["swelling_strain"]
    elif name == "hinge_spread":
        out["hinge_width"] = base["hinge_width"] * (
            1.0 + value * (base["h_gel"] - TARGET_H_GEL) / TARGET_H_GEL
        )
    elif name == "gel_thickness_bias":
        out["h_gel"] = base["h_gel"] + value
    elif name == "crosslink_gradient":
        top = base["h_pdms"] + base["h_gel"]
        E_mean = base["E_gel"]

        def field(x, y, _E=E_mean, _k=float(value), _top=top):
            return gradient_modulus(_E, _k, _top - y)

        out["E_gel_field"] = field
    elif name == "pdms_swelling":
        out["pdms_swelling_strain"] = value
    return out
