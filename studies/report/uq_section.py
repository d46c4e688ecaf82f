"""The fold-angle uncertainty sections, rendered from a :class:`studies.uq_fold.UQFoldResult`."""

from __future__ import annotations

from ..uq_plots import plot_band, plot_mc_hist, plot_sobol
from .html import caption, figure_of, section, table
from .labels import INPUT_LABELS

__all__ = ["render_uq", "NAV", "mc_rows", "top_inputs"]

NAV = (("uq-inputs", "Inputs"), ("mc", "Monte Carlo"), ("band", "Band"), ("sobol", "Sobol"),
       ("dependence", "Correlated thicknesses"), ("pce", "PCE"))


def _inputs(res) -> str:
    f = res.inputs_frame()
    rows = [{"input": r.input, "meaning": INPUT_LABELS.get(r.input, r.label),
             "distribution": r.distribution, "mean": r.mean, "sd": r.sd}
            for r in f.itertuples()]
    return section("uq-inputs", "Uncertain inputs", table(rows) + caption(
        "The distributions sampled by every stage below (mean and sd in the input's units); "
        "they describe printing scatter and material scatter of the paper's samples, not the "
        "choice between model forms."))


def mc_rows(res) -> list[dict]:
    """Mean, sd and quantiles of the Monte Carlo fold angle, with 95 % CIs."""
    mc = res.mc
    rows = [{"statistic": "mean", "fold angle (deg)": float(mc.mean[0]),
             "95 % CI": f"{mc.mean_ci[0, 0]:.2f} to {mc.mean_ci[0, 1]:.2f}"},
            {"statistic": "standard deviation", "fold angle (deg)": float(mc.sd[0]),
             "95 % CI": f"{mc.sd_ci[0, 0]:.2f} to {mc.sd_ci[0, 1]:.2f}"}]
    for i, p in enumerate(mc.quantile_levels):
        ci = mc.quantile_ci[0, i]
        rows.append({"statistic": f"{100 * p:g} % quantile",
                     "fold angle (deg)": float(mc.quantiles[0, i]),
                     "95 % CI": f"{ci[0]:.2f} to {ci[1]:.2f}"})
    return rows


def _mc(res) -> str:
    mc = res.mc
    fig = figure_of(plot_mc_hist, res, alt="Monte Carlo histogram", half=True,
                    text=f"Histogram of the {mc.n_used} successful Monte Carlo fold angles.")
    return section("mc", "Monte Carlo summary of the fold angle", table(mc_rows(res)) + caption(
        f"{mc.n} random draws of the inputs above, {mc.n_failed} without an equilibrium "
        "(dropped); the confidence intervals are those of the estimates from this sample "
        "size, not the spread of the angle.") + fig)


def _band(res) -> str:
    b = res.band.to_frame().reset_index()
    cols = {res.band.sweep_name: "target h_gel (mm)", "mean": "mean (deg)", "sd": "sd (deg)"}
    cols.update({c: f"{c[1:]} % (deg)" for c in b.columns if c.startswith("q")})
    rows = [{cols[k]: v for k, v in r.items() if k in cols} for r in b.to_dict("records")]
    fig = figure_of(plot_band, res.band, alt="fold-angle band vs gel thickness", half=True,
                    text="Predictive band: the fold angle a printed hinge would have at each "
                         "target gel thickness, over printing and material scatter.")
    return section("band", "Fold-angle band vs target gel thickness", fig + table(rows)
                   + caption(f"{res.band.n} runs per thickness; the 5-95 % band is the range "
                             "of 90 % of printed hinges, mean +/- sd its central part."))


def top_inputs(res, n: int = 2) -> list[tuple[str, float]]:
    """The ``n`` inputs with the largest PCE total index (name, ST)."""
    f = res.indices_frame().sort_values("pce_ST", ascending=False)
    return [(r.input, float(r.pce_ST)) for r in f.head(n).itertuples()]


def _sobol(res) -> str:
    s = res.summary()
    f = res.indices_frame()
    rows = [{"input": r.input, "meaning": INPUT_LABELS.get(r.input, r.input),
             "S1 (PCE)": f"{r.pce_S1:.3f} \u00b1 {r.pce_S1_ci:.3f}",
             "ST (PCE)": f"{r.pce_ST:.3f} \u00b1 {r.pce_ST_ci:.3f}",
             "S1 (Saltelli check)": f"{r.saltelli_S1:.3f} \u00b1 {r.saltelli_S1_ci:.3f}",
             "ST (Saltelli check)": f"{r.saltelli_ST:.3f} \u00b1 {r.saltelli_ST_ci:.3f}"}
            for r in f.itertuples()]
    agree = s["pce_within_saltelli_ci"]
    n_agree = sum(v["S1"] + v["ST"] for v in agree.values())
    stop = ("every CI half-width fell below the tolerance"
            if s["saltelli_stopped_by"] == "tolerance" else "its run budget was spent")
    on = ("the Monte Carlo runs" if s.get("pce_design") == "monte_carlo" else "its own design")
    runs = (f"PCE from {s['pce_runs']} FE runs ({on}; the primary estimate); Saltelli "
            f"cross-check from {s['saltelli_runs']} further FE runs, stopped because {stop} "
            f"(tolerance {s['saltelli_tol']:g}). ")
    if s.get("saltelli_control"):
        runs += (f"The Saltelli estimates use the PCE as a control variate: they are still "
                 f"estimates of the FE model's indices from the FE runs, and their intervals "
                 f"measure how far the PCE's indices can be off (largest half-width "
                 f"{s['saltelli_max_halfwidth']:.3f}; the plain estimators on the same runs: "
                 f"{s['saltelli_max_halfwidth_plain']:.3f}). ")
    runs += (f"The PCE value lies within the Saltelli 95 % CI for {n_agree} of "
             f"{2 * len(agree)} indices.")
    fig = figure_of(plot_sobol, res, alt="Sobol indices",
                    text="First-order (S1) and total (ST) indices by both methods; error bars "
                         "are 95 % confidence intervals.")
    return section("sobol", "Which inputs matter: Sobol indices", table(rows, "sobol") + caption(
        "S1 is the share of the fold-angle variance an input explains alone, ST the share it "
        "explains including its interactions (\u00b1: 95 % CI half-width). " + runs) + fig)


def _dependence(res) -> str:
    d = res.dependence
    if d is None:
        return ""
    f = d.to_frame()
    rows = [{"input": n, "meaning": INPUT_LABELS.get(n, n),
             "Shapley, independent": f"{r.shapley_independent:.3f} \u00b1 "
                                     f"{1.96 * r.shapley_independent_se:.3f}",
             "Shapley, correlated thicknesses": f"{r.shapley_correlated:.3f} \u00b1 "
                                                f"{1.96 * r.shapley_correlated_se:.3f}"}
            for n, r in zip(f.index, f.itertuples(), strict=True)]
    g = d.grouped_frame().loc["printing"]
    return section("dependence", "Sensitivity with the printed thicknesses correlated",
                   table(rows) + caption(
        f"The five prints' gel and PDMS thicknesses are correlated (r = {d.correlation:.2f} "
        "from five samples: a rough estimate). Sobol indices above assume independent inputs; "
        "Shapley effects share the variance fairly under dependence (they sum to 1). Computed "
        "on the PCE surrogate by Monte Carlo (\u00b1: 95 % interval). Both thicknesses "
        f"together as one printing group explain S1 = {g['S1']:.3f} \u00b1 "
        f"{1.96 * g['S1_se']:.3f} of the variance under the correlation."))


def _pce(res) -> str:
    s = res.summary()
    rows = [{"quantity": "polynomial order (chosen by leave-one-out error)",
             "value": s["pce_order"]},
            {"quantity": "hyperbolic truncation q", "value": s["pce_cross_truncation"]},
            {"quantity": "leave-one-out error (relative to the variance)",
             "value": s["pce_loo_error"]},
            {"quantity": "leave-one-out RMSE (deg)", "value": s["pce_loo_rmse_deg"]},
            {"quantity": "FE runs", "value": s["pce_runs"]}]
    return section("pce", "Accuracy of the PCE surrogate", table(rows) + caption(
        "The leave-one-out error is the mean squared error of predicting each FE run from a "
        "fit without it, divided by the variance of the runs: a small value means the PCE "
        "indices can be trusted."))


def render_uq(res) -> str:
    """Every UQ section of the page."""
    return _inputs(res) + _mc(res) + _band(res) + _sobol(res) + _dependence(res) + _pce(res)
