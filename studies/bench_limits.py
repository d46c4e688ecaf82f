"""Small-strain limit of the fold model: ``timoshenko_limit.json`` (``--out DIR``, default
``./foldq-results``; ``make bench`` writes ``results/``).

A uniform gel-on-PDMS strip (``variant="bilayer"``) with a swelling strain of 1e-3 bends at the
plane-strain Timoshenko curvature; this writes the FE and analytic curvatures and their
relative difference for three (m, n) pairs, including the paper's n ~ 0.01.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
from foldq.model import FoldResult, model_version, solve_fold, timoshenko_curvature

from . import io
from .provenance import provenance

EPS = 1e-3
#: (h_gel mm, h_pdms mm, E_gel kPa); E_pdms is 2000 kPa.
CASES = ((0.6, 0.4, 22.0), (0.3, 0.6, 200.0), (0.5, 0.5, 1000.0))


def fe_curvature(res: FoldResult, x_max: float = 6.0) -> float:
    """Curvature (1/mm) from a quadratic fit of the bottom surface's vertical displacement.

    Over ``0 <= x <= x_max`` (mm), away from the free end; positive with the gel side convex.
    """
    X, Y = res.doflocs
    sel = (np.abs(Y) < 1e-9) & (X <= x_max + 1e-9)
    c2 = np.polyfit(X[sel], res.displacement[1, sel], 2)[0]
    return -2.0 * c2


def run(out: Path | None = None) -> list[dict]:
    """FE vs Timoshenko curvature for :data:`CASES`; writes ``out`` if given."""
    rows = []
    for h_gel, h_pdms, E_gel in CASES:
        res = solve_fold(variant="bilayer", h_gel=h_gel, h_pdms=h_pdms, E_gel=E_gel,
                         swelling_strain=EPS)
        kappa = timoshenko_curvature(h_gel, h_pdms, E_gel, 2000.0, EPS, nu_gel=0.28,
                                     nu_pdms=0.49, plane_strain=True)
        k_fe = fe_curvature(res)
        rows.append({"h_gel": h_gel, "h_pdms": h_pdms, "E_gel": E_gel, "E_pdms": 2000.0,
                     "curvature_fe": k_fe, "curvature_timoshenko": kappa,
                     "relative_difference": k_fe / kappa - 1.0})
    if out is not None:
        io.write_json(out, {"rows": rows, "swelling_strain": EPS,
                            "model_version": model_version(),
                            "provenance": provenance({"cases": CASES})})
    return rows


if __name__ == "__main__":
    from .paths import main_out

    out = main_out(__doc__.splitlines()[0], "timoshenko_limit.json")
    logging.basicConfig(level=logging.INFO)
    for r in run(out):
        print(r["h_gel"], r["h_pdms"], r["E_gel"], f"{100 * r['relative_difference']:+.2f} %")
