"""Fold parameters parsed once into a frozen :class:`FoldSpec` (geometry, materials, solver
options and mesh spec) that is passed down to the solver.

The per-value rules come from the table in :mod:`model.params`; this module adds the rules that
involve several fields (a groove needs a depth, ...) and builds the spec objects, each row of the
table naming the object (``Param.spec``) and field it feeds.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import pandas as pd

from . import params as _params
from .geometry import HingeGeometry, hinge_geometry, wall_height
from .materials import Materials
from .mesh import MeshSpec
from .solver import SolverOptions

__all__ = ["FoldSpec", "parse"]


def _mesh_spec(refine: int = 1) -> MeshSpec:
    spec = MeshSpec()
    return spec.refined(int(refine)) if refine > 1 else spec


def _options(**kw) -> SolverOptions:
    return SolverOptions(**kw)


#: Builder of every spec object named in ``Param.spec``: called with the rows' values as keywords.
BUILDERS: dict[str, Callable[..., object]] = {
    "geometry": hinge_geometry,
    "materials": Materials,
    "options": _options,
    "mesh": _mesh_spec,
}


def _cross_checks(v: dict) -> None:
    """Rules between fields that the mesh needs (message names the field and the bound)."""
    if v["variant"] != "bilayer":
        wall = wall_height(v["panel"], v["panel_thickness"], v["h_pdms"], v["h_gel"])
        top = _params.row("panel_thickness").high
        if wall > top:
            raise ValueError(
                f"h_pdms + h_gel too large for panel={v['panel']!r}: its walls would stand "
                f"{wall:g} mm high, above the {top:g} mm panel_thickness limit (got h_pdms = "
                f"{v['h_pdms']!r}, h_gel = {v['h_gel']!r} mm; panel='fixed' keeps the walls at "
                f"panel_thickness)")
        if wall - v["h_pdms"] < _params.MIN_LAYER:
            what = ("panel_thickness" if v["panel"] == "fixed"
                    else f"the panel height (panel={v['panel']!r}: walls {wall:g} mm)")
            raise ValueError(
                f"h_pdms must be <= {what} - {_params.MIN_LAYER:g} = "
                f"{wall - _params.MIN_LAYER:g} mm (the groove needs a depth "
                f"the mesh resolves), got {v['h_pdms']!r}"
            )


@dataclass(frozen=True)
class FoldSpec:
    """Every input of one fold solve, checked once.

    Build it with :meth:`from_params` (or :func:`parse`); vary it with :meth:`replace`.

    Attributes
    ----------
    values : tuple of (str, value)
        Every parameter of the table (defaults filled in, converted to float/int/bool/str),
        in table order.
    geometry : HingeGeometry
    materials : Materials
    options : SolverOptions
    mesh : MeshSpec
    """

    values: tuple[tuple[str, object], ...]
    geometry: HingeGeometry = field(repr=False)
    materials: Materials = field(repr=False)
    options: SolverOptions = field(repr=False)
    mesh: MeshSpec = field(repr=False)

    @classmethod
    def from_params(cls, params: Mapping | None = None, /, **kw) -> FoldSpec:
        """Check ``params`` (and keywords) against the table and build the specs.

        Raises
        ------
        ValueError
            Unknown names, values of the wrong type or outside their range, or inconsistent
            fields; the message names the field and the allowed range.
        """
        given = {**(params or {}), **kw}
        v = _params.check_values(given)
        _cross_checks(v)
        groups: dict[str, dict] = {name: {} for name in BUILDERS}
        for p in _params.TABLE:
            if p.spec:
                groups[p.spec][p.attr] = v[p.name]
        built = {name: BUILDERS[name](**kw) for name, kw in groups.items()}
        return cls(values=tuple(v.items()), **built)

    @property
    def params(self) -> dict:
        """The values as a new dict (``model.fold_angle`` keywords)."""
        return dict(self.values)

    def __getitem__(self, name: str):
        for k, val in self.values:
            if k == name:
                return val
        raise KeyError(name)

    def replace(self, **changes) -> FoldSpec:
        """A new spec with some values changed (checked again)."""
        return FoldSpec.from_params({**self.params, **changes})

    def to_dict(self) -> dict:
        return self.params

    def to_frame(self) -> pd.DataFrame:
        """One row per parameter: name, value, unit, default."""
        return pd.DataFrame(
            [{"name": k, "value": val, "unit": _params.row(k).unit,
              "default": _params.row(k).default} for k, val in self.values]
        )


def parse(params: Mapping | FoldSpec | None = None, /, **kw) -> FoldSpec:
    """``params`` as a :class:`FoldSpec` (a FoldSpec without keywords is returned as is)."""
    if isinstance(params, FoldSpec):
        return params.replace(**kw) if kw else params
    return FoldSpec.from_params(params, **kw)
