"""Every number foldq takes from the paper, once.

Source: Zhao, Kazemi, Kim, Bae, "Self-folding hydrogel/PDMS hinges", *Soft Matter* 2022, 18,
8771 (figure and table numbers below refer to it). The studies (:mod:`studies.paper`,
:mod:`studies.uq_fold`, :mod:`studies.calibrate`, the benchmarks) import these names instead
of repeating the values; ``studies/data/paper_samples.csv`` (the measured-angle file of
``foldq diagnose``) is generated from them by :func:`write_paper_samples` and a test checks
that the shipped file equals :func:`paper_samples`.

Units: thicknesses in mm, moduli in kPa, angles in deg, temperatures in deg C, strains and
ratios dimensionless.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

__all__ = [
    "SAMPLES", "TARGET", "THETA_T", "E_GEL_COLD", "E_GEL_HOT", "E_GEL", "E_PDMS", "NU_GEL",
    "T_MEASURED", "SWELLING_STRAIN", "SAMPLE2_ANGLES", "SAMPLE2_MEASURED", "RATIO_MIN",
    "RATIO_MAX", "TABLE2_ERROR", "MEAN_ABS_ERROR_AVG", "MANUFACTURING_ERROR",
    "THETA_A_READINGS", "THETA_A_READING", "THETA_A", "PAPER", "PAPER_SAMPLES_CSV",
    "theta_exp", "paper_samples", "write_paper_samples",
]

#: Printed samples 1..5 as (h_gel, h_pdms) in mm (Fig. 3 / Fig. S4).
SAMPLES: tuple[tuple[float, float], ...] = (
    (0.923, 0.492), (0.779, 0.473), (0.828, 0.470), (0.586, 0.369), (0.640, 0.394),
)
#: Target printed thickness (h_gel, h_pdms) in mm.
TARGET: tuple[float, float] = (0.6, 0.4)
#: The paper's simulated fold angle at the target thickness, average E (deg).
THETA_T = 52.0

#: Gel Young's modulus min / avg / max at 22 C (kPa, Table 1).
E_GEL_COLD: tuple[float, float, float] = (11.0, 22.0, 33.0)
#: Gel Young's modulus min / avg / max at 45 C (kPa, Table 1).
E_GEL_HOT: tuple[float, float, float] = (230.0, 324.0, 418.0)
#: Gel modulus at 22 C as (mean, sd) in kPa: Table 1's average, half its min-max range.
E_GEL: tuple[float, float] = (E_GEL_COLD[1], (E_GEL_COLD[2] - E_GEL_COLD[0]) / 2.0)
#: PDMS Young's modulus (mean, sd) in kPa (Table 1).
E_PDMS: tuple[float, float] = (2000.0, 188.0)
#: Gel Poisson ratio at 22 C (mean, sd) (Table 1).
NU_GEL: tuple[float, float] = (0.28, 0.015)

#: Temperatures of the free-swelling measurement (deg C, Fig. 2).
T_MEASURED: tuple[float, ...] = (45.0, 40.2, 38.1, 34.7, 28.6, 22.0)
#: The paper's linear swelling strain 45 -> 22 C under each reading of its alpha(T) table.
SWELLING_STRAIN = {"secant": 0.90, "integrated": 0.82, "table": 0.69}

#: Sample 2, simulated fold angle with min / avg / max gel modulus (deg, Fig. 4B).
SAMPLE2_ANGLES: tuple[float, float, float] = (30.0, 46.0, 56.0)
#: Sample 2, the one published measurement: (theta1, theta2, theta_exp = theta1 + theta2), deg.
SAMPLE2_MEASURED: tuple[float, float, float] = (15.2, 32.9, 48.1)
#: Table 2: theta(min E) / theta(avg E), samples 1..5.
RATIO_MIN: tuple[float, ...] = (0.696, 0.652, 0.667, 0.697, 0.667)
#: Table 2: theta(max E) / theta(avg E), samples 1..5.
RATIO_MAX: tuple[float, ...] = (1.217, 1.217, 1.208, 1.182, 1.167)
#: Table 2: (theta_sim - theta_exp) / theta_exp for min / avg / max E, samples 1..5.
TABLE2_ERROR: tuple[tuple[float, float, float], ...] = (
    (-0.3893, -0.1221, 0.0687),
    (-0.3750, -0.0416, 0.1667),
    (-0.3810, -0.0716, 0.1219),
    (-0.2813, 0.0313, 0.2188),
    (-0.3174, 0.0240, 0.1945),
)
#: Mean |error| of the avg-E simulations (text below Table 2).
MEAN_ABS_ERROR_AVG = 0.058
#: Manufacturing error (theta_t - mean theta_a) / mean theta_a (text).
MANUFACTURING_ERROR = 0.049

#: Readings of the garbled sentence "theta_a of sample #1, #3, #4, and #5 are 46, 48, 66, 60,
#: and 62 deg" (five numbers for four samples; sample 2 is 46 deg from Fig. 4B):
#: "drop_last": the four named samples take the first four numbers (62 a stray);
#: "drop_first": the first 46 is sample 2 repeated; "in_order": the five numbers are
#: samples 1-5 (contradicts Fig. 4B for sample 2).
THETA_A_READINGS: dict[str, tuple[float, ...]] = {
    "drop_last": (46.0, 46.0, 48.0, 66.0, 60.0),
    "drop_first": (48.0, 46.0, 66.0, 60.0, 62.0),
    "in_order": (46.0, 48.0, 66.0, 60.0, 62.0),
}
#: The reading used (the only one whose order matches the model's: thick gels fold less).
THETA_A_READING = "drop_last"
#: The paper's simulated angles theta_a (avg E) of samples 1..5 under that reading (deg).
THETA_A: tuple[float, ...] = THETA_A_READINGS[THETA_A_READING]

#: The paper's numbers under the keys :mod:`studies.paper` compares with.
PAPER = {
    "swelling_strain": SWELLING_STRAIN,
    "theta_t": THETA_T,
    "sample2": SAMPLE2_ANGLES,
    "sample2_exp": SAMPLE2_MEASURED[2],
    "ratio_min": RATIO_MIN,
    "ratio_max": RATIO_MAX,
    "error": TABLE2_ERROR,
    "mean_abs_error_avg": MEAN_ABS_ERROR_AVG,
    "manufacturing_error": MANUFACTURING_ERROR,
}

#: The shipped measured-angle file (``foldq diagnose`` example, discrepancy study input).
PAPER_SAMPLES_CSV = Path(__file__).resolve().parent / "data" / "paper_samples.csv"


def theta_exp() -> np.ndarray:
    """Experimental angles of samples 1..5 (deg).

    Only sample 2 is published (:data:`SAMPLE2_MEASURED`); the others are reconstructed from
    Table 2 as ``theta_a / (1 + error_avg)``, so they are tied to the paper's own model.
    """
    err_avg = np.array([e[1] for e in TABLE2_ERROR])
    out = np.asarray(THETA_A) / (1.0 + err_avg)
    out[1] = SAMPLE2_MEASURED[2]
    return out


def paper_samples() -> pd.DataFrame:
    """The five samples as the discrepancy CSV schema (angles rounded to 0.01 deg).

    Columns ``sample, h_gel, h_pdms, angle_deg, theta1_deg, theta2_deg`` (theta1/theta2 only
    for sample 2, the one published measurement).
    """
    ang = np.round(theta_exp(), 2)
    rows = []
    for k, (hg, hp) in enumerate(SAMPLES, start=1):
        rows.append({"sample": k, "h_gel": hg, "h_pdms": hp, "angle_deg": float(ang[k - 1]),
                     "theta1_deg": SAMPLE2_MEASURED[0] if k == 2 else np.nan,
                     "theta2_deg": SAMPLE2_MEASURED[1] if k == 2 else np.nan})
    return pd.DataFrame(rows)


def write_paper_samples(path: Path = PAPER_SAMPLES_CSV) -> Path:
    """Write :func:`paper_samples` to ``path`` (regenerates the shipped CSV)."""
    from . import io

    return io.write_csv(paper_samples(), path, index=False, float_format="%.10g")


if __name__ == "__main__":
    print(write_paper_samples())
