"""Human labels (with units) for the internal keys of the study tables."""

from __future__ import annotations

import re

from .. import data

__all__ = ["quantity", "reading", "THETA_A_READING_TEXT", "INPUT_LABELS"]

_READING = {"secant": "secant", "integrated": "integrated", "table": "table value"}
_LEVEL = {lv: f"{lv} E ({e:g} kPa)" for lv, e in zip(("min", "avg", "max"), data.E_GEL_COLD,
                                                      strict=True)}

#: The reading of the paper's garbled theta_a list, in words.
THETA_A_READING_TEXT = {
    "drop_last": "samples 1-5 = " + ", ".join(f"{v:g}" for v in data.THETA_A_READINGS[
        "drop_last"]) + " deg (the four named samples take the first four numbers; the trailing 62 "
                   "is dropped)",
    "drop_first": "samples 1-5 = " + ", ".join(f"{v:g}" for v in data.THETA_A_READINGS[
        "drop_first"]) + " deg (the first 46 is sample 2 repeated)",
    "in_order": "samples 1-5 = " + ", ".join(f"{v:g}" for v in data.THETA_A_READINGS[
        "in_order"]) + " deg (the five numbers in order; contradicts Fig. 4B)",
}

INPUT_LABELS = {"h_gel": "gel thickness (mm)", "h_pdms": "PDMS thickness (mm)",
                "E_gel": "gel modulus at 22 C (kPa)", "E_pdms": "PDMS modulus (kPa)",
                "nu_gel": "gel Poisson ratio (-)",
                "swelling_strain": "gel swelling strain 45 -> 22 C (-)"}

_PATTERNS = (
    (r"swelling_strain\[(\w+)\]", lambda m: f"swelling strain 45 -> 22 C, {reading(m[1])} "
                                            "reading of alpha(T) (-)"),
    (r"free_swelling\[(\w+)\]\(T=([\d.]+) C\)",
     lambda m: f"free swelling dL/L0 at {m[2]} C, {reading(m[1])} reading (-)"),
    (r"theta_t", lambda m: "fold angle at the target thickness 0.6 / 0.4 mm, avg E (deg)"),
    (r"theta_a\[(\d)\]", lambda m: f"sample {m[1]}: fold angle, avg E (deg)"),
    (r"sample2_theta_(min|avg|max)", lambda m: f"sample 2: fold angle, {_LEVEL[m[1]]} (deg)"),
    (r"ratio_(min|max)\[(\d)\]",
     lambda m: f"sample {m[2]}: angle ratio {m[1]} E / avg E (-)"),
    (r"error_(min|avg|max)\[(\d)\]",
     lambda m: f"sample {m[2]}: (simulated - experimental) / experimental, {_LEVEL[m[1]]} (-)"),
    (r"mean_abs_error_avg", lambda m: "mean |relative error| of the five samples, avg E (-)"),
    (r"manufacturing_error",
     lambda m: "manufacturing error (theta_t - mean theta_a) / mean theta_a (-)"),
    (r"solid3d theta\[(.+)\]", lambda m: f"3D solid fold angle, {m[1]} (deg)"),
)


def reading(name: str) -> str:
    """A swelling reading's name in words."""
    return _READING.get(name, name)


def quantity(key: str) -> str:
    """The label of a summary / bar row key (the key itself if unknown)."""
    for pat, make in _PATTERNS:
        m = re.fullmatch(pat, key)
        if m:
            return make(m)
    return key
