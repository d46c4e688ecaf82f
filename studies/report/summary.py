"""The short summary at the top of the report, from the studies' result objects."""

from __future__ import annotations

import numpy as np

from .discrepancy_section import caveats, verdict_text
from .html import esc, section, table
from .labels import INPUT_LABELS
from .paper_section import bar_counts
from .uq_section import top_inputs

__all__ = ["render_summary", "bench_section"]


def _uq_lines(uq) -> list[str]:
    mc = uq.mc
    q = dict(zip(mc.quantile_levels, mc.quantiles[0], strict=True))
    lines = [f"At the printed thicknesses (with printing and material scatter) the model "
             f"predicts a fold angle of {mc.mean[0]:.1f} +/- {mc.sd[0]:.1f} deg (mean +/- sd)"
             + (f", 90 % of hinges between {q[0.05]:.1f} and {q[0.95]:.1f} deg"
                if 0.05 in q and 0.95 in q else "") + f" ({mc.n} Monte Carlo runs)."]
    b = uq.band.to_frame()
    sv = b.index.to_numpy(dtype=float)
    i = int(np.argmin(np.abs(sv - 0.6)))
    if abs(sv[i] - 0.6) < 1e-9:
        qc = [c for c in b.columns if c.startswith("q")]
        lines.append(f"At the target gel thickness 0.6 mm: {b['mean'].iloc[i]:.1f} deg mean, "
                     f"{b[qc[0]].iloc[i]:.1f} to {b[qc[-1]].iloc[i]:.1f} deg "
                     f"({qc[0][1:]}-{qc[-1][1:]} %).")
    tops = top_inputs(uq, 2)
    lines.append("Inputs that matter most (total Sobol index, PCE): " + "; ".join(
        f"{INPUT_LABELS.get(n, n).split(' (')[0]} ({n}) {100 * st:.0f} %"
        for n, st in tops) + ".")
    return lines


def _paper_lines(paper) -> list[str]:
    met, n = bar_counts(paper)
    s = paper.summary.set_index("quantity")
    out = []
    if "theta_t" in s.index:
        r = s.loc["theta_t"]
        out.append(f"At the target thickness foldq gives {r['foldq']:.1f} deg, the paper "
                   f"{r['paper']:.0f} deg (calibrated: the hinge width is fitted to it).")
    if "sample2_theta_avg" in s.index:
        r = s.loc["sample2_theta_avg"]
        out.append(f"Sample 2: foldq {r['foldq']:.1f} deg vs the paper's simulation "
                   f"{r['paper']:.0f} deg and the measured 48.1 deg.")
    out.append(f"The defaults meet {met} of {n} rows of the reproduction bar.")
    return out


def _disc_lines(disc) -> tuple[list[str], list[str]]:
    d = disc.to_dict()
    base = d.get("baseline", {})
    lines = [f"Against the {d.get('n_samples')} measured angles the model is off by "
             f"{base.get('rmse', float('nan')):.1f} deg RMSE (mean bias "
             f"{base.get('bias', float('nan')):+.1f} deg, observed - predicted).",
             f"Discrepancy verdict: {verdict_text(d)}."]
    return lines, caveats(disc, d)


def render_summary(results: dict) -> str:
    """Bullet points: prediction, inputs that matter, distance from paper and measurements."""
    items: list[str] = []
    cav: list[str] = []
    if results.get("uq") is not None:
        items += _uq_lines(results["uq"])
    if results.get("paper") is not None:
        items += _paper_lines(results["paper"])
    if results.get("discrepancy") is not None:
        lines, cav = _disc_lines(results["discrepancy"])
        items += lines
    if not items:
        return ""
    body = "<ul>" + "".join(f"<li>{esc(t)}</li>" for t in items) + "</ul>"
    if cav:
        body += ('<div class="caveat"><b>Caveats of the verdict:</b> '
                 + esc(" ".join(cav)) + "</div>")
    return section("summary", "Summary", f'<div class="summary">{body}</div>')


def bench_section(d: dict) -> str:
    """The fold-model speed table (from ``bench_model.run(...).to_dict()``)."""
    rows = [
        {"quantity": "median time per solve from rest (s)", "value": d["median_s_cold"],
         "target": 0.3},
        {"quantity": "median time per warm-started solve (s)", "value": d["median_s_warm"],
         "target": 0.1},
        {"quantity": "Newton iterations (from rest)", "value": d["newton_iterations_cold"],
         "target": None},
        {"quantity": "degrees of freedom", "value": d["ndof"], "target": None},
        {"quantity": "time per factorisation + solve (s)", "value": d["factorization_s"],
         "target": None},
        {"quantity": "solve time / (iterations x factorisation time)",
         "value": d["floor_ratio_cold"], "target": 4.0},
    ]
    from .html import caption

    return section("speed", "Fold model speed", table(rows) + caption(
        "Wall times of one FE solve on this machine (under whatever load it had); the last "
        "row says how close a solve is to the cost of its linear algebra."))
