"""One 3D solve of the hinge strip with scikit-fem hexahedra, to bound the 2D (plane-strain) error.

The 2D half cross-section (a tensor grid cut to the hinge outline, ``model.mesh``) is extruded
across the half strip width (10 mm strip, symmetry at mid-width), giving quadratic hexahedra
(``ElementHex2``) or linear ones (``ElementHex1``). The material law is the same neo-Hookean
``mechanics.tangent`` with the swelling eigenstretch; Newton, line search and load stepping are
those of :class:`model.solver.FoldSolver`, which this class extends.

Boundary conditions: ``u_x = 0`` on the hinge symmetry plane ``x = 0``, ``u_z = 0`` on the
mid-width plane ``z = 0``, ``u_y = 0`` at the bottom node of their intersection line (with
``bc="encastre"``: ``u_x = u_y = u_z = 0`` on the whole plane ``x = 0``, the paper's wording).

Contact (``SolverOptions.contact``, default on, as in 2D): the gel's free face at
``x = gel_end`` above the panel top against the panel's top face. The panel top is a surface
extruded along z, so its normal lies in the x-y plane; the 2D node-to-segment penalty of
:mod:`model.contact` (shared with the 2D solver) is applied in every z-layer of nodes (slave
nodes of a layer against the master chain of the same layer, x and y components only). This
neglects the z-sliding of the gel over the panel (a second-order effect for a frictionless
contact on an extruded surface). Without contact the gel proud of the panel top wraps around
the panel corner and the 3D solve stops near load fraction 0.8 at the paper's swelling strain.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from skfem import ElementHex1, ElementHex2, MeshHex

from . import contact
from .fold import material_arrays
from .mechanics import tangent
from .mesh import HingeMesh, build_mesh
from .solver import FoldSolver, NewtonStats, SolverOptions, csr_pattern, make_basis
from .spec import parse

__all__ = ["Solid3DResult", "Solid3DSolver", "extrude", "solve_fold_3d"]

log = logging.getLogger(__name__)


def z_points(half_width: float, n_z: int, z_ratio: float = 1.0) -> np.ndarray:
    """Layer coordinates ``0 .. half_width`` (mm): element sizes shrink by ``z_ratio`` per
    element towards the free edge (1: uniform)."""
    if not (n_z >= 1 and 0.0 < z_ratio <= 1.0):
        raise ValueError(f"need n_z >= 1 and 0 < z_ratio <= 1, got {n_z!r}, {z_ratio!r}")
    sizes = z_ratio ** np.arange(n_z)
    return np.concatenate([[0.0], np.cumsum(sizes)]) * (half_width / sizes.sum())


def extrude(
    hmesh: HingeMesh, half_width: float, n_z: int, z_ratio: float = 1.0, end_wall: float = 0.0
) -> tuple[MeshHex, np.ndarray]:
    """Hexahedral mesh of the half strip: the 2D mesh extruded over ``0 <= z <= half_width``.

    ``z_ratio < 1`` grades the layers towards the free edge ``z = half_width``, where the
    swollen gel bulges out of the open end of the groove.

    The 2D mesh is a tensor grid with void cells removed, so the extrusion is the 3D tensor
    grid of its x and y lines with the same cells removed.

    ``end_wall > 0`` closes the groove at the strip edge: the last ``end_wall`` mm of the
    width (one element layer) is PDMS up to the panel top (a groove cut short of the edge) and
    the gel ends there, its end face free (no gel over the wall: a bonded thin gel cap over the
    wall creases, as in the 2D ``"overlap"`` variant, and stalls near load fraction 0.8);
    ``0`` leaves the groove open at the edge, where the gel can extrude.

    Returns
    -------
    mesh : skfem.MeshHex
    material : ndarray of int, shape (nelements,)
        0 PDMS, 1 gel.
    """
    p = hmesh.mesh.p
    xs = np.unique(np.round(p[0], 12))
    ys = np.unique(np.round(p[1], 12))
    if not (0.0 <= end_wall < half_width):
        raise ValueError(f"end_wall must be in [0, {half_width}) mm, got {end_wall!r}")
    if end_wall > 0.0:
        zs = np.append(z_points(half_width - end_wall, n_z, z_ratio), half_width)
    else:
        zs = z_points(half_width, n_z, z_ratio)
    m = MeshHex.init_tensor(xs, ys, zs)
    c = m.p[:, m.t].mean(axis=1)
    mat = hmesh.geometry.material_at(c[0], c[1])
    if end_wall > 0.0:
        g = hmesh.geometry
        end = (c[2] > half_width - end_wall) & (mat == 1)
        mat = np.where(end & (c[1] < g.panel_thickness), 0, mat)
        mat = np.where(end & (c[1] >= g.panel_thickness), -1, mat)
    drop = np.flatnonzero(mat < 0)
    if drop.size:
        m = m.remove_elements(drop)
        mat = mat[mat >= 0]
    return m, mat


class Solid3DSolver(FoldSolver):
    """Finite-strain 3D solver on the extruded half strip (quarter model by symmetry).

    Parameters
    ----------
    hmesh : HingeMesh
        The 2D mesh to extrude.
    options : SolverOptions, optional
        ``generalized_plane_strain`` must be False.
    half_width : float
        Half strip width (mm), 5 for the paper's 10 mm strip.
    n_z : int
        Elements across the half width.
    quadratic : bool
        ``ElementHex2`` (27 nodes) if True, else ``ElementHex1``.
    z_ratio : float
        Grading of the layers towards the free edge (see :func:`z_points`).
    end_wall : float
        PDMS wall (mm) closing the groove at the strip edge (see :func:`extrude`).
    """

    def __init__(
        self,
        hmesh: HingeMesh,
        options: SolverOptions | None = None,
        half_width: float = 5.0,
        n_z: int = 3,
        quadratic: bool = True,
        z_ratio: float = 1.0,
        end_wall: float = 0.0,
    ):
        self.options = options or SolverOptions()
        if self.options.generalized_plane_strain:
            raise ValueError("generalized_plane_strain has no meaning in 3D")
        self.hmesh = hmesh
        self.mesh3d, self.material3d = extrude(hmesh, half_width, n_z, z_ratio, end_wall)
        self.element = ElementHex2() if quadratic else ElementHex1()
        self.basis = make_basis(self.mesh3d, self.element, self.options.intorder)
        b = self.basis
        self.nb = b.Nbfun
        self.nel = self.mesh3d.nelements
        self.nq = b.dx.shape[1]
        self.dN = np.stack([b.basis[a][0].grad for a in range(self.nb)])  # (nb, 3, nel, nq)
        self.dx = b.dx
        self.qp = np.asarray(b.global_coordinates())
        sdofs = b.element_dofs.T
        self.ndof_u = 3 * b.N
        self.ndof = self.ndof_u
        self.edofs = (3 * sdofs[:, :, None] + np.arange(3)).reshape(self.nel, 3 * self.nb)
        self._build_pattern()
        self._build_bc()
        self._build_contact()

    def _build_pattern(self):
        ne = self.edofs.shape[1]
        rows = np.repeat(self.edofs, ne, axis=1).ravel()
        cols = np.tile(self.edofs, (1, ne)).ravel()
        (self._scatter, self._nnz, self._indptr, self._indices,
         self._rows) = csr_pattern(rows, cols, self.ndof)

    def on_mesh(self, hmesh):  # pragma: no cover - not used for 3D
        raise NotImplementedError("build a new Solid3DSolver")

    def _build_bc(self):
        loc = self.basis.doflocs
        on_x = np.flatnonzero(np.abs(loc[0]) < 1e-9)
        on_z = np.flatnonzero(np.abs(loc[2]) < 1e-9)
        fixed = [3 * on_x]
        if self.options.bc == "encastre":
            fixed += [3 * on_x + 1, 3 * on_x + 2]
        else:
            line = np.intersect1d(on_x, on_z)
            bottom = line[np.argmin(loc[1, line])]
            fixed += [3 * on_z + 2, np.array([3 * bottom + 1])]
        self._set_fixed(np.concatenate(fixed))

    def _build_contact(self):
        """Slave nodes and master chain of every z-layer (see the module docstring).

        ``HingeGeometry.contact_nodes`` chooses them from the x-y coordinates (as in 2D); each
        z-layer keeps its own nodes, the chain in the geometry's order.
        """
        self._slave = self._master = np.zeros(0, dtype=int)
        self._layers = []
        g = self.hmesh.geometry
        if not self.options.contact or g.variant == "bilayer":
            return
        loc = self.basis.doflocs
        is_gel, is_pdms = contact.node_materials(self.basis.element_dofs, self.material3d,
                                                 self.basis.N)
        slave, master = g.contact_nodes(loc[:2], is_gel, is_pdms)
        for z in np.unique(np.round(loc[2, slave], 9)):
            layer = np.abs(loc[2] - z) < 1e-7
            sl = slave[layer[slave]]
            ma = master[layer[master]]
            if sl.size and ma.size > 1:
                self._layers.append((sl, ma))
        if self._layers:
            self._slave = np.concatenate([sl for sl, _ in self._layers])

    def _contact(self, u, field, need_tangent):
        """Penalty contact summed over the z-layers: ``(energy, dofs, force, K)``.

        ``dofs`` (na, 6) are 3D dof numbers (x, y components of the slave node and of the two
        master nodes); ``force`` (na, 6) and ``K`` (na, 6, 6) as in 2D.
        """
        if not self._layers:
            return 0.0, None, None, None
        loc = self.basis.doflocs[:2]
        xy = loc.T + u.reshape(-1, 3)[:, :2]
        k = contact.penalty_stiffness(field.mu, self.material3d == 1,
                                      self.options.contact_penalty)
        depth = 0.5 * self.hmesh.geometry.panel_thickness
        energy, dofs, forces, Ks = 0.0, [], [], []
        for sl, ma in self._layers:
            t = contact.node_to_segment(xy[sl], xy[ma], k, depth,
                                        self.options.contact_smoothing, need_tangent)
            if t is None:
                continue
            energy += t.energy
            nodes = np.stack([sl[t.pairs[:, 0]], ma[t.pairs[:, 1]], ma[t.pairs[:, 2]]], axis=1)
            dofs.append((3 * nodes[:, :, None] + np.arange(2)).reshape(-1, 6))
            forces.append(t.force)
            if need_tangent:
                Ks.append(t.tangent)
        if not dofs:
            return energy, None, None, None
        return (energy, np.concatenate(dofs), np.concatenate(forces),
                np.concatenate(Ks) if need_tangent else None)

    def deformation_gradient(self, u):
        ue = u[self.edofs].reshape(self.nel, self.nb, 3)
        F = np.einsum("eai,aJeq->iJeq", ue, self.dN)
        for i in range(3):
            F[i, i] += 1.0
        return F

    def initial_state(self):
        return np.zeros(self.ndof)

    def residual_and_tangent(self, u, field, lam, need_tangent=True):
        F = self.deformation_gradient(u)
        s = 1.0 + lam * field.eps
        P, A = tangent(F, field.mu, field.kappa, s, field.energy)
        if field.law is not None:  # the field-theory gel (model.gel_field)
            m = field.law_mask
            P[:, :, m], A[..., m] = field.law.tangent(F[:, :, m], lam)
        if not np.all(np.isfinite(P)):
            raise FloatingPointError("non-finite stress (element inverted)")
        dNdx = self.dN * self.dx
        fe = np.einsum("iJeq,aJeq->eai", P, dNdx)
        R = np.bincount(self.edofs.ravel(), weights=fe.reshape(-1), minlength=self.ndof)
        _, cdofs, cforce, cK = self._contact(u, field, need_tangent)
        if cdofs is not None:
            R += np.bincount(cdofs.ravel(), weights=cforce.ravel(), minlength=self.ndof)
        R[self.fixed] = 0.0
        if not need_tangent:
            return R, None
        Ke = np.empty((self.nel, self.nb, 3, self.nb, 3))
        for i in range(3):
            for k in range(3):
                # K_aibk = sum_JL dN_aJ A_iJkL dN_bL dx
                Ke[:, :, i, :, k] = np.einsum(
                    "aJeq,JLeq,bLeq->eab", self.dN, A[i, :, k, :], dNdx, optimize=True
                )
        data = np.bincount(self._scatter, weights=Ke.reshape(-1), minlength=self._nnz)
        data[self._zero] = 0.0
        data[self._diag_fixed] = 1.0
        K = sp.csc_matrix((data, self._indices, self._indptr), shape=(self.ndof, self.ndof))
        if cdofs is not None:
            rows = np.repeat(cdofs, 6, axis=1).ravel()
            cols = np.tile(cdofs, (1, 6)).ravel()
            keep = self._is_free[rows] & self._is_free[cols]
            K = K + sp.csc_matrix(
                (cK.ravel()[keep], (rows[keep], cols[keep])), shape=(self.ndof, self.ndof)
            )
        return R, K


@dataclass(frozen=True)
class Solid3DResult:
    """One 3D solve.

    Attributes
    ----------
    angle_deg : float
        Fold angle (deg) from the least-squares rotation (about z) of the outer half of the
        panel, all nodes across the width.
    angle_mid_deg, angle_edge_deg : float
        The same from the nodes at mid-width (z = 0) and at the free edge only.
    max_penetration : float
        Deepest gel node inside the panel (mm, 0 if none), measured in the frame of the
        panel's fitted rigid motion. The contact acts on the gel's end face only; gel that
        bulges sideways past the strip's free edge and wraps around the panel corner is not
        held, so a penetration well above the penalty's (about 0.01 mm) flags a
        solution that is not a valid bound.
    params : dict
    ndof, nelements : int
    stats : NewtonStats
    """

    angle_deg: float
    angle_mid_deg: float
    angle_edge_deg: float
    max_penetration: float
    params: dict
    ndof: int
    nelements: int
    stats: NewtonStats

    def to_dict(self) -> dict:
        return {
            "angle_deg": self.angle_deg,
            "angle_mid_deg": self.angle_mid_deg,
            "angle_edge_deg": self.angle_edge_deg,
            "max_penetration": self.max_penetration,
            "ndof": self.ndof,
            "nelements": self.nelements,
            "seconds": self.stats.seconds,
            "newton_iterations": self.stats.iterations,
            "params": dict(self.params),
        }


def _rotation(X, x):
    Xc = X - X.mean(axis=1, keepdims=True)
    xc = x - x.mean(axis=1, keepdims=True)
    H = Xc @ xc.T
    return math.atan2(H[0, 1] - H[1, 0], H[0, 0] + H[1, 1])


def _penetration(loc, disp, sel, g, solver, half_width) -> float:
    """Deepest gel node inside the panel (mm) in the frame of the panel's rigid motion."""
    X, x = loc[:2, sel], loc[:2, sel] + disp[:2, sel]
    phi = _rotation(X, x)
    c, s = math.cos(phi), math.sin(phi)
    R = np.array([[c, -s], [s, c]])
    t = x.mean(axis=1) - R @ X.mean(axis=1)
    gel_nodes = np.unique(solver.basis.element_dofs[:, solver.material3d == 1])
    # only the gel proud of the panel top can enter the panel (the rest is bonded to it)
    gel_nodes = gel_nodes[loc[1, gel_nodes] > g.panel_thickness + 1e-9]
    xg = loc[:, gel_nodes] + disp[:, gel_nodes]
    back = R.T @ (xg[:2] - t[:, None])  # deformed gel nodes in the panel's frame
    inside = (back[0] > g.gel_end + 1e-6) & (back[1] > 0.0) & (back[1] < g.panel_thickness) & (
        xg[2] >= 0.0) & (xg[2] <= half_width)
    return float(np.max(g.panel_thickness - back[1][inside])) if inside.any() else 0.0


def solve_fold_3d(
    half_width: float = 5.0, n_z: int = 3, quadratic: bool = True, z_ratio: float = 1.0,
    end_wall: float = 0.0, **params,
) -> Solid3DResult:
    """Solve the 3D half strip for fold ``params`` (as :func:`model.fold_angle`).

    Parameters
    ----------
    half_width : float
        Half strip width (mm).
    n_z : int
        Hexahedra across the half width.
    quadratic : bool
        Quadratic (27-node) or linear hexahedra.
    z_ratio : float
        Grading of the layers towards the free edge (1: uniform; see :func:`z_points`).
    end_wall : float
        PDMS wall (mm) closing the groove at the strip edge (0: open groove end).
    **params
        Fold parameters; ``generalized_plane_strain`` must be False, ``refine`` refines the 2D
        mesh that is extruded.

    Returns
    -------
    Solid3DResult
    """
    fspec = parse(params)
    p, geom, mats, opts = fspec.params, fspec.geometry, fspec.materials, fspec.options
    hmesh = build_mesh(geom, fspec.mesh)
    solver = Solid3DSolver(hmesh, opts, half_width, n_z, quadratic, z_ratio, end_wall)
    # quadrature-point materials from the 3D element map (same rule as the 2D model)
    fld = material_arrays(solver.material3d, solver.nq, mats)
    u, stats = solver.solve(fld)
    loc = solver.basis.doflocs
    n = loc.shape[1]
    disp = np.vstack([u[0::3][:n], u[1::3][:n]])
    g = geom
    x0 = g.gel_end
    sel = loc[0] >= x0 + 0.5 * (g.half_length - x0)
    out = []
    for extra in (np.ones(n, bool), np.abs(loc[2]) < 1e-9, np.abs(loc[2] - half_width) < 1e-9):
        s = sel & extra
        X = loc[:2, s]
        out.append(-2.0 * math.degrees(_rotation(X, X + disp[:, s])))
    pen = _penetration(loc, np.vstack([u[0::3][:n], u[1::3][:n], u[2::3][:n]]), sel, g,
                       solver, half_width)
    log.info("3D solve: %d dofs, %.1f s, angle %.2f deg, penetration %.3f mm", solver.ndof,
             stats.seconds, out[0], pen)
    return Solid3DResult(
        angle_deg=out[0], angle_mid_deg=out[1], angle_edge_deg=out[2], max_penetration=pen,
        params={**p, "half_width": half_width, "n_z": n_z, "quadratic": quadratic,
                "z_ratio": z_ratio, "end_wall": end_wall},
        ndof=solver.ndof, nelements=solver.nel, stats=stats,
    )
