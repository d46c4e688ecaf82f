"""Measured fold angles: the CSV schema of ``foldq diagnose`` and its reader.

One data row per printed sample. Columns:

==============  ========  ==========================================================
column          unit      meaning
==============  ========  ==========================================================
``sample``      -         sample id (text, unique, not empty)
``h_gel``       mm        gel layer thickness (required, > 0)
``h_pdms``      mm        PDMS layer thickness (required, > 0)
``angle_deg``   deg       measured fold angle (required)
``angle_sd``    deg       measurement sd of the angle (optional, > 0)
``hinge_width`` mm        hinge width (optional, > 0)
``theta1_deg``  deg       partial angles (optional, may be empty)
``theta2_deg``  deg
any other       -         numeric covariate tested for residual trends (free-text columns
                          are dropped with a warning)
==============  ========  ==========================================================
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from os import PathLike
from typing import Any

import numpy as np
import pandas as pd

__all__ = [
    "REQUIRED",
    "POSITIVE",
    "ALLOW_NAN",
    "NON_COVARIATES",
    "SAMPLE_KEYS",
    "read_measurements",
]

logger = logging.getLogger(__name__)

REQUIRED = ("sample", "h_gel", "h_pdms", "angle_deg")
"""Columns every measurement file must have."""
POSITIVE = ("h_gel", "h_pdms", "hinge_width", "angle_sd")
"""Columns whose values must be > 0."""
ALLOW_NAN = ("theta1_deg", "theta2_deg")
"""Columns in which empty cells are allowed."""
NON_COVARIATES = ("sample", "angle_deg", "angle_sd", "theta1_deg", "theta2_deg")
"""Columns that are not covariates (the id, the observed angle and its parts)."""
SAMPLE_KEYS = ("h_gel", "h_pdms", "hinge_width")
"""Columns passed to the fold model as keywords of each sample."""


def _row_label(df: pd.DataFrame, i: int) -> str:
    label = f"data row {i + 1} (line {i + 2})"
    if "sample" in df.columns:
        sid = df["sample"].iloc[i]
        if isinstance(sid, str) and sid.strip():
            label += f", sample {sid.strip()!r}"
    return label


def read_measurements(
    source: str | PathLike[str] | pd.DataFrame,
    required: Sequence[str] = REQUIRED,
    *,
    positive: Sequence[str] = POSITIVE,
    allow_nan: Sequence[str] = ALLOW_NAN,
) -> pd.DataFrame:
    """Read and validate a table of measured samples.

    Parameters
    ----------
    source : path or pandas.DataFrame
        CSV file (header row, one sample per data row) or an already loaded frame.
    required : sequence of str
        Columns that must be present. ``"sample"`` (the sample id) is always kept
        as a string column; every other kept column is float.
    positive : sequence of str
        Columns whose values must be > 0 when present (thicknesses in mm, hinge
        width, measurement sd).
    allow_nan : sequence of str
        Columns in which empty cells are allowed (default: the partial angles
        ``theta1_deg``, ``theta2_deg``); an empty cell anywhere else is an error.

    Returns
    -------
    pandas.DataFrame
        ``sample`` (str) plus every numeric column (required ones, the optional
        ``angle_sd``, ``theta1_deg``, ``theta2_deg``, ``hinge_width`` and any further
        numeric covariate), with a fresh RangeIndex. Columns without a single numeric
        cell (free-text notes) are dropped with a warning.

    Raises
    ------
    ValueError
        Empty file, no data rows, missing or duplicated columns, a non-numeric,
        missing or non-finite cell, a non-positive value in a ``positive`` column, or
        a duplicated or empty sample id. The message names the data row (1-based,
        with the file line and the sample id when known) and the column.
    """
    if isinstance(source, pd.DataFrame):
        raw = source.copy()
        raw.columns = [str(c).strip() for c in raw.columns]
        what = "frame"
    else:
        what = str(source)
        try:
            header = pd.read_csv(source, header=None, nrows=1, dtype=str).iloc[0]
            raw = pd.read_csv(source, dtype=str, skipinitialspace=True)
        except pd.errors.EmptyDataError as exc:
            raise ValueError(f"{what}: file is empty (no header row)") from exc
        # pandas renames duplicated headers ("h_gel.1"); keep the names as written
        raw.columns = [str(c).strip() for c in header]
    dup_cols = raw.columns[raw.columns.duplicated()].tolist()
    if dup_cols:
        raise ValueError(f"{what}: header row: duplicated column(s) {dup_cols}")
    missing = [c for c in required if c not in raw.columns]
    if missing:
        raise ValueError(
            f"{what}: header row: missing required column(s) {missing}; found {list(raw.columns)}"
        )
    if len(raw) == 0:
        raise ValueError(f"{what}: no data rows")

    out: dict[str, Any] = {}
    if "sample" in raw.columns:
        ids = raw["sample"].astype("string").str.strip()
        for i, sid in enumerate(ids):
            if pd.isna(sid) or sid == "":
                raise ValueError(f"{what}: {_row_label(raw, i)}, column 'sample': empty sample id")
        seen: dict[str, int] = {}
        for i, sid in enumerate(ids):
            if sid in seen:
                raise ValueError(
                    f"{what}: {_row_label(raw, i)}, column 'sample': duplicated sample id "
                    f"{sid!r} (first at data row {seen[sid] + 1})"
                )
            seen[sid] = i
        out["sample"] = ids.astype(str).to_numpy()

    for col in raw.columns:
        if col == "sample":
            continue
        cells = raw[col]
        if pd.api.types.is_numeric_dtype(cells):
            num = pd.to_numeric(cells, errors="coerce").astype(float)
            present = cells.notna()
        else:
            text = cells.astype("string").str.strip()
            present = text.notna() & (text != "")
            num = pd.to_numeric(text.where(present), errors="coerce").astype(float)
        bad_text = present & num.isna()
        if bad_text.all() and col not in required:
            logger.warning("%s: column %r has no numeric cell; dropped", what, col)
            continue
        if bad_text.any():
            i = int(np.flatnonzero(bad_text.to_numpy())[0])
            raise ValueError(
                f"{what}: {_row_label(raw, i)}, column {col!r}: non-numeric value {cells.iloc[i]!r}"
            )
        values = num.to_numpy(dtype=float)
        if col not in allow_nan:
            nan = np.flatnonzero(np.isnan(values))
            if nan.size:
                raise ValueError(
                    f"{what}: {_row_label(raw, int(nan[0]))}, column {col!r}: missing value"
                )
        inf = np.flatnonzero(np.isinf(values))
        if inf.size:
            raise ValueError(
                f"{what}: {_row_label(raw, int(inf[0]))}, column {col!r}: non-finite value"
            )
        if col in positive:
            nonpos = np.flatnonzero(values <= 0)
            if nonpos.size:
                i = int(nonpos[0])
                raise ValueError(
                    f"{what}: {_row_label(raw, i)}, column {col!r}: must be > 0, got {values[i]}"
                )
        out[col] = values
    return pd.DataFrame(out)
