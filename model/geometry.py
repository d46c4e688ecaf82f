"""Geometry of the hinge cross-section along the strip (lengths in mm).

The paper gives the strip (10 mm wide, 20 mm long, 0.8 mm thick) and the target gel/PDMS
thicknesses in the hinge (h1 = 0.6, h2 = 0.4 mm) but not the hinge width (gel length along the
strip) nor the exact hinge cross-section. Variants:

``"groove"`` (default)
    A recess of width ``hinge_width`` and depth ``panel_thickness - h_pdms`` in the 0.8 mm PDMS
    strip; the gel fills it (bonded to its floor and side walls) to a thickness ``h_gel`` above
    the floor, standing proud of the panel top when ``h_gel`` exceeds the recess depth.
``"overlap"``
    The groove, plus the part of the gel above the panel top spreading over each panel by
    ``overlap`` mm (an over-printed gel cap).

    With ``bond="floor"`` the gel's interfaces with the groove walls (and the cap's underside)
    slide without friction instead (split nodes, penalty contact; see ``bond``).

    Limit: the cap is bonded to the stiff panel, so its in-plane swelling is suppressed; at
    the paper's swelling strain (0.90) its elastic compressive stretch ``1 / (1 + eps)`` passes
    the creasing threshold of a neo-Hookean surface (about 0.65, reached near eps = 0.55) and
    a crease forms at the cap's free surface above the panel corner. The smooth FE model
    cannot follow a crease: for thin caps (``h_pdms + h_gel - panel_thickness`` about 0.2 mm,
    the target geometry) the solve raises ``FoldSolveError`` at a load fraction of 0.6-0.75;
    thick caps (>= 0.45 mm, samples 1-3) converge, the angle changing by about 0.3 deg from
    ``refine=1`` to ``refine=2``. Use ``"groove"`` for converged numbers.
``"bridge"``
    A thinned PDMS section (a bridge of thickness ``h_pdms``) longer than the gel: the gel of
    length ``hinge_width`` sits on the bridge's top face only, and the bare bridge extends
    ``bridge_margin`` mm beyond each gel end before the 0.8 mm panel starts. The gel's end faces
    are free (not bonded to the panel walls), so the hinge bends as a bilayer of length
    ``hinge_width`` plus a passive thin PDMS section; ``bridge_margin -> 0`` with a bond would
    be the groove.
``panel`` (the ``panel`` parameter, :func:`wall_height`)
    How high the PDMS next to the hinge stands for printed (not design) thicknesses:
    ``"crown"`` (default) walls at ``h_pdms + h_gel - 0.2`` (the gel crowns the groove by the
    design's 0.2 mm), ``"fixed"`` the nominal ``panel_thickness``, ``"scaled"`` in proportion
    to ``h_pdms``, ``"flush"`` at the gel top. At the design thicknesses every rule gives the
    0.8 mm panel; the resulting geometry carries the wall height as its ``panel_thickness``.
``"bilayer"``
    A uniform gel-on-PDMS strip of length ``strip_length`` with no panels (for verification
    against beam theory).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .params import MIN_LAYER, default, row

__all__ = ["BONDS", "HingeGeometry", "PANEL_RULES", "VARIANTS", "hinge_geometry", "wall_height"]

#: Cross-section variants (the ``variant`` row of ``model.params.TABLE``).
VARIANTS = row("variant").choices
#: Gel-PDMS bond options (the ``bond`` row of ``model.params.TABLE``).
BONDS = row("bond").choices
#: How the panel height follows the printed thicknesses (the ``panel`` row).
PANEL_RULES = row("panel").choices
#: Design gel and PDMS thickness in the hinge (mm; the paper's target h1, h2): the scale of
#: ``"scaled"`` and the design crown of ``"crown"``.
H_GEL_DESIGN, H_PDMS_DESIGN = default("h_gel"), default("h_pdms")


def wall_height(rule: str, panel_thickness: float, h_pdms: float, h_gel: float) -> float:
    """Height (mm) of the PDMS panel next to the hinge, i.e. of the groove walls.

    Parameters
    ----------
    rule : {"fixed", "scaled", "crown", "flush"}
        ``"fixed"``: the nominal ``panel_thickness`` whatever was printed (the groove depth is
        ``panel_thickness - h_pdms``). ``"scaled"``: the panels printed with the same relative
        thickness error as the PDMS under the gel, ``panel_thickness * h_pdms / 0.4`` (0.4 mm
        the design ``h_pdms``): one extrusion setting prints every PDMS layer, so a sample whose
        floor came out 23 % thick (sample 1: 0.492 mm) has 23 % thicker panels, and its gel
        stands ``h_gel - h_pdms`` proud of them rather than ``h_gel + h_pdms - 0.8``.
        ``"crown"``: the gel fills the groove and crowns it by the design's proud height,
        ``c = 0.6 + 0.4 - panel_thickness`` (0.2 mm): the gel print is referenced to the
        groove, so a measured ``h_gel`` is the groove depth plus ``c`` and the walls stand at
        ``h_pdms + h_gel - c`` (groove depth at least ``h_gel / 2``, which only thin gels,
        ``h_gel < 2 c``, reach; and at least ``min(h_gel, 1e-3)`` so that the mesh resolves
        it). ``"flush"``: the walls reach the gel top, so no gel stands
        proud (the gel's end faces are bonded over their full height; the gel's top surface
        then creases at the wall corner and the solution depends on the mesh, see the
        hypotheses study).
    panel_thickness, h_pdms, h_gel : float
        Nominal panel thickness, PDMS under the gel and gel thickness (mm).
    """
    if rule == "fixed":
        return panel_thickness
    if rule == "scaled":
        return panel_thickness * (h_pdms / H_PDMS_DESIGN)
    if rule == "crown":
        crown = H_GEL_DESIGN + H_PDMS_DESIGN - panel_thickness
        return h_pdms + max(h_gel - crown, 0.5 * h_gel, min(h_gel, MIN_LAYER))
    if rule == "flush":
        return max(panel_thickness, h_pdms + h_gel)
    raise ValueError(f"panel must be one of {PANEL_RULES}, got {rule!r}")


def hinge_geometry(panel: str = "fixed", **fields) -> HingeGeometry:
    """:class:`HingeGeometry` with the panel height set by the ``panel`` rule (:func:`wall_height`).

    ``fields`` are :class:`HingeGeometry` fields (defaults from the parameter table); the
    returned geometry's ``panel_thickness`` is the wall height the rule gives.
    """
    pt, h2, h1 = (fields.get(k, default(k)) for k in ("panel_thickness", "h_pdms", "h_gel"))
    return HingeGeometry(**{**fields, "panel_thickness": wall_height(panel, pt, h2, h1)})


@dataclass(frozen=True)
class HingeGeometry:
    """Frozen description of the hinge cross-section (mm).

    Attributes
    ----------
    h_gel : float
        Gel thickness in the hinge (paper's h1), measured from the groove floor.
    h_pdms : float
        PDMS thickness under the gel (paper's h2).
    hinge_width : float
        Gel length along the strip (not published; calibrated, see ``model.defaults()``).

    The defaults are those of the fold model (``model.params.TABLE``).
    panel_thickness : float
        Thickness of the PDMS panels (0.8 mm).
    strip_length : float
        Total strip length (20 mm); the model is the half ``x in [0, strip_length / 2]``.
    variant : {"groove", "overlap", "bridge", "bilayer"}
    overlap : float
        Gel overhang over each panel for ``variant="overlap"``.
    bridge_margin : float
        Length (mm) of bare thinned PDMS beyond each gel end for ``variant="bridge"``.
    bond : {"full", "floor"}
        ``"full"``: the gel is bonded to every PDMS face it touches (groove floor, groove
        walls, the panel top under an over-printed cap). ``"floor"``: bonded to the groove
        floor only; its interfaces with the groove walls and the panel top slide without
        friction (split nodes and penalty contact, no tie, separation allowed).
    """



    h_gel: float = default("h_gel")
    h_pdms: float = default("h_pdms")
    hinge_width: float = default("hinge_width")
    panel_thickness: float = default("panel_thickness")
    strip_length: float = default("strip_length")
    variant: str = default("variant")
    overlap: float = default("overlap")
    bridge_margin: float = default("bridge_margin")
    bond: str = default("bond")

    def __post_init__(self):
        for name, lo, hi in (
            ("h_gel", 0.0, 5.0),
            ("h_pdms", 0.0, 5.0),
            ("hinge_width", 0.0, 20.0),
            ("panel_thickness", 0.0, 5.0),
            ("strip_length", 0.0, 200.0),
        ):
            v = getattr(self, name)
            if not isinstance(v, int | float | np.floating | np.integer) or not np.isfinite(v):
                raise ValueError(f"{name} must be a finite number of mm, got {v!r}")
            if not (lo < v <= hi):
                raise ValueError(f"{name} must be in ({lo}, {hi}] mm, got {v!r}")
        if self.variant not in VARIANTS:
            raise ValueError(f"variant must be one of {VARIANTS}, got {self.variant!r}")
        if self.variant != "bilayer":
            if self.h_pdms >= self.panel_thickness:
                raise ValueError(
                    f"h_pdms must be < panel_thickness = {self.panel_thickness} mm "
                    f"(the groove needs a depth), got {self.h_pdms!r}"
                )
            if self.hinge_width >= self.strip_length - 2.0:
                raise ValueError(
                    f"hinge_width must be < strip_length - 2 = {self.strip_length - 2.0} mm "
                    f"(panels at least 1 mm long each), got {self.hinge_width!r}"
                )
        if self.bond not in BONDS:
            raise ValueError(f"bond must be one of {BONDS}, got {self.bond!r}")
        if self.bond == "floor" and self.variant not in ("groove", "overlap"):
            raise ValueError(
                f"bond='floor' needs variant 'groove' or 'overlap', got {self.variant!r}")
        if self.variant == "bridge":
            room = 0.5 * (self.strip_length - self.hinge_width) - 1.0
            if not (0.0 < self.bridge_margin < room):
                raise ValueError(
                    f"bridge_margin must be in (0, {room}) mm (panels at least 1 mm long), "
                    f"got {self.bridge_margin!r}"
                )
        if self.variant == "overlap":
            if not (0.0 < self.overlap < 0.5 * (self.strip_length - self.hinge_width) - 0.5):
                raise ValueError(
                    f"overlap must be in (0, {0.5 * (self.strip_length - self.hinge_width) - 0.5})"
                    f" mm, got {self.overlap!r}"
                )
            if self.gel_top <= self.panel_thickness:
                raise ValueError(
                    "variant 'overlap' needs h_pdms + h_gel > panel_thickness "
                    f"({self.h_pdms} + {self.h_gel} <= {self.panel_thickness})"
                )

    @property
    def half_length(self) -> float:
        return 0.5 * self.strip_length

    @property
    def half_width(self) -> float:
        return 0.5 * self.hinge_width

    @property
    def gel_top(self) -> float:
        """Height of the gel's top surface above the strip bottom (mm)."""
        return self.h_pdms + self.h_gel

    @property
    def gel_end(self) -> float:
        """x at which the gel ends in the half model (mm)."""
        if self.variant == "bilayer":
            return self.half_length
        if self.variant == "overlap":
            return self.half_width + self.overlap
        return self.half_width

    @property
    def panel_start(self) -> float:
        """x at which the full-thickness panel starts in the half model (mm)."""
        if self.variant == "bilayer":
            return self.half_length
        if self.variant == "bridge":
            return self.half_width + self.bridge_margin
        return self.half_width

    def sliding(self, x, y, tol: float = 1e-9) -> np.ndarray:
        """Points on a gel-PDMS interface that slides (``bond="floor"``): groove walls and the
        panel top under the cap, the groove-floor corner excluded (vectorised)."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        if self.bond != "floor":
            return np.zeros(np.broadcast(x, y).shape, dtype=bool)
        xw, pt = self.half_width, self.panel_thickness
        wall = (np.abs(x - xw) < tol) & (y > self.h_pdms + tol) & (y < pt + tol)
        cap = (np.abs(y - pt) < tol) & (x > xw - tol) & (x < self.gel_end + tol)
        return wall | cap

    def contact_nodes(self, loc: np.ndarray, is_gel: np.ndarray, is_pdms: np.ndarray,
                      tol: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
        """Slave nodes (free or sliding gel faces) and the ordered master chain they may touch.

        Parameters
        ----------
        loc : ndarray, shape (2, nnodes)
            Reference node coordinates (mm).
        is_gel, is_pdms : ndarray of bool, shape (nnodes,)
            Node belongs to a gel / PDMS element (both on a bonded interface).

        Returns
        -------
        slave, master : ndarray of int
            ``"groove"``/``"overlap"`` bonded: the gel face at ``x = gel_end`` above the panel
            top against the panel top within ``3 (gel_top - panel_thickness) + 0.5`` mm of the
            corner. ``"bridge"``: the whole gel end face against the chain bare bridge top ->
            panel wall -> panel top. ``bond="floor"``: every gel node on the walls, the cap
            underside and the free end face against the chain groove wall -> panel top.
            Empty for ``"bilayer"`` and a bonded groove whose gel does not stand proud.
        """
        empty = np.zeros(0, dtype=int)
        pt, xc, h2 = self.panel_thickness, self.gel_end, self.h_pdms
        if self.variant == "bilayer":
            return empty, empty
        if self.variant != "bridge" and self.bond == "full":
            if self.gel_top <= pt + 1e-6:
                return empty, empty
            slave = np.flatnonzero((np.abs(loc[0] - xc) < tol) & (loc[1] > pt + tol))
            reach = xc + 3.0 * (self.gel_top - pt) + 0.5
            top = np.flatnonzero((np.abs(loc[1] - pt) < tol) & (loc[0] > xc - tol)
                                 & (loc[0] <= reach + tol))
            return slave, top[np.argsort(loc[0, top])]
        xs = self.panel_start
        face = (np.abs(loc[0] - xc) < tol) & (loc[1] > h2 + tol)
        slave = np.flatnonzero(is_gel & ~is_pdms & (face | self.sliding(*loc)))
        if self.variant == "bridge":
            slave = np.flatnonzero(face)
        reach = max(xs, xc) + 3.0 * max(self.gel_top - pt, 0.0) + 0.5
        bridge = (np.abs(loc[1] - h2) < tol) & (loc[0] > xc - tol) & (loc[0] < xs + tol)
        wall = (np.abs(loc[0] - xs) < tol) & (loc[1] > h2 - tol) & (loc[1] < pt - tol)
        top = (np.abs(loc[1] - pt) < tol) & (loc[0] > xs - tol) & (loc[0] <= reach + tol)
        master = np.flatnonzero(is_pdms & (bridge | wall | top))
        # arc length along the chain orders it
        m = master
        arc = np.where(bridge[m] & ~wall[m], loc[0, m],
                       np.where(wall[m], xs + loc[1, m] - h2, xs + pt - h2 + loc[0, m] - xs))
        return slave, master[np.argsort(arc, kind="stable")]

    def material_at(self, x, y):
        """Material id at points: 0 PDMS, 1 gel, -1 void (vectorised)."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        mat = np.full(np.broadcast(x, y).shape, -1, dtype=int)
        if self.variant == "bilayer":
            mat[y < self.h_pdms] = 0
            mat[(y >= self.h_pdms) & (y < self.gel_top)] = 1
            return mat
        hinge = x < self.half_width
        mat[hinge & (y < self.h_pdms)] = 0
        mat[hinge & (y >= self.h_pdms) & (y < self.gel_top)] = 1
        panel = x >= self.panel_start
        mat[~hinge & ~panel & (y < self.h_pdms)] = 0
        mat[panel & (y < self.panel_thickness)] = 0
        if self.variant == "overlap":
            cap = (~hinge) & (x < self.gel_end)
            mat[cap & (y >= self.panel_thickness) & (y < self.gel_top)] = 1
        return mat
