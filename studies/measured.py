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

Angles must lie in :data:`RANGES`; every error names the file, the data row (with its file
line and sample id) and the column in one line.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from os import PathLike
from typing import Any

import numpy as np
import pandas as pd

__all__ = [
    "MAX_ROWS",
    "RANGES",
    "REQUIRED",
    "POSITIVE",
    "ALLOW_NAN",
    "NON_COVARIATES",
    "SAMPLE_KEYS",
    "UNITS",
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
"""Columns passed to the fold model as keywords of each sample (their ranges are the model's,
checked by :func:`studies.discrepancy.check_samples`)."""
RANGES: dict[str, tuple[float, float]] = {
    "angle_deg": (0.0, 180.0),
    "theta1_deg": (0.0, 180.0),
    "theta2_deg": (0.0, 180.0),
    "angle_sd": (0.0, 90.0),
}
"""Physical range (closed, deg) of the angle columns: a fold angle lies between flat (0) and
folded shut (180); a measurement sd above 90 deg carries no information. ``angle_sd`` must
also be > 0."""
UNITS = {"h_gel": "mm", "h_pdms": "mm", "hinge_width": "mm", "angle_deg": "deg",
         "theta1_deg": "deg", "theta2_deg": "deg", "angle_sd": "deg"}
"""Units of the schema's columns (for messages)."""
MAX_ROWS = 10_000
"""Most data rows read (larger files are refused before they are parsed in full)."""


def _row_label(df: pd.DataFrame, i: int) -> str:
    label = f"data row {i + 1} (line {i + 2})"
    if "sample" in df.columns:
        sid = df["sample"].iloc[i]
        if isinstance(sid, str) and sid.strip():
            label += f", sample {sid.strip()!r}"
    return label


def _load(source: str | PathLike[str] | pd.DataFrame, max_rows: int) -> tuple[pd.DataFrame, str]:
    """Raw text table and its name for messages (column names as written, stripped)."""
    if isinstance(source, pd.DataFrame):
        raw = source.copy()
        raw.columns = [str(c).strip() for c in raw.columns]
        what = "frame"
    else:
        what = str(source)
        try:
            header = pd.read_csv(source, header=None, nrows=1, dtype=str).iloc[0]
            raw = pd.read_csv(source, dtype=str, skipinitialspace=True, nrows=max_rows + 1)
        except pd.errors.EmptyDataError as exc:
            raise ValueError(f"{what}: file is empty (no header row)") from exc
        except (pd.errors.ParserError, UnicodeDecodeError) as exc:
            msg = " ".join(str(exc).split())
            raise ValueError(f"{what}: not a readable CSV table ({msg})") from exc
        # pandas renames duplicated headers ("h_gel.1"); keep the names as written
        raw.columns = [str(c).strip() for c in header]
    if len(raw) > max_rows:
        raise ValueError(
            f"{what}: more than {max_rows:,} data rows; at most {max_rows:,} samples are read"
        )
    return raw, what


def _check_header(raw: pd.DataFrame, what: str, required: Sequence[str]) -> None:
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


def _sample_ids(raw: pd.DataFrame, what: str) -> np.ndarray:
    ids = raw["sample"].astype("string").str.strip()
    seen: dict[str, int] = {}
    for i, sid in enumerate(ids):
        if pd.isna(sid) or sid == "":
            raise ValueError(f"{what}: {_row_label(raw, i)}, column 'sample': empty sample id")
        if sid in seen:
            raise ValueError(
                f"{what}: {_row_label(raw, i)}, column 'sample': duplicated sample id "
                f"{sid!r} (first at data row {seen[sid] + 1})"
            )
        seen[sid] = i
    return ids.astype(str).to_numpy()


def _numeric(raw: pd.DataFrame, col: str) -> tuple[np.ndarray, np.ndarray]:
    """Float values of a column and the mask of present cells that are not numbers."""
    cells = raw[col]
    if pd.api.types.is_numeric_dtype(cells):
        num = pd.to_numeric(cells, errors="coerce").astype(float)
        present = cells.notna()
    else:
        text = cells.astype("string").str.strip()
        present = text.notna() & (text != "")
        num = pd.to_numeric(text.where(present), errors="coerce").astype(float)
    return num.to_numpy(dtype=float), (present & num.isna()).to_numpy()


def _check_values(
    raw: pd.DataFrame,
    what: str,
    col: str,
    values: np.ndarray,
    *,
    allow_nan: bool,
    positive: bool,
    limits: tuple[float, float] | None,
) -> None:
    def fail(i: int, why: str) -> None:
        raise ValueError(f"{what}: {_row_label(raw, int(i))}, column {col!r}: {why}")

    nan = np.flatnonzero(np.isnan(values))
    if nan.size and not allow_nan:
        fail(nan[0], "missing value")
    inf = np.flatnonzero(np.isinf(values))
    if inf.size:
        fail(inf[0], "non-finite value")
    nonpos = np.flatnonzero(values <= 0)
    if positive and nonpos.size:
        fail(nonpos[0], f"must be > 0, got {values[nonpos[0]]}")
    if limits is not None:
        lo, hi = limits
        out = np.flatnonzero((values < lo) | (values > hi))
        if out.size:
            unit = f" {UNITS[col]}" if col in UNITS else ""
            fail(out[0], f"{values[out[0]]:g}{unit} is outside the physical range "
                         f"[{lo:g}, {hi:g}]{unit}")


def read_measurements(
    source: str | PathLike[str] | pd.DataFrame,
    required: Sequence[str] = REQUIRED,
    *,
    positive: Sequence[str] = POSITIVE,
    allow_nan: Sequence[str] = ALLOW_NAN,
    ranges: Mapping[str, tuple[float, float]] = RANGES,
    max_rows: int = MAX_ROWS,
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
    ranges : mapping of str to (float, float)
        Closed physical range of columns (default :data:`RANGES`: angles in [0, 180] deg).
    max_rows : int
        Most data rows accepted (default :data:`MAX_ROWS`).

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
        Empty or unreadable file, no data rows or more than ``max_rows``, missing or
        duplicated columns, a non-numeric, missing or non-finite cell, a non-positive value
        in a ``positive`` column, a value outside ``ranges``, or a duplicated or empty
        sample id. The one-line message names the data row (1-based, with the file line
        and the sample id when known) and the column.
    """
    raw, what = _load(source, max_rows)
    _check_header(raw, what, required)
    out: dict[str, Any] = {}
    if "sample" in raw.columns:
        out["sample"] = _sample_ids(raw, what)
    for col in raw.columns:
        if col == "sample":
            continue
        values, bad_text = _numeric(raw, col)
        if bad_text.all() and col not in required:
            logger.warning("%s: column %r has no numeric cell; dropped", what, col)
            continue
        if bad_text.any():
            i = int(np.flatnonzero(bad_text)[0])
            raise ValueError(
                f"{what}: {_row_label(raw, i)}, column {col!r}: non-numeric value "
                f"{raw[col].iloc[i]!r}"
            )
        _check_values(
            raw, what, col, values, allow_nan=col in allow_nan, positive=col in positive,
            limits=ranges.get(col),
        )  # fmt: skip
        out[col] = values
    return pd.DataFrame(out)
