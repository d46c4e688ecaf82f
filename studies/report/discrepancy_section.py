"""The model-discrepancy section, rendered from a :class:`studies.discrepancy.DiscrepancyResult`,
with the caveats and the strength of the evidence beside the verdict."""

from __future__ import annotations

import io
from pathlib import Path

from .. import data
from .html import caption, esc, figure, section, table

__all__ = ["render_discrepancy", "caveats", "verdict_text", "NAV"]

NAV = (("discrepancy", "Discrepancy"),)


def _reconstructed(res) -> int | None:
    """How many samples are reconstructed, not measured (None: unknown, a user's file)."""
    src = res.config.data
    if isinstance(src, str | Path) and Path(src).resolve() == data.PAPER_SAMPLES_CSV.resolve():
        return len(data.SAMPLES) - 1  # only sample 2's angle is published
    return None


def verdict_text(d: dict) -> str:
    cause = d.get("cause")
    if not cause:
        return "no single mechanism explains the residuals better than the baseline"
    cand = next((c for c in d.get("candidates", []) if c.get("name") == cause), {})
    est = ", ".join(f"{k} = {v:.3g}" for k, v in (cand.get("params") or {}).items())
    text = f"the best-supported hidden mechanism is {cause}" + (f" ({est})" if est else "")
    alike = [c for c in d.get("indistinguishable") or [] if c != cause]
    if alike:
        text += (f"; the data cannot tell it apart from {', '.join(alike)} (AICc within 2), "
                 "so the verdict names a family of explanations, not one cause")
    return text


def caveats(res, d: dict) -> list[str]:
    """Plain sentences on how far the verdict can be trusted."""
    n = int(d.get("n_samples", 0))
    out = [f"Based on {n} samples."]
    rec = _reconstructed(res)
    if rec:
        out.append(f"{rec} of the {n} experimental angles are reconstructed from the paper's "
                   "Table 2 (its simulated angles divided by 1 + its reported error), so they "
                   "carry the paper's own model, not independent measurements.")
    cause = d.get("cause")
    cand = next((c for c in d.get("candidates", []) if c.get("name") == cause), None)
    if cand:
        bounds = [k for k, v in (cand.get("ci_at_bound") or {}).items() if any(v)]
        at_bound = cand.get("at_bound")  # per parameter: its interval ends on a bound
        if isinstance(at_bound, dict):
            bounds = bounds or [k for k, v in at_bound.items() if v]
        elif at_bound:
            bounds = bounds or ["the estimate"]
        if bounds:
            out.append(f"The confidence interval of {', '.join(bounds)} reaches the search "
                       "bound: the value is not identified by the data, only bounded.")
        ci = cand.get("loo_rmse_ci")
        if ci and None not in ci:
            out.append(f"Leave-one-out RMSE with the mechanism: {cand.get('loo_rmse', 0):.2f}"
                       f" deg (bootstrap 95 % CI {ci[0]:.2f} to {ci[1]:.2f} deg).")
    ev = d.get("evidence")
    if isinstance(ev, dict):
        out += [str(c) for c in ev.get("caveats") or () if str(c) not in " ".join(out)]
        if ev.get("truncated") and not any("search bound" in c for c in out):
            out.append(f"The interval of {', '.join(ev['truncated'])} ends on the search bound: "
                       "the data allow values beyond the range searched.")
        det = (ev.get("detectable") or {}).get(cause or "")
        if ev.get("power") and det:
            lo, hi = det
            side = " or ".join(f"{v:.3g}" for v in (lo, hi) if v is not None)
            if side:
                out.append(f"Power: with {n} samples, {cause} is detected with probability "
                           f"{100 * ev['power']:.0f} % only beyond {side}.")
    if n < 10 or rec:
        out.append("With so few samples this is a hypothesis to test with new hinges, not a "
                   "finding; a pattern this strong can arise by chance when several mechanisms "
                   "are tried.")
    return out


def _pyplot_png(make, *args) -> bytes:
    import matplotlib.pyplot as plt

    fig = make(*args)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    plt.close(fig)
    return buf.getvalue()


def _figures(res) -> str:
    from foldq.uq.discrepancy import plots as dp

    diag = res.diagnosis
    out = ""
    for make, alt, text in (
            (dp.plot_predicted_vs_observed, "predicted vs observed",
             "Predicted vs observed fold angle (deg, equal axes) for the baseline model and "
             "the model with the retained mechanism; points on the diagonal are exact."),
            (dp.plot_residuals, "residuals", "Baseline residuals (observed - predicted, deg) "
             "against each covariate; a trend points to a missing mechanism."),
            (dp.plot_ranking, "ranking", "Candidate mechanisms ranked by AICc and by "
             "leave-one-out RMSE.")):
        try:
            out += figure(_pyplot_png(make, diag), alt, text)
        except Exception as err:  # noqa: BLE001 - a figure problem must not hide the verdict
            out += f'<p class="error">figure {esc(alt)}: {esc(str(err))}</p>'
    return out


def render_discrepancy(res) -> str:
    """The discrepancy section of the page."""
    d = res.to_dict()
    cav = "".join(f"<li>{esc(c)}</li>" for c in caveats(res, d))
    base = d.get("baseline", {})
    brow = [{"quantity": "RMSE (deg)", "value": base.get("rmse")},
            {"quantity": "mean bias, observed - predicted (deg)", "value": base.get("bias")},
            {"quantity": "mean |error| (%)", "value": base.get("mean_abs_pct")},
            {"quantity": "share of samples inside the 90 % band", "value": base.get("coverage")}]
    rows = [{"mechanism": c.get("name"), "estimate": ", ".join(
                f"{k} = {v:.3g}" for k, v in (c.get("params") or {}).items()),
             "AICc": c.get("aicc"), "Akaike weight": c.get("akaike_weight"),
             "LOO RMSE (deg)": c.get("loo_rmse"), "LR p (Holm)": c.get("p_adjusted")}
            for c in d.get("candidates", [])]
    body = (f'<p class="verdict"><b>Verdict:</b> {esc(verdict_text(d))}.</p>'
            f'<div class="caveat"><b>How strong is this?</b><ul>{cav}</ul></div>'
            "<h3>Baseline model against the measurements</h3>" + table(brow)
            + caption("How far the fold model at its defaults is from the measured angles.")
            + "<h3>Candidate mechanisms</h3>" + table(rows)
            + caption("Each candidate adds one physical effect with one free parameter, fitted "
                      "to the same samples; lower AICc and LOO RMSE are better, the LR p-value "
                      "is corrected for trying several candidates.")
            + f"<pre>{esc(res.diagnosis.summary)}</pre>" + _figures(res))
    return section("discrepancy", "Model discrepancy: the model against the measurements", body)
