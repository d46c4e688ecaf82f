"""The fold model's parameter table: one row per parameter of :func:`model.fold_angle`.

Everything else is generated from :data:`TABLE`: :func:`defaults`, the per-value checks of
:func:`check_value`, ``fold.PARAMETERS``/``fold.OPTIONS``, the specs built by
:class:`model.spec.FoldSpec` (each row names the spec object and field it feeds) and the flags of
``foldq angle`` (:func:`add_arguments`, :func:`from_namespace`). To add a parameter, add one
:class:`Param` row (and, if it feeds a new kind of spec object, a builder in ``model/spec.py``).

This module imports nothing from the rest of the package, so the spec dataclasses
(``HingeGeometry``, ...) can take their defaults from it.

Mesh-resolvable minima
----------------------
Lengths that are layer thicknesses or widths (``h_gel``, ``h_pdms``, ``hinge_width``,
``overlap``, and the groove depth, the wall height of the ``panel`` rule minus ``h_pdms``
(``model.geometry.wall_height``), checked in ``model.spec``) must be at least
:data:`MIN_LAYER` = 1e-3 mm (1 um). Why this value:

* The mesh has a fixed number of elements per layer (``MeshSpec``: 5 through the PDMS under
  the gel, 5 through the groove, 4 through the gel above the panel, 7 graded along the half
  hinge, the smallest 6.6 % of it), at most multiplied by ``refine <= 8``. A 1 um layer thus
  still has elements of at least ~4e-6 mm, three orders of magnitude above the 1e-9 mm
  tolerance with which the mesh, the boundary conditions and the contact search identify
  nodes; below ~1e-9 mm elements collapse (at 1e-300 mm: zero Jacobian, singular tangent or
  NaN stresses).
* The solver was checked to converge with the expected thin-layer scaling down to 1e-6 mm
  (fold angle proportional to ``h_gel`` and to ``hinge_width``), so 1e-3 mm excludes no
  solvable input, and it is far below any printed layer (the paper's 0.37-0.92 mm, a
  printer's resolution of ~0.01-0.1 mm).
* Thin PDMS (``h_pdms`` below ~0.05 mm at the default gel) is resolvable but folds the strip
  onto itself; the solver then reports ``FoldSolveError`` (self-contact is not modelled).

Moduli
------
Without external loads the displacement depends on the moduli only through their ratio, so
their absolute range only has to keep stresses (of order E times the strain) far from floating
point under- and overflow: ``E_gel`` and ``E_pdms`` in [1e-6, 1e9] kPa (1 mPa to 1 TPa, every
real material inside). Ratios ``E_pdms / E_gel`` beyond ~2e5 (checked: 1e5 solves, 4e5 does
not) are accepted, but Newton then cannot reach its relative tolerance on the soft gel's force
against the stiff PDMS's round-off and the solve reports ``FoldSolveError``; so do Poisson
ratios within ~1e-4 of 0.5 (volumetric locking of the displacement elements) and strong
de-swelling (``swelling_strain`` below ~-0.5).
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Mapping
from dataclasses import dataclass

__all__ = [
    "DEFAULT_HINGE_WIDTH",
    "MAX_MODULUS",
    "MIN_LAYER",
    "MIN_MODULUS",
    "Param",
    "TABLE",
    "add_arguments",
    "check_value",
    "default",
    "defaults",
    "from_namespace",
    "numeric_names",
    "option_names",
    "row",
    "units",
]

#: Default hinge width (mm): the one unpublished geometric quantity, calibrated so that the
#: target geometry (h_gel 0.6, h_pdms 0.4 mm) with the paper's average properties and the
#: default model choices (groove, contact, secant swelling 0.9016, energy per swollen volume)
#: folds to the paper's theta_t = 52 deg. The panel rule does not enter: at the target every
#: rule gives the 0.8 mm panel (``model.geometry.wall_height``). Reproduce with
#: ``studies.calibrate.calibrate(CalibrationConfig(names=("hinge_width",), start=(2.0,),
#: lower=(0.5,), upper=(9.9,), fixed=(("variant", "groove"),)))`` (1.95619 mm, 11 solves).
DEFAULT_HINGE_WIDTH = 1.9562

#: Smallest layer thickness or width the default mesh resolves (mm); see the module docstring.
MIN_LAYER = 1e-3
#: Bounds of the Young's moduli (kPa); see the module docstring.
MIN_MODULUS, MAX_MODULUS = 1e-6, 1e9

_KINDS = ("float", "int", "bool", "choice")


@dataclass(frozen=True)
class Param:
    """One parameter of the fold model.

    Attributes
    ----------
    name : str
        Keyword of :func:`model.fold_angle`.
    unit : str
        Unit ("-" for dimensionless, "" for choices and flags).
    default : float, int, bool or str
    doc : str
        One line: what it is (and where its default comes from).
    kind : {"float", "int", "bool", "choice"}
    low, high : float, optional
        Bounds of a number (None: unbounded on that side).
    low_open, high_open : bool
        Whether the bound itself is excluded.
    choices : tuple of str
        Allowed values of a ``"choice"``.
    spec : str
        Spec object the value feeds (``"geometry"``, ``"materials"``, ``"options"``, ``"mesh"``),
        built by ``model.spec``; empty: read from the FoldSpec's values only.
    field : str, optional
        Field name on that object (default: ``name``).
    """

    name: str
    unit: str
    default: object
    doc: str
    kind: str = "float"
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple = ()
    spec: str = ""
    field: str | None = None

    def __post_init__(self):
        if self.kind not in _KINDS:
            raise ValueError(f"Param {self.name}: kind must be one of {_KINDS}, got {self.kind!r}")
        if self.kind == "choice" and self.default not in self.choices:
            raise ValueError(f"Param {self.name}: default {self.default!r} not in choices")

    @property
    def attr(self) -> str:
        """Field name on the spec object."""
        return self.field or self.name

    @property
    def flag(self) -> str:
        """Command-line flag of ``foldq angle`` (``--h-gel``, ``--E-gel``, ...)."""
        return "--" + self.name.replace("_", "-")

    def allowed(self) -> str:
        """The allowed values in words, e.g. ``"a number in [0.001, 5] mm"``."""
        if self.kind == "bool":
            return "True or False"
        if self.kind == "choice":
            return "one of " + ", ".join(repr(c) for c in self.choices)
        what = "an integer" if self.kind == "int" else "a finite number"
        if self.low is None and self.high is None:
            rng = ""
        else:
            lo = "-inf" if self.low is None else f"{self.low:g}"
            hi = "inf" if self.high is None else f"{self.high:g}"
            lb = "(" if self.low_open or self.low is None else "["
            rb = ")" if self.high_open or self.high is None else "]"
            rng = f" in {lb}{lo}, {hi}{rb}"
        unit = f" {self.unit}" if self.unit not in ("", "-") else ""
        return f"{what}{rng}{unit}"

    def check(self, value):
        """``value`` converted to the parameter's type; ValueError naming the field otherwise."""
        if self.kind == "choice":
            if not isinstance(value, str) or value not in self.choices:
                raise ValueError(f"{self.name} must be {self.allowed()}, got {value!r}")
            return value
        if self.kind == "bool":
            if type(value).__name__ not in ("bool", "bool_"):  # bool or numpy.bool_
                raise ValueError(f"{self.name} must be {self.allowed()}, got {value!r}")
            return bool(value)
        if isinstance(value, bool) or type(value).__name__ == "bool_" or not _is_number(value):
            raise ValueError(f"{self.name} must be {self.allowed()}, got {value!r}")
        if self.kind == "int":
            if not _is_integer(value):
                raise ValueError(f"{self.name} must be {self.allowed()}, got {value!r}")
            v = int(value)
        else:
            v = float(value)
            if not math.isfinite(v):
                raise ValueError(f"{self.name} must be {self.allowed()}, got {value!r}")
        if self.low is not None and (v < self.low or (self.low_open and v == self.low)):
            raise ValueError(f"{self.name} must be {self.allowed()}, got {value!r}")
        if self.high is not None and (v > self.high or (self.high_open and v == self.high)):
            raise ValueError(f"{self.name} must be {self.allowed()}, got {value!r}")
        return v

    def to_dict(self) -> dict:
        return {
            "name": self.name, "unit": self.unit, "default": self.default, "kind": self.kind,
            "allowed": self.allowed(), "doc": self.doc,
        }


def _is_number(v) -> bool:
    # int, float and numpy scalars (np.integer, np.floating) without importing numpy
    return isinstance(v, int | float) or (
        hasattr(v, "dtype") and getattr(v, "shape", None) == () and v.dtype.kind in "iuf"
    )


def _is_integer(v) -> bool:
    return isinstance(v, int) or (hasattr(v, "dtype") and v.dtype.kind in "iu")


_MM = {"unit": "mm", "kind": "float"}

#: The parameter table (order: geometry, materials, model choices).
TABLE: tuple[Param, ...] = (
    # order kept from the original defaults() (it fixes the order of result dicts)
    Param("h_gel", default=0.6, low=MIN_LAYER, high=5.0, spec="geometry", **_MM,
          doc="gel thickness in the hinge, from the groove floor (paper's h1; target 0.6)"),
    Param("h_pdms", default=0.4, low=MIN_LAYER, high=5.0, spec="geometry", **_MM,
          doc="PDMS thickness under the gel (paper's h2; target 0.4); < panel_thickness"),
    Param("hinge_width", default=DEFAULT_HINGE_WIDTH, low=MIN_LAYER, high=20.0,
          spec="geometry", **_MM,
          doc="gel length along the strip (not published; calibrated to theta_t = 52 deg)"),
    # moduli: see "Moduli" in the module docstring
    Param("E_gel", "kPa", 22.0, "swollen gel Young's modulus at 22 C (paper: 22 +/- 11)",
          low=MIN_MODULUS, high=MAX_MODULUS, spec="materials"),
    Param("E_pdms", "kPa", 2000.0, "PDMS Young's modulus (paper: 2000 +/- 188)",
          low=MIN_MODULUS, high=MAX_MODULUS, spec="materials"),
    Param("nu_gel", "-", 0.28, "gel Poisson ratio at 22 C (paper: 0.28 +/- 0.015)",
          low=-1.0, high=0.5, low_open=True, high_open=True, spec="materials"),
    Param("nu_pdms", "-", 0.49, "PDMS Poisson ratio (literature: 0.49)",
          low=-1.0, high=0.5, low_open=True, high_open=True, spec="materials"),
    # = materials.swelling_strain("secant"), checked by tests/test_model_params.py
    Param("swelling_strain", "-", 0.9016,
          "free linear swelling strain of the gel from 45 C to 22 C (secant reading)",
          low=-0.9, high=3.0, low_open=True, high_open=True, spec="materials"),
    Param("pdms_swelling_strain", "-", 0.0, "free linear swelling strain of the PDMS",
          low=-0.9, high=3.0, low_open=True, high_open=True, spec="materials"),
    Param("panel_thickness", default=0.8, low=MIN_LAYER, high=5.0, spec="geometry", **_MM,
          doc="thickness of the PDMS panels (paper: 0.8)"),
    Param("strip_length", default=20.0, low=2.0, high=200.0, low_open=True,
          spec="geometry", **_MM, doc="total strip length (paper: 20)"),
    Param("overlap", default=0.5, low=MIN_LAYER, high=100.0, spec="geometry", **_MM,
          doc="gel overhang over each panel (variant 'overlap' only)"),
    Param("bridge_margin", default=0.5, low=MIN_LAYER, high=100.0, spec="geometry", **_MM,
          doc="bare thinned PDMS beyond each gel end (variant 'bridge' only)"),
    Param("panel", "", "crown", "how the PDMS panel next to the hinge (the groove walls) follows "
          "the printed thicknesses: 'fixed' panel_thickness; 'scaled' with h_pdms, "
          "panel_thickness * h_pdms / 0.4 (the whole PDMS print over- or under-extruded alike); "
          "'crown' so that the gel crowns the groove by the design's 0.2 mm; 'flush' raised to the "
          "gel top (see model.geometry.wall_height)", kind="choice",
          choices=("fixed", "scaled", "crown", "flush"), spec="geometry"),
    Param("variant", "", "groove", "hinge cross-section (see model.geometry)", kind="choice",
          choices=("groove", "overlap", "bridge", "bilayer"), spec="geometry"),
    Param("bond", "", "full", "gel bonded to every PDMS face ('full') or to the groove floor "
          "only, walls and cap sliding ('floor')", kind="choice", choices=("full", "floor"),
          spec="geometry"),
    Param("gel_model", "", "thermal", "gel constitutive model: the paper's thermal analogy or "
          "the Flory-Rehner field theory (model.gel_field)", kind="choice",
          choices=("thermal", "field"), spec="materials"),
    Param("energy", "", "swollen", "hyperelastic energy per swollen or per reference volume",
          kind="choice", choices=("swollen", "reference"), spec="materials"),
    Param("bc", "", "symmetry", "boundary condition on the symmetry plane (see SolverOptions)",
          kind="choice", choices=("symmetry", "encastre"), spec="options"),
    Param("generalized_plane_strain", "", False,
          "solve for a uniform out-of-plane stretch instead of plane strain", kind="bool",
          spec="options"),
    Param("refine", "", 1, "mesh refinement factor (every element count times refine)",
          kind="int", low=1, high=8, spec="mesh"),
)

_BY_NAME = {p.name: p for p in TABLE}
if len(_BY_NAME) != len(TABLE):  # pragma: no cover - a programming error in the table
    raise RuntimeError("duplicate parameter names in model.params.TABLE")


def row(name: str) -> Param:
    """The table row of ``name``; ValueError listing the names otherwise."""
    try:
        return _BY_NAME[name]
    except KeyError:
        raise ValueError(f"unknown parameter {name!r}; allowed: {list(_BY_NAME)}") from None


def default(name: str):
    """Default value of one parameter."""
    return row(name).default


def defaults() -> dict:
    """Every default parameter of :func:`model.fold_angle` (physical values and model choices)."""
    return {p.name: p.default for p in TABLE}


def numeric_names() -> tuple[str, ...]:
    """Names of the float parameters (the physical values a study may vary)."""
    return tuple(p.name for p in TABLE if p.kind == "float")


def option_names() -> tuple[str, ...]:
    """Names of the model choices (choices, flags and integers)."""
    return tuple(p.name for p in TABLE if p.kind != "float")


def units() -> dict[str, str]:
    """``{name: unit}`` of the float parameters."""
    return {p.name: p.unit for p in TABLE if p.kind == "float"}


def check_value(name: str, value):
    """One value checked and converted (float, int, bool or str) against its row."""
    return row(name).check(value)


def check_values(params: Mapping) -> dict:
    """Every parameter checked on its own, defaults filled in (cross-field rules: model.spec).

    Raises
    ------
    ValueError
        Unknown names, or a value of the wrong type or outside its range (naming the field
        and the allowed values).
    """
    unknown = [k for k in params if k not in _BY_NAME]
    if unknown:
        raise ValueError(f"unknown parameter(s) {sorted(map(str, unknown))}; "
                         f"allowed: {list(_BY_NAME)}")
    out = defaults()
    for k, v in params.items():
        out[k] = _BY_NAME[k].check(v)
    return out


# ---------------------------------------------------------------- command line
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add one flag per table row to ``parser`` (the ``foldq angle`` subcommand).

    Every flag defaults to None (not given: the model default); values are converted by
    argparse (float, int, choice, ``--x/--no-x`` for flags) and checked by the model.
    """
    for p in TABLE:
        help_ = f"{p.doc}; {p.allowed()} (default {p.default!r})".replace("%", "%%")
        if p.kind == "bool":
            parser.add_argument(p.flag, dest=p.name, action=argparse.BooleanOptionalAction,
                                default=None, help=help_)
        elif p.kind == "choice":
            parser.add_argument(p.flag, dest=p.name, choices=p.choices, default=None,
                                help=help_)
        else:
            metavar = "N" if p.kind == "int" else (p.unit.upper() if p.unit not in ("", "-")
                                                   else "X")
            parser.add_argument(p.flag, dest=p.name, type=int if p.kind == "int" else float,
                                default=None, metavar=metavar, help=help_)


def from_namespace(ns: argparse.Namespace) -> dict:
    """The fold parameters given on the command line (flags left at None are omitted)."""
    return {p.name: getattr(ns, p.name) for p in TABLE
            if getattr(ns, p.name, None) is not None}
