"""Cross-section variants of the model-form study (issue 10): each with a limit it must reach."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from foldq.model.analytic import timoshenko_curvature
from foldq.model.fold import FoldModel, solve_fold
from foldq.model.geometry import HingeGeometry
from foldq.model.mesh import build_mesh
from foldq.studies.bench_limits import fe_curvature
from foldq.studies.hypotheses import (
    HypothesesConfig,
    Variant,
    choose_default,
    experimental_angles,
)

SAMPLES = ((0.923, 0.492), (0.779, 0.473), (0.828, 0.470), (0.586, 0.369), (0.640, 0.394))


def test_bridge_margin_carries_no_moment():
    """The bare PDMS beyond the gel is load-free, so the angle does not depend on its length
    (as long as the gel's end face does not reach the panel wall)."""
    a = [FoldModel(warm=None).angle(variant="bridge", hinge_width=2.5, bridge_margin=m)
         for m in (0.6, 1.2)]
    assert a[0] > 20.0
    assert a[0] == pytest.approx(a[1], abs=0.05)


def test_bridge_long_gel_bends_at_timoshenko_curvature():
    """Beam limit: a 16 mm gel on a thin bridge, small swelling, curvature mid-hinge."""
    eps = 1e-3
    res = solve_fold(variant="bridge", hinge_width=16.0, bridge_margin=0.5, strip_length=20.0,
                     swelling_strain=eps)
    kappa = timoshenko_curvature(0.6, 0.4, 22.0, 2000.0, eps, nu_gel=0.28, nu_pdms=0.49)
    assert fe_curvature(res, x_max=4.0) == pytest.approx(kappa, rel=0.02)


def test_sliding_bond_splits_only_the_wall_nodes():
    g_full = HingeGeometry(hinge_width=2.0)
    g_slide = HingeGeometry(hinge_width=2.0, bond="floor")
    m_full, m_slide = build_mesh(g_full), build_mesh(g_slide)
    p = m_full.mesh.p
    wall = (np.abs(p[0] - 1.0) < 1e-9) & (p[1] > 0.4 + 1e-9) & (p[1] < 0.8 + 1e-9)
    assert m_slide.mesh.p.shape[1] - p.shape[1] == int(wall.sum())
    # restoring the tie (merging coincident vertices) gives back the bonded mesh exactly
    ps, ts = m_slide.mesh.p, m_slide.mesh.t
    key = {tuple(np.round(ps[:, i], 9)): i for i in range(p.shape[1])}
    merged = np.vectorize(lambda i: key[tuple(np.round(ps[:, i], 9))])(ts)
    assert np.array_equal(merged, m_full.mesh.t)


def test_sliding_walls_slide_without_penetrating():
    """The gel slides up the frictionless wall (relative tangential motion), and the contact
    keeps it on its own side of the deformed wall (penetration below the penalty's scale)."""
    res = solve_fold(variant="groove", bond="floor", hinge_width=2.0, h_gel=0.6, h_pdms=0.4)
    n_full = build_mesh(HingeGeometry(hinge_width=2.0)).mesh.p.shape[1]
    p = res.hmesh.mesh.p  # vertex dofs come first in the quadratic basis
    wall = np.flatnonzero((np.abs(p[0, :n_full] - 1.0) < 1e-9) & (p[1, :n_full] > 0.4 - 1e-9)
                          & (p[1, :n_full] < 0.8 + 1e-9))
    top = np.flatnonzero((np.abs(p[1, :n_full] - 0.8) < 1e-9) & (p[0, :n_full] > 1.0 + 1e-9)
                         & (p[0, :n_full] < 3.0))
    chain = np.concatenate([wall[np.argsort(p[1, wall])], top[np.argsort(p[0, top])]])
    xw = res.deformed[:, chain]  # the PDMS surface: wall up, then the panel top
    slip, signed = [], []
    for i in range(n_full, p.shape[1]):  # the gel's copies of the wall vertices
        j = int(np.argmin(np.hypot(*(p[:, :n_full] - p[:, i : i + 1]))))
        assert np.allclose(p[:, j], p[:, i])
        slip.append(np.hypot(*(res.deformed[:, i] - res.deformed[:, j])))
        # signed distance to the deformed PDMS surface, positive on the gel side
        best = np.inf
        for a, b in zip(xw.T[:-1], xw.T[1:], strict=True):
            d, r = b - a, res.deformed[:, i] - a
            t = np.clip(r @ d / (d @ d), 0.0, 1.0)
            dist = np.hypot(*(r - t * d))
            if dist < abs(best):
                best = dist * np.sign(d[0] * r[1] - d[1] * r[0])
        signed.append(best)
    assert len(slip) >= 4
    assert max(slip) > 0.02  # the gel slid along the wall, mm
    assert min(signed) > -0.01  # no penetration beyond the penalty's scale, mm


def test_bonded_groove_unchanged_by_the_variant_options():
    """The default (bonded groove) ignores the bridge and bond options' defaults."""
    a = FoldModel(warm=None).angle()
    b = FoldModel(warm=None).angle(bridge_margin=1.3, bond="full")
    assert a == b


@pytest.mark.parametrize("bad", [dict(bond="glued"), dict(variant="bridge", bridge_margin=0.0),
                                 dict(variant="bilayer", bond="floor")])
def test_variant_options_reject_bad_values(bad):
    with pytest.raises(ValueError):
        HingeGeometry(**bad)


@pytest.mark.slow
@pytest.mark.parametrize("kw", [dict(variant="bridge", hinge_width=2.5595, bridge_margin=0.5)])
def test_variant_converges_at_every_sample(kw):
    fm = FoldModel(warm=None)
    for h_gel, h_pdms in ((0.6, 0.4), *SAMPLES):
        for E in (11.0, 22.0, 33.0):
            assert np.isfinite(fm.angle(h_gel=h_gel, h_pdms=h_pdms, E_gel=E, **kw))


def test_experimental_angles_match_the_shipped_data():
    df = pd.read_csv("studies/data/paper_samples.csv")
    np.testing.assert_allclose(experimental_angles(), df["angle_deg"], atol=0.05)


def _frame(scores, seconds=(0.2, 0.2, 0.2), converged=(True, True, True),
           theta_t=(52.0, 52.0, 52.0)):
    return pd.DataFrame({
        "variant": ["beam", "groove", "other"], "score": [0.1, *scores],
        "seconds_per_solve": [1e-5, *seconds[1:]], "converged_all": [True, *converged[1:]],
        "theta_t": [52.0, *theta_t[1:]],
    })


def test_rule_switches_only_on_a_clear_win():
    assert choose_default(_frame((4.0, 3.0)), "groove")["chosen"] == "other"
    # within 10 %: cannot be told apart, the current default stays
    assert choose_default(_frame((4.0, 3.7)), "groove")["chosen"] == "groove"
    # the beam reference row is never chosen
    assert choose_default(_frame((4.0, 4.5)), "groove")["chosen"] == "groove"


def test_rule_excludes_failed_slow_or_off_target_variants():
    assert choose_default(_frame((4.0, 1.0), converged=(True, True, False)),
                          "groove")["chosen"] == "groove"
    assert choose_default(_frame((4.0, 1.0), seconds=(0, 0.2, 0.9)), "groove")["chosen"] == \
        "groove"
    assert choose_default(_frame((4.0, 1.0), theta_t=(0, 52.0, 49.0)), "groove")["chosen"] == \
        "groove"


def test_config_validates():
    with pytest.raises(ValueError, match="current_default"):
        HypothesesConfig(current_default="nope")
    with pytest.raises(ValueError, match="unknowns"):
        Variant("x", "y", unknowns=("a", "b", "c"))


def test_beam_row_is_the_timoshenko_ratio():
    """The reference row: one length scale set by theta_t = 52, so every angle is
    52 * kappa(h) / kappa(target) (plane strain, nominal moduli)."""
    from foldq.studies.hypotheses import VARIANTS, evaluate

    row = evaluate(next(v for v in VARIANTS if v.beam))
    assert row["theta_t"] == pytest.approx(52.0, abs=1e-3)
    k_t = timoshenko_curvature(0.6, 0.4, 22.0, 2000.0, 0.9016)
    for k, (hg, hp) in enumerate(SAMPLES, start=1):
        ratio = timoshenko_curvature(hg, hp, 22.0, 2000.0, 0.9016) / k_t
        assert row[f"theta_a[{k}]"] == pytest.approx(52.0 * ratio, rel=1e-4)
    assert row["n_failed"] == 0


def test_write_then_load_round_trips(tmp_path):
    from foldq.studies.hypotheses import HypothesesResult, load, write

    rows = tuple({"variant": v, "theta_t": 52.0, "s2_avg": s2, "n_ratios_within": n,
                  "mean_abs_error": e, "converged_all": True, "seconds_per_solve": 0.2,
                  "score": e / 0.058} for v, s2, n, e in (("groove", 37.5, 5, 0.2),
                                                         ("other", 45.0, 8, 0.05)))
    res = HypothesesResult(rows=rows, choice={"chosen": "other", "reason": "r", "eligible": []},
                           config=HypothesesConfig(variants=(Variant("groove", ""),
                                                             Variant("other", ""))))
    back = load(write(res, tmp_path, figure=False))
    assert back.choice["chosen"] == "other"
    pd.testing.assert_frame_equal(back.to_frame(), res.to_frame(), check_dtype=False)
    assert bool(back.to_frame().set_index("variant").loc["other", "goal_ratios"])


# -- panel rules: how the groove walls follow the printed thicknesses ---------------------------

def test_panel_rules_are_the_fixed_groove_with_their_wall_height():
    """'scaled' and 'flush' are the fixed-panel groove with the wall height of their rule,
    exactly: the rule only sets the geometry."""
    fm = FoldModel(warm=None)
    h_gel, h_pdms = SAMPLES[1]
    assert fm.angle(h_gel=h_gel, h_pdms=h_pdms, panel="scaled") == \
        fm.angle(h_gel=h_gel, h_pdms=h_pdms, panel="fixed", panel_thickness=0.8 * h_pdms / 0.4)
    assert fm.angle(h_gel=h_gel, h_pdms=h_pdms, panel="flush") == \
        fm.angle(h_gel=h_gel, h_pdms=h_pdms, panel="fixed", panel_thickness=h_gel + h_pdms)
    assert fm.angle(h_gel=h_gel, h_pdms=h_pdms, panel="crown") == pytest.approx(
        fm.angle(h_gel=h_gel, h_pdms=h_pdms, panel="fixed",
                 panel_thickness=h_gel + h_pdms - 0.2), abs=1e-9)


def test_crown_rule_wall_heights():
    """The crown rule: walls at h_pdms + h_gel - 0.2 (the design crown), the groove at least
    half the gel deep (continuous at h_gel = 0.4), and the design crown follows the nominal
    panel thickness."""
    from foldq.model.geometry import wall_height

    assert wall_height("crown", 0.8, 0.473, 0.779) == pytest.approx(0.473 + 0.779 - 0.2)
    assert wall_height("crown", 0.8, 0.4, 0.4) == pytest.approx(0.6)
    assert wall_height("crown", 0.8, 0.4, 0.3) == pytest.approx(0.4 + 0.15)
    assert wall_height("crown", 0.9, 0.4, 0.6) == pytest.approx(0.9)
    assert wall_height("scaled", 0.8, 0.492, 0.923) == pytest.approx(0.984)


def test_panel_rules_reduce_to_the_fixed_panel_where_they_should():
    """At the design PDMS thickness (0.4 mm) 'scaled' is the 0.8 mm panel; a gel that does
    not stand proud of the panel makes 'flush' the fixed panel."""
    fm = FoldModel(warm=None)
    assert fm.angle(panel="scaled") == fm.angle(panel="fixed")
    assert fm.angle(panel="crown") == fm.angle(panel="fixed")
    assert fm.angle(h_gel=0.3, panel="flush") == fm.angle(h_gel=0.3, panel="fixed")


def test_panel_rule_checks_name_the_field():
    from foldq.model import fold_angle

    with pytest.raises(ValueError, match="panel"):
        fold_angle(panel="raised")
    with pytest.raises(ValueError, match=r"h_pdms must be <= the panel height \(panel='scaled'"):
        fold_angle(panel="scaled", panel_thickness=0.3)
    # the crown walls follow h_pdms + h_gel: past the 5 mm panel limit the message names them
    with pytest.raises(ValueError, match=r"h_pdms \+ h_gel too large for panel='crown'.*5 mm"):
        fold_angle(h_pdms=4.9)
    assert np.isfinite(fold_angle(h_pdms=0.9))  # no groove in a fixed 0.8 mm panel; valid here


def test_confining_the_proud_gel_removes_its_end_loss():
    """The mechanism the panel rules test: with the fixed 0.8 mm panel, sample 2's gel stands
    0.45 mm proud and its free end faces cost hinge length (the angle's intercept in the hinge
    width, angle = slope * (w - loss)); raising the walls to the gel top removes most of it,
    while the slope (the curvature of the bilayer) is the same within 2 %."""
    from foldq.studies.hypotheses import end_losses

    t = end_losses().set_index("case")
    fixed, flush = t.loc["sample 2, fixed panel"], t.loc["sample 2, walls at the gel top (flush)"]
    assert fixed["loss_mm"] > 0.4 and flush["loss_mm"] < 0.2
    assert flush["slope_deg_per_mm"] == pytest.approx(fixed["slope_deg_per_mm"], rel=0.02)


def test_rule_excludes_a_variant_off_on_the_refined_mesh():
    f = _frame((4.0, 1.0))
    f["refine2_gap"] = [np.nan, 0.2, 1.5]
    f["refine2_failed"] = [0, 0, 0]
    assert choose_default(f, "groove")["chosen"] == "groove"
    f["refine2_gap"] = [np.nan, 0.2, 0.3]
    assert choose_default(f, "groove")["chosen"] == "other"
    f["refine2_failed"] = [0, 0, 1]
    assert choose_default(f, "groove")["chosen"] == "groove"


def test_model_form_section_shows_the_written_table_and_its_figure(tmp_path):
    from foldq.studies.hypotheses import HypothesesResult, load, write
    from foldq.studies.report.paper_section import render_model_form

    rows = tuple({"variant": v, "theta_t": 52.0, "s2_avg": s2, "n_ratios_within": n,
                  "mean_abs_error": e, "converged_all": True, "seconds_per_solve": 0.2,
                  "score": e / 0.058, **{f"theta_a[{k}]": s2 + k for k in range(1, 6)}}
                 for v, s2, n, e in (("groove", 37.5, 5, 0.2), ("other", 45.0, 8, 0.05)))
    res = HypothesesResult(rows=rows, choice={"chosen": "other", "reason": "r", "eligible": []},
                           config=HypothesesConfig(variants=(Variant("groove", ""),
                                                             Variant("other", ""))))
    path = write(res, tmp_path, figure=False)
    assert path.read_text().startswith("# provenance: {")
    html = render_model_form(load(path))
    assert "Model form" in html and "<img" in html and "The rule picked: other" in html
    assert "python -m foldq.studies.hypotheses" in render_model_form(None)
