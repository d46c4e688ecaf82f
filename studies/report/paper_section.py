"""The reproduction sections, rendered from a :class:`studies.paper_tables.PaperResult`."""

from __future__ import annotations

from ..paper_plots import plot_deformed, plot_thickness
from .html import caption, esc, figure_of, frame_rows, section, table
from .labels import THETA_A_READING_TEXT, quantity

__all__ = ["render_paper", "render_model_form", "NAV", "bar_counts"]

NAV = (("reproduction", "Reproduction"), ("bar", "Bar"), ("fold-figures", "Figures"),
       ("model-form", "Model form"))

_T2 = {"sample": "sample", "h_gel": "h_gel (mm)", "h_pdms": "h_pdms (mm)",
       "theta_min": "foldq min E (deg)", "theta_avg": "foldq avg E (deg)",
       "theta_max": "foldq max E (deg)", "ratio_min": "ratio min/avg", "ratio_min_paper":
       "paper ratio min/avg", "ratio_max": "ratio max/avg", "ratio_max_paper":
       "paper ratio max/avg", "theta_exp": "experimental (deg)", "error_avg": "foldq error",
       "error_avg_paper": "paper error"}
_EFFECTS = {"setting": "setting", "defensible": "defensible", "theta_t": "theta_t (deg)",
            "s2_min": "sample 2 min E (deg)", "s2_avg": "sample 2 avg E (deg)",
            "s2_max": "sample 2 max E (deg)", "max_ratio_gap": "worst ratio gap",
            "n_failed": "failed solves"}


def bar_counts(res) -> tuple[int, int]:
    """(rows the defaults meet, rows) of the reproduction bar."""
    return int(res.bar["pass"].sum()), len(res.bar)


def _summary(res) -> str:
    rows = [{"quantity": quantity(r["quantity"]), "paper": r["paper"], "foldq": r["foldq"],
             "foldq - paper": r["gap"]} for r in res.summary.to_dict("records")]
    half = (len(rows) + 1) // 2 if len(rows) > 30 else len(rows)
    reading = res.provenance.get("theta_a_reading", {}).get("name", "")
    body = ("<div class='cols'>" + "".join(table(rows[i:i + half], "repro")
                                            for i in range(0, len(rows), half)) + "</div>"
            + caption("The paper's numbers beside foldq's at the model defaults (a dash: the "
                      "paper gives no number). Experimental angles other than sample 2's are "
                      "reconstructed from Table 2, so the error rows compare with the paper's "
                      "own model, not with independent measurements.")
            + f"<p>Reading of the paper's garbled theta_a list: "
              f"{esc(THETA_A_READING_TEXT.get(reading, reading))}.</p>")
    t2 = frame_rows(res.table2, _T2)
    body += ("<h3>Table 2 at the model defaults</h3>" + table(t2)
             + caption("Per printed sample: foldq's angles with the min / avg / max gel "
                       "modulus, the angle ratios beside the paper's, and the relative error "
                       "against the experimental angle."))
    return section("reproduction", "Reproduction of Zhao et al. 2022", body)


def _bar(res) -> str:
    rows = []
    for r in res.bar.to_dict("records"):
        closest = "" if r["pass"] else r["closest_setting"]
        if closest and not r["closest_defensible"]:
            closest += " (not defensible)"
        rows.append({"row": quantity(r["row"]), "paper": r["paper"], "tolerance": r["tol"],
                     "foldq defaults": r["defaults"], "gap": r["gap"],
                     "defaults meet the bar": r["pass"], "closest setting": closest,
                     "its value": None if r["pass"] else r["closest_value"],
                     "why": r["reason"]})
    met, n = bar_counts(res)
    body = table(rows) + caption(
        f"The defaults meet {met} of {n} rows (theta_t within 1 deg, sample 2 within 2 deg, "
        "ratios within 0.04). Where they miss, the closest setting with theta_t still within "
        "its bar is named; one marked 'not defensible' uses a swelling strain that contradicts "
        "the measured free swelling, so its match is not evidence for the model.")
    eff = frame_rows(res.effects, _EFFECTS)
    body += ("<h3>One change at a time from the defaults</h3>" + table(eff)
             + caption("Each row changes one modelling choice and re-solves every case; "
                       "'failed solves' are cases without an equilibrium, recorded, not "
                       "raised."))
    if len(res.failures):
        fails = frame_rows(res.failures, {"setting": "setting", "case": "case",
                                          "E_gel": "E_gel (kPa)", "reason": "reason"})
        body += ("<h3>Failed solves</h3>" + table(fails)
                 + caption("Solves that found no equilibrium; their angles are left out."))
    return section("bar", "Reproduction bar", body)


def _figures(res) -> str:
    figs = figure_of(plot_thickness, res, alt="fold angle vs thickness", text=(
        "Fold angle at the model defaults vs gel thickness (at the target h_pdms and at the "
        "printed samples' mean h_pdms) and vs PDMS thickness; each sample is shown at its own "
        "h_pdms beside its experimental angle (sample 2 measured, the others reconstructed)."))
    if res.deformed:
        figs += figure_of(plot_deformed, res.deformed, alt="deformed hinges", text=(
            "Deformed hinges at the target thickness and for sample 2, coloured by the "
            "vertical displacement; axes in mm, shown at true scale."))
    return section("fold-figures", "Fold angle and deformed shapes", figs)


_HYP = {"variant": "variant", "description": "hypothesis", "calibrated": "calibrated (mm)",
        "theta_t": "theta_t (deg)", "s2_min": "sample 2 min E (deg)",
        "s2_avg": "sample 2 avg E (deg)", "s2_max": "sample 2 max E (deg)",
        "n_ratios_within": "ratios within 0.04 (of 10)", "mean_abs_error": "mean |error|",
        "score": "V", "n_failed": "failed solves", "refine2_gap": "refine-2 change (deg)",
        "seconds_per_solve": "s per solve", "chosen_default": "rule's pick"}


def render_model_form(hyp) -> str:
    """The model-form study (``studies.hypotheses``) from its written table, or a pointer."""
    if hyp is None:
        return section("model-form", "Model form: which hinge cross-section?", (
            "<p>No model-form table in this results folder; run <code>python -m "
            "foldq.studies.hypotheses</code> (a few minutes) and rebuild the report.</p>"))
    from ..hypotheses import plot

    df = hyp.to_frame()
    rows = frame_rows(df, _HYP)
    body = table(rows) + caption(
        "Each hypothesis is a model option calibrated on theta_t = 52 deg alone (one unknown, "
        "the hinge width; the cap: two, on theta_t and sample 2), then judged on data it did "
        "not see: the ten Table-2 modulus ratios and the five experimental angles, four of "
        "them reconstructed from the paper's own simulations (so 'mean |error|' partly "
        "measures the distance to the paper's model). V is the rule's validation score "
        "(lower is better); the rule's pick becomes the model default only if it beats the "
        "round-1 default by more than 10 %. 'beam' is a Timoshenko reference, not a model "
        f"option. The rule picked: {hyp.choice.get('chosen', '')}.")
    body += figure_of(plot, hyp, alt="fold angle vs sample per hypothesis", text=(
        "Fold angle at the average gel modulus for the five printed samples: the experiment "
        "(sample 2 measured, the others reconstructed), the paper's Abaqus angles, the beam "
        "reference and every hypothesis (thick line: the rule's pick)."))
    return section("model-form", "Model form: which hinge cross-section?", body)


def render_paper(res, hypotheses=None) -> str:
    """Every reproduction section of the page (``hypotheses``: a written model-form table)."""
    return _summary(res) + _bar(res) + _figures(res) + render_model_form(hypotheses)


