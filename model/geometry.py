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

    Limit: the cap is bonded to the stiff panel, so its in-plane swelling is suppressed; at
    the paper's swelling strain (0.90) its elastic compressive stretch ``1 / (1 + eps)`` passes
    the creasing threshold of a neo-Hookean surface (about 0.65, reached near eps = 0.55) and
    a crease forms at the cap's free surface above the panel corner. The smooth FE model
    cannot follow a crease: for thin caps (``h_pdms + h_gel - panel_thickness`` about 0.2 mm,
    the target geometry) the solve raises ``FoldSolveError`` at a load fraction of 0.6-0.75;
    thick caps (>= 0.45 mm, samples 1-3) converge, the angle changing by about 0.3 deg from
    ``refine=1`` to ``refine=2``. Use ``"groove"`` for converged numbers.
``"bilayer"``
    A uniform gel-on-PDMS strip of length ``strip_length`` with no panels (for verification
    against beam theory).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .params import default, row

__all__ = ["HingeGeometry", "VARIANTS"]

#: Cross-section variants (the ``variant`` row of ``model.params.TABLE``).
VARIANTS = row("variant").choices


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
    variant : {"groove", "overlap", "bilayer"}
    overlap : float
        Gel overhang over each panel for ``variant="overlap"``.
    """

    h_gel: float = default("h_gel")
    h_pdms: float = default("h_pdms")
    hinge_width: float = default("hinge_width")
    panel_thickness: float = default("panel_thickness")
    strip_length: float = default("strip_length")
    variant: str = default("variant")
    overlap: float = default("overlap")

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
        mat[~hinge & (y < self.panel_thickness)] = 0
        if self.variant == "overlap":
            cap = (~hinge) & (x < self.gel_end)
            mat[cap & (y >= self.panel_thickness) & (y < self.gel_top)] = 1
        return mat
