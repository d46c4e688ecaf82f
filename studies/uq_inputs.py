"""The fold-angle UQ study's uncertain inputs: TOML input specs, presets and the problems.

:class:`InputSpec` is one ``[inputs.<name>]`` table; :func:`preset_inputs` gives the bundled
sets (``"printed"``: thicknesses fitted to the paper's five samples, ``"target"``: the design
thicknesses with the same scatter) with the materials of :mod:`studies.data` (Zhao et al., Soft
Matter 2022, 18, 8771); :func:`problem` and :func:`band_problem` turn them into ``uq.Problem`` s.
Used by :mod:`studies.uq_fold` (which re-exports every name).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from foldq import model, uq

from . import data

__all__ = ["InputSpec", "LABELS", "PRINTED_H_GEL", "PRINTED_H_PDMS", "SWELLING_SD",
           "preset_inputs", "problem", "band_problem"]

#: Printed thicknesses (mm) of the paper's five samples (:data:`studies.data.SAMPLES`).
PRINTED_H_GEL = tuple(h[0] for h in data.SAMPLES)
PRINTED_H_PDMS = tuple(h[1] for h in data.SAMPLES)
SWELLING_SD = 0.02
#: Units and plain names of the fold parameters (report tables).
LABELS = {"h_gel": ("gel thickness", "mm"), "h_pdms": ("PDMS thickness", "mm"),
          "E_gel": ("gel modulus at 22 C", "kPa"), "E_pdms": ("PDMS modulus", "kPa"),
          "nu_gel": ("gel Poisson ratio", "-"),
          "swelling_strain": ("gel swelling strain 45 -> 22 C", "-")}


@dataclass(frozen=True)
class InputSpec:
    """One uncertain input as written in TOML (``[inputs.E_gel] kind = "truncnormal" ...``).

    Attributes
    ----------
    name : str
        Fold parameter (``model.defaults()`` key).
    kind : str
        Distribution name, one of ``uq.problem.DISTRIBUTIONS`` (normal, truncnormal, uniform,
        lognormal, fitted).
    params : tuple of (str, object)
        The distribution's parameters (the keywords of its ``uq`` factory), sorted by name.
    units : str
    """

    name: str
    kind: str
    params: tuple[tuple[str, Any], ...]
    units: str = ""

    @classmethod
    def of(cls, name: str, kind: str, units: str = "", **params) -> InputSpec:
        vals = {k: (tuple(v) if isinstance(v, list | tuple) else v) for k, v in params.items()}
        return cls(name, kind, tuple(sorted(vals.items())), units)

    def to_input(self) -> uq.Input:
        return uq.Input(self.name, self.kind, units=self.units, **dict(self.params))

    def describe(self) -> str:
        """Short human form, e.g. ``truncnormal(mean 22, sd 11, low 2, high 60)``."""
        p = dict(self.params)
        if self.kind == "fitted":
            vals = ", ".join(f"{v:g}" for v in p.get("values", ()))
            bounds = "".join(f", {k} {p[k]:g}" for k in ("low", "high") if p.get(k) is not None)
            return f"{p.get('method', 'normal')} fitted to ({vals}){bounds}"
        return f"{self.kind}(" + ", ".join(f"{k} {v:g}" for k, v in p.items()) + ")"


def _materials() -> tuple[InputSpec, ...]:
    eps = model.defaults()["swelling_strain"]
    return (
        InputSpec.of("E_gel", "truncnormal", "kPa", mean=data.E_GEL[0], sd=data.E_GEL[1],
                     low=2.0, high=60.0),
        InputSpec.of("E_pdms", "normal", "kPa", mean=data.E_PDMS[0], sd=data.E_PDMS[1]),
        InputSpec.of("nu_gel", "truncnormal", "-", mean=data.NU_GEL[0], sd=data.NU_GEL[1],
                     low=0.2, high=0.36),
        InputSpec.of("swelling_strain", "normal", "-", mean=eps, sd=SWELLING_SD),
    )


def preset_inputs(name: str = "printed") -> tuple[InputSpec, ...]:
    """The bundled input sets: ``"printed"`` (fitted to the samples) or ``"target"``."""
    if name == "printed":
        geo = (InputSpec.of("h_gel", "fitted", "mm", values=PRINTED_H_GEL, low=0.3),
               InputSpec.of("h_pdms", "fitted", "mm", values=PRINTED_H_PDMS, low=0.2,
                            high=0.75))
    elif name == "target":
        sd_g, sd_p = (float(np.std(v, ddof=1)) for v in (PRINTED_H_GEL, PRINTED_H_PDMS))
        geo = (InputSpec.of("h_gel", "truncnormal", "mm", mean=data.TARGET[0], sd=sd_g,
                            low=0.3, high=1.5),
               InputSpec.of("h_pdms", "truncnormal", "mm", mean=data.TARGET[1], sd=sd_p,
                            low=0.2, high=0.75))
    else:
        raise ValueError(f"inputs must be 'printed' or 'target', got {name!r}")
    return geo + _materials()


def problem(inputs: str | tuple[InputSpec, ...] = "printed",
            correlation: tuple[tuple[str, str, float], ...] = ()) -> uq.Problem:
    """The fold-angle UQ problem of a preset name or of explicit :class:`InputSpec` s.

    ``correlation`` pairs ``(a, b, r)`` become a :class:`uq.GaussianCopula` of the named
    inputs (normal scores correlated by ``r``; other inputs independent).
    """
    specs = preset_inputs(inputs) if isinstance(inputs, str) else tuple(inputs)
    copula = None
    if correlation:
        from foldq.uq.distributions import GaussianCopula

        names = list(dict.fromkeys(n for a, b, _ in correlation for n in (a, b)))
        c = np.eye(len(names))
        for a, b, r in correlation:
            i, j = names.index(a), names.index(b)
            c[i, j] = c[j, i] = r
        copula = GaussianCopula(tuple(names), c)
    return uq.Problem(inputs=tuple(s.to_input() for s in specs), copula=copula)


def band_problem(inputs: tuple[InputSpec, ...] | None = None) -> uq.Problem:
    """Scatter around a swept target gel thickness (the band's random inputs).

    The printing scatter ``dh_gel``, ``dh_pdms`` has the sd of the printed samples; the
    other inputs (everything but ``h_gel`` / ``h_pdms``) are taken from ``inputs``.
    """
    specs = preset_inputs("printed") if inputs is None else inputs
    sd_g, sd_p = (float(np.std(v, ddof=1)) for v in (PRINTED_H_GEL, PRINTED_H_PDMS))
    return uq.Problem(inputs=(
        uq.Input("dh_gel", uq.truncnormal(0.0, sd_g, -0.25, 0.5), units="mm"),
        uq.Input("dh_pdms", uq.truncnormal(0.0, sd_p, -0.15, 0.25), units="mm"),
        *[s.to_input() for s in specs if s.name not in ("h_gel", "h_pdms")],
    ))
