"""Structured quadrilateral meshes of the half hinge cross-section.

The mesh is a tensor grid cut to the hinge's outline. Element counts per layer are fixed by the
:class:`MeshSpec`, not derived from the dimensions, so two geometries with the same variant share
one topology: a solution for one is a valid initial guess for the other (warm starts in
parameter studies).

The default :class:`MeshSpec` (1374 degrees of freedom for the groove variant) is graded towards
the hinge edge ``x = hinge_width / 2``. At the paper's swelling strain it is within 0.3 deg of
the twice-refined mesh for the target and the five printed samples (with the solver's gel-panel
contact, ``SolverOptions.contact``; see ``tests/test_model_convergence.py``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from skfem import MeshQuad

from .geometry import HingeGeometry

__all__ = ["MeshSpec", "HingeMesh", "build_mesh"]

_TOL = 1e-9


_COUNTS = ("n_pdms", "n_mid", "n_top", "n_hinge", "n_overlap", "n_bridge", "n_panel")
_RATIOS = ("q_hinge", "q_mid", "q_top")


@dataclass(frozen=True)
class MeshSpec:
    """Element counts and grading of the structured mesh (quadratic quadrilaterals).

    The counts are fixed numbers of elements per layer (not derived from the dimensions), so
    all geometries of one variant share one topology. The grading concentrates elements at the
    singular corner of the hinge, the panel-top corner at ``x = hinge_width / 2``,
    ``y = panel_thickness``, where the bonded gel meets the panel's free top face.

    Attributes
    ----------
    n_pdms : int
        Elements through the PDMS under the gel (``0 < y < h_pdms``), uniform.
    n_mid : int
        Elements through the groove depth (``h_pdms < y < panel top``), graded towards the
        panel top.
    n_top : int
        Elements through the gel standing proud of the panel top, graded towards the panel top.
    n_hinge : int
        Elements along the half hinge (``0 < x < hinge_width / 2``), graded towards the edge.
    n_overlap : int
        Elements along the gel overhang (``variant="overlap"`` only), uniform.
    n_bridge : int
        Elements along the bare bridge (``variant="bridge"`` only), graded towards both ends.
    n_panel : int
        Elements along each panel, geometrically growing away from the hinge.
    q_hinge, q_mid, q_top : float
        Ratio of consecutive element sizes (>= 1) in the hinge (x), groove (y) and proud gel
        (y) layers, the smallest element at the corner. :meth:`refined` takes the
        ``factor``-th root, so a refined mesh subdivides the coarse one.
    """

    n_pdms: int = 5
    n_mid: int = 5
    n_top: int = 4
    n_hinge: int = 7
    n_overlap: int = 2
    n_bridge: int = 4
    n_panel: int = 6
    q_hinge: float = 1.25
    q_mid: float = 1.0
    q_top: float = 1.0

    def __post_init__(self):
        for name in _COUNTS:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {v!r}")
        for name in _RATIOS:
            v = getattr(self, name)
            if (
                isinstance(v, bool)
                or not isinstance(v, int | float | np.integer | np.floating)
                or not np.isfinite(v)
                or not 1.0 <= v <= 10.0
            ):
                raise ValueError(f"{name} must be a size ratio in [1, 10], got {v!r}")

    def refined(self, factor: int = 2) -> MeshSpec:
        """A spec with every count multiplied by ``factor`` (nested subdivision).

        Parameters
        ----------
        factor : int
            Refinement factor >= 1; grading ratios become their ``factor``-th root.
        """
        if isinstance(factor, bool) or not isinstance(factor, int | np.integer) or factor < 1:
            raise ValueError(f"factor must be an integer >= 1, got {factor!r}")
        kw = {k: getattr(self, k) * int(factor) for k in _COUNTS}
        kw.update({k: float(getattr(self, k)) ** (1.0 / factor) for k in _RATIOS})
        return replace(self, **kw)


def _geometric(x0: float, x1: float, n: int, q: float, small_at_end) -> np.ndarray:
    """``n + 1`` points from x0 to x1 with consecutive sizes in ratio ``q``.

    ``small_at_end`` True: the smallest interval at x1; False: at x0; ``"both"``: symmetric,
    the smallest intervals at both ends.
    """
    if small_at_end == "both":
        k = np.arange(n, dtype=float)
        h = q ** np.minimum(k, n - 1 - k)
    else:
        h = q ** np.arange(n, dtype=float)
        if small_at_end:
            h = h[::-1]
    x = x0 + (x1 - x0) * np.concatenate([[0.0], np.cumsum(h)]) / h.sum()
    x[-1] = x1
    return x


@dataclass(frozen=True)
class HingeMesh:
    """A mesh of the half cross-section with its material map.

    Attributes
    ----------
    mesh : skfem.MeshQuad
        Bilinear-geometry quadrilaterals (the outline is rectilinear, so exact).
    material : ndarray of int, shape (nelements,)
        0 PDMS, 1 gel.
    geometry : HingeGeometry
    spec : MeshSpec
    """

    mesh: MeshQuad
    material: np.ndarray
    geometry: HingeGeometry
    spec: MeshSpec

    @property
    def topology_key(self) -> tuple:
        """Equal keys mean identical connectivity (solutions transfer node by node)."""
        return (self.geometry.variant, self.spec, self.mesh.t.shape, self.mesh.p.shape)


def _panel_spacing(x0: float, x1: float, n: int, first: float) -> np.ndarray:
    """``n`` intervals from x0 to x1, geometric, the first of length about ``first``."""
    L = x1 - x0
    if first * n >= L:
        return np.linspace(x0, x1, n + 1)
    # solve first * (r^n - 1) / (r - 1) = L for r > 1 by bisection
    lo, hi = 1.0 + 1e-12, 10.0
    for _ in range(200):
        r = 0.5 * (lo + hi)
        if first * (r**n - 1.0) / (r - 1.0) > L:
            hi = r
        else:
            lo = r
    h = first * r ** np.arange(n)
    x = x0 + np.concatenate([[0.0], np.cumsum(h)])
    x[-1] = x1
    return x


def _x_points(g: HingeGeometry, spec: MeshSpec) -> np.ndarray:
    if g.variant == "bilayer":
        # uniform strip: no corner to grade towards
        return np.linspace(0.0, g.half_length, spec.n_hinge + spec.n_panel + 1)
    xh = _geometric(0.0, g.half_width, spec.n_hinge, spec.q_hinge, small_at_end=True)
    parts = [xh]
    first = xh[-1] - xh[-2]
    x_panel0 = g.half_width
    if g.variant == "overlap":
        xo = np.linspace(g.half_width, g.gel_end, spec.n_overlap + 1)
        parts.append(xo[1:])
        x_panel0 = g.gel_end
        first = min(first, xo[1] - xo[0])
    elif g.variant == "bridge":
        # bare bridge: graded towards both ends (gel end and panel wall are corners)
        xb = _geometric(g.half_width, g.panel_start, spec.n_bridge, spec.q_hinge, "both")
        parts.append(xb[1:])
        x_panel0 = g.panel_start
        first = min(first, xb[-1] - xb[-2])
    parts.append(_panel_spacing(x_panel0, g.half_length, spec.n_panel, first)[1:])
    return np.concatenate(parts)


def _y_points(g: HingeGeometry, spec: MeshSpec) -> np.ndarray:
    y_pdms = np.linspace(0.0, g.h_pdms, spec.n_pdms + 1)
    if g.variant == "bilayer":
        y_gel = np.linspace(g.h_pdms, g.gel_top, spec.n_mid + spec.n_top + 1)
        return np.concatenate([y_pdms, y_gel[1:]])
    top, pt = g.gel_top, g.panel_thickness
    if top < pt - 1e-6:
        # a partly filled groove: gel layer up to its top, then the groove walls above it
        y_gel = _geometric(g.h_pdms, top, spec.n_mid, spec.q_mid, small_at_end=True)
        y_wall = np.linspace(top, pt, spec.n_top + 1)
        return np.concatenate([y_pdms, y_gel[1:], y_wall[1:]])
    parts = [y_pdms, _geometric(g.h_pdms, pt, spec.n_mid, spec.q_mid, small_at_end=True)[1:]]
    if top > pt + 1e-6:
        parts.append(_geometric(pt, top, spec.n_top, spec.q_top, small_at_end=False)[1:])
    return np.concatenate(parts)


def _split_sliding(g: HingeGeometry, p: np.ndarray, t: np.ndarray, mat: np.ndarray):
    """Give the gel its own copy of every vertex on a sliding interface (``g.sliding``)."""
    gel_v = np.unique(t[:, mat == 1])
    pdms_v = np.unique(t[:, mat == 0])
    shared = np.intersect1d(gel_v, pdms_v)
    split = shared[g.sliding(p[0, shared], p[1, shared])]
    new_id = -np.ones(p.shape[1], dtype=int)
    new_id[split] = p.shape[1] + np.arange(split.size)
    t = t.copy()
    tg = t[:, mat == 1]
    hit = new_id[tg] >= 0
    tg[hit] = new_id[tg[hit]]
    t[:, mat == 1] = tg
    return np.hstack([p, p[:, split]]), t


def build_mesh(geometry: HingeGeometry, spec: MeshSpec | None = None) -> HingeMesh:
    """Mesh the half hinge ``0 <= x <= strip_length / 2`` with the symmetry plane at x = 0.

    Parameters
    ----------
    geometry : HingeGeometry
    spec : MeshSpec, optional
        Element counts and grading (default ``MeshSpec()``).

    Returns
    -------
    HingeMesh
    """
    spec = spec or MeshSpec()
    g = geometry
    xs = _x_points(g, spec)
    ys = _y_points(g, spec)
    nx, ny = len(xs) - 1, len(ys) - 1
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    p = np.vstack([X.ravel(), Y.ravel()])
    idx = np.arange((nx + 1) * (ny + 1)).reshape(nx + 1, ny + 1)
    t = np.vstack(
        [idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()]
    )
    xc = 0.25 * p[0, t].sum(axis=0)
    yc = 0.25 * p[1, t].sum(axis=0)
    mat = g.material_at(xc, yc)
    keep = mat >= 0
    t = t[:, keep]
    mat = mat[keep]
    used = np.unique(t)
    remap = -np.ones(p.shape[1], dtype=int)
    remap[used] = np.arange(used.size)
    p, t = p[:, used], remap[t]
    if g.bond != "full":
        p, t = _split_sliding(g, p, t, mat)
    mesh = MeshQuad(np.ascontiguousarray(p), np.ascontiguousarray(t))
    return HingeMesh(mesh=mesh, material=mat, geometry=g, spec=spec)
