"""The fold parameter table (model.params) and the FoldSpec parsed from it."""

from __future__ import annotations

import ast
import dataclasses
import math
from pathlib import Path

import pytest
from foldq import model
from foldq.model import fold, params
from foldq.model.geometry import VARIANTS, HingeGeometry
from foldq.model.materials import Materials, swelling_strain
from foldq.model.mesh import MeshSpec
from foldq.model.solver import SolverOptions
from foldq.model.spec import FoldSpec, parse
from foldq.studies.cli import build_parser

ROOT = Path(__file__).resolve().parent.parent


def test_defaults_come_from_the_table():
    d = model.defaults()
    assert list(d) == [p.name for p in params.TABLE]
    assert d == {p.name: p.default for p in params.TABLE}
    assert fold.PARAMETERS == {p.name: p.unit for p in params.TABLE if p.kind == "float"}
    assert set(fold.OPTIONS) == {"panel", "variant", "bond", "gel_model", "energy", "bc",
                                 "generalized_plane_strain",
                                 "refine"}


def test_spec_defaults_agree_with_the_table():
    g = HingeGeometry()
    for name in ("h_gel", "h_pdms", "hinge_width", "panel_thickness", "strip_length",
                 "variant", "overlap"):
        assert getattr(g, name) == params.default(name), name
    assert g.hinge_width == model.DEFAULT_HINGE_WIDTH == 1.9562
    m = Materials()
    for p in params.TABLE:
        if p.spec == "materials":
            assert getattr(m, p.attr) == p.default, p.name
    # the literal default is the secant reading of the paper's alpha table, to the last bit
    assert params.default("swelling_strain") == swelling_strain("secant")
    assert VARIANTS == params.row("variant").choices


def test_fold_spec_builds_the_same_specs_as_by_hand():
    s = FoldSpec.from_params(h_gel=0.7, E_gel=11, bc="encastre", refine=2,
                             generalized_plane_strain=True)
    # the crown panel: walls at h_pdms + h_gel - 0.2 (model.geometry.wall_height)
    assert s.geometry == HingeGeometry(h_gel=0.7, panel_thickness=0.4 + (0.7 - (1.0 - 0.8)))
    assert FoldSpec.from_params(h_gel=0.7, panel="fixed").geometry == HingeGeometry(h_gel=0.7)
    assert s.materials == Materials(E_gel=11.0)
    assert s.options == SolverOptions(bc="encastre", generalized_plane_strain=True)
    assert s.mesh == MeshSpec().refined(2)
    assert FoldSpec.from_params().mesh == MeshSpec()
    assert isinstance(s["E_gel"], float) and s["refine"] == 2
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.values = ()  # type: ignore[misc]


def test_fold_spec_replace_to_frame_and_parse():
    s = parse({"h_gel": 0.7})
    t = s.replace(h_pdms=0.45)
    assert t["h_gel"] == 0.7 and t["h_pdms"] == 0.45 and s["h_pdms"] == 0.4
    assert parse(s) is s
    assert parse(s, h_gel=0.5)["h_gel"] == 0.5
    frame = t.to_frame()
    assert list(frame["name"]) == [p.name for p in params.TABLE]
    assert frame.set_index("name").loc["h_pdms", "unit"] == "mm"
    with pytest.raises(ValueError, match="h_pdms"):
        s.replace(h_pdms=-1.0)
    assert hash(s) == hash(parse({"h_gel": 0.7}))


def test_solve_spec_equals_keyword_solve():
    m = model.FoldModel(warm=None)
    spec = parse(h_gel=0.8, h_pdms=0.45)
    assert m.solve_spec(spec).angle_deg == m.solve(h_gel=0.8, h_pdms=0.45).angle_deg


def test_reference_warm_start_with_a_non_default_panel():
    # the reference solve uses the default h_pdms (0.4), which has no groove in a 0.3 mm
    # panel: the model falls back to a cold start instead of failing
    p = {"panel_thickness": 0.3, "h_pdms": 0.2, "h_gel": 0.3}
    assert model.FoldModel().angle(**p) == model.FoldModel(warm=None).angle(**p)


def test_cli_angle_flags_are_generated_from_the_table():
    parser = build_parser()
    ns = parser.parse_args(["angle", "--h-gel", "0.7", "--E-gel", "11", "--variant", "overlap",
                            "--refine", "2", "--generalized-plane-strain"])
    assert params.from_namespace(ns) == {"h_gel": 0.7, "E_gel": 11.0, "variant": "overlap",
                                         "generalized_plane_strain": True, "refine": 2}
    ns = parser.parse_args(["angle"])
    assert params.from_namespace(ns) == {}
    sub = parser._subparsers._group_actions[0].choices["angle"]
    flags = {o for a in sub._actions for o in a.option_strings}
    assert {p.flag for p in params.TABLE} <= flags


def _private_imports(path: Path) -> list[str]:
    tree = ast.parse(path.read_text())
    bad = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            bad += [f"{path.name}: from {node.module} import {a.name}" for a in node.names
                    if a.name.startswith("_")]
    return bad


def test_no_private_imports_across_model_modules():
    files = sorted((ROOT / "model").glob("*.py")) + sorted((ROOT / "studies").glob("bench_*.py"))
    assert [b for f in files for b in _private_imports(f)] == []


def test_every_row_is_consistent():
    for p in params.TABLE:
        assert p.check(p.default) == p.default, p.name
        assert p.doc and p.name.isidentifier()
        if p.kind == "float" and p.low is not None:
            assert math.isfinite(p.low)


@pytest.mark.parametrize(
    "params, name, allowed",
    [
        ({"h_gel": 1e-300}, "h_gel", "[0.001, 5] mm"),
        ({"h_pdms": 1e-300}, "h_pdms", "[0.001, 5] mm"),
        ({"hinge_width": 1e-300}, "hinge_width", "[0.001, 20] mm"),
        ({"hinge_width": float("inf")}, "hinge_width", "finite"),
        ({"overlap": 0.0}, "overlap", "[0.001, 100] mm"),
        ({"panel_thickness": 1e-9}, "panel_thickness", "[0.001, 5] mm"),
        # groove depth 0.5 um in the fixed 0.8 mm panel
        ({"h_pdms": 0.7995, "panel": "fixed"}, "h_pdms", "panel_thickness - 0.001"),
        ({"E_gel": True}, "E_gel", "finite number"),
        ({"E_gel": "22"}, "E_gel", "finite number"),
        ({"E_gel": 1e-300}, "E_gel", "[1e-06, 1e+09] kPa"),
        ({"E_pdms": 1e300}, "E_pdms", "[1e-06, 1e+09] kPa"),
        ({"nu_gel": float("nan")}, "nu_gel", "(-1, 0.5)"),
        ({"refine": True}, "refine", "integer in [1, 8]"),
        ({"refine": 2.0}, "refine", "integer in [1, 8]"),
        ({"refine": 9}, "refine", "integer in [1, 8]"),
        ({"generalized_plane_strain": "no"}, "generalized_plane_strain", "True or False"),
        ({"generalized_plane_strain": 1}, "generalized_plane_strain", "True or False"),
        ({"variant": 1}, "variant", "'groove'"),
        ({"bc": None}, "bc", "'symmetry', 'encastre'"),
    ],
)
def test_bad_values_name_the_field_and_the_allowed_range(params, name, allowed):
    with pytest.raises(ValueError, match=name) as info:
        model.fold_angle(**params)
    assert allowed in str(info.value)


def test_numpy_scalars_are_accepted_and_converted():
    import numpy as np

    s = parse(h_gel=np.float64(0.7), refine=np.int64(2), generalized_plane_strain=np.bool_(True),
              E_gel=np.int32(20))
    assert type(s["h_gel"]) is float and type(s["refine"]) is int
    assert s["generalized_plane_strain"] is True and s["E_gel"] == 20.0


def test_thinnest_layers_solve_with_the_thin_layer_scaling():
    # at and just above MIN_LAYER the solve converges and the angle is linear in the gel
    # thickness and in the hinge width (a thin swelling layer bends the strip in proportion)
    m = params.MIN_LAYER
    a1, a2 = model.fold_angle(h_gel=m), model.fold_angle(h_gel=2 * m)
    assert 0.0 < a1 < 0.1 and a2 / a1 == pytest.approx(2.0, rel=0.02)
    w1, w2 = model.fold_angle(hinge_width=m), model.fold_angle(hinge_width=2 * m)
    assert 0.0 < w1 < 0.1 and w2 / w1 == pytest.approx(2.0, rel=0.05)


@pytest.mark.parametrize("argv, field", [
    (["--h-gel", "1e-300"], "h_gel"),
    (["--h-pdms", "1e-300"], "h_pdms"),
    (["--hinge-width", "1e-300", "--json"], "hinge_width"),
    (["--refine", "0"], "refine"),
])
def test_cli_degenerate_geometry_is_exit_2_one_line(capsys, argv, field):
    from foldq.studies.cli import main

    rc = main(["angle", *argv])
    out, err = capsys.readouterr()
    assert rc == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and field in lines[0] and "[" in lines[0]
