"""Frictionless penalty contact of the gel's free face against the panel top, as pure array
functions shared by the 2D solver (:class:`model.solver.FoldSolver`) and the 3D one
(:class:`model.solid3d.Solid3DSolver`, which applies them in every z-layer of nodes).

Node-to-segment: slave nodes of the gel against a piecewise-linear chain of PDMS nodes (master),
both chosen by ``HingeGeometry.contact_nodes`` (for the default groove: the gel's vertical face
at ``x = gel_end`` above the panel top against the panel top within
``3 (gel_top - panel_thickness) + 0.5`` mm of the corner). The gap is the signed distance to
the closest point of the chain, the penalty is C2 (cubic below a smoothing penetration,
quadratic beyond), and the tangent is consistent (``tests/test_model_solver.py`` compares it to
finite differences).

All lengths in mm; ``k`` is a stiffness per contact node (energy per mm^2, per unit depth).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ContactTerms", "node_materials", "node_to_segment", "penalty_stiffness"]


@dataclass(frozen=True)
class ContactTerms:
    """Contact energy, force and tangent of the active (slave, segment) pairs.

    Attributes
    ----------
    energy : float
        Penalty energy (per unit depth in 2D).
    pairs : ndarray of int, shape (na, 3)
        For each active pair: index of the slave node (into ``xs``) and of the segment's two
        master nodes (into ``xm``).
    force : ndarray, shape (na, 6)
        Energy gradient with respect to the (x, y) coordinates of the three nodes.
    tangent : ndarray, shape (na, 6, 6), or None
        Energy Hessian (None when not requested).
    """

    energy: float
    pairs: np.ndarray
    force: np.ndarray
    tangent: np.ndarray | None


def node_materials(element_dofs: np.ndarray, material: np.ndarray, n: int):
    """Which nodes belong to a gel element and which to a PDMS element (both: bonded interface).

    Parameters
    ----------
    element_dofs : ndarray of int, shape (nb, nelements)
        Scalar dofs (nodes) of every element (``skfem.Basis.element_dofs``).
    material : ndarray of int, shape (nelements,)
        0 PDMS, 1 gel.
    n : int
        Number of nodes.

    Returns
    -------
    is_gel, is_pdms : ndarray of bool, shape (n,)
        The inputs of ``HingeGeometry.contact_nodes``, which selects the slave nodes and the
        ordered master chain.
    """
    gel = material == 1
    is_gel = np.zeros(n, dtype=bool)
    is_pdms = np.zeros(n, dtype=bool)
    is_gel[element_dofs[:, gel].ravel()] = True
    is_pdms[element_dofs[:, ~gel].ravel()] = True
    return is_gel, is_pdms


def penalty_stiffness(mu: np.ndarray, gel: np.ndarray, penalty: float) -> float:
    """Penalty stiffness: ``penalty`` times the largest gel shear modulus (kPa).

    Parameters
    ----------
    mu : ndarray, shape (nelements, nqp)
        Shear modulus at the quadrature points.
    gel : ndarray of bool, shape (nelements,)
        Gel elements (all elements when there is no gel).
    """
    return penalty * float(np.max(mu[gel] if gel.any() else mu))


def _gaps(xs, xm):
    """Closest-point gap of every slave to the chain, and the data of its closest feature."""
    xa, d = xm[:-1], xm[1:] - xm[:-1]
    L = np.hypot(d[:, 0], d[:, 1])
    r = xs[:, None, :] - xa[None, :, :]
    t = (r[..., 0] * d[:, 0] + r[..., 1] * d[:, 1]) / L**2
    gap = (d[:, 0] * r[..., 1] - d[:, 1] * r[..., 0]) / L
    # gap = signed distance to the closest point of the polyline: the perpendicular gap
    # of a segment when the projection falls inside it, the distance to a vertex
    # otherwise (signed by the vertex normal). Continuous with a continuous gradient
    # along the chain, so Newton sees no jump when a node slides past a vertex.
    tc = np.clip(t, 0.0, 1.0)
    cp = xa[None] + tc[..., None] * d[None]
    dist = np.hypot(xs[:, None, 0] - cp[..., 0], xs[:, None, 1] - cp[..., 1])
    jseg = np.argmin(dist, axis=1)
    rows = np.arange(xs.shape[0])
    tj = t[rows, jseg]
    inner = (tj > 0.0) & (tj < 1.0)
    nseg = np.stack([-d[:, 1], d[:, 0]], axis=1) / L[:, None]  # upward unit normals
    # vertex index in the chain (a = jseg, b = jseg + 1) and its normal
    kv = np.where(tj <= 0.0, jseg, jseg + 1)
    nv = np.zeros((xm.shape[0], 2))
    nv[:-1] += nseg
    nv[1:] += nseg
    nv /= np.hypot(nv[:, 0], nv[:, 1])[:, None]
    ev = xs - xm[kv]
    dv = np.maximum(np.hypot(ev[:, 0], ev[:, 1]), 1e-14)
    sv = np.sign(np.sum(nv[kv] * ev, axis=1))
    g_all = np.where(inner, gap[rows, jseg], sv * dv)
    return g_all, jseg, inner, kv, r[rows, jseg], d, L, ev, dv, sv


def _penalty(gv, k, dl):
    """C2 penalty: cubic for penetrations below ``dl``, quadratic beyond (no stiffness jump
    when a node touches, which would make Newton chatter on the active set)."""
    deep = gv <= -dl
    phi = np.where(deep, 0.5 * k * (gv + 0.5 * dl) ** 2 + k * dl * dl / 24.0,
                   -k * gv**3 / (6.0 * dl))
    dphi = np.where(deep, k * (gv + 0.5 * dl), -k * gv * gv / (2.0 * dl))
    d2phi = np.where(deep, k, -k * gv / dl)
    return phi, dphi, d2phi


def _segment_hessian(r, d, L, c):
    """Hessian of the perpendicular gap ``cross(d, r) / |d|`` in (slave, a, b) coordinates."""
    L3 = L**3
    rp = np.stack([r[:, 1], -r[:, 0]], axis=1)
    crd = np.array([[0.0, -1.0], [1.0, 0.0]])
    nr = np.stack([-d[:, 1], d[:, 0]], axis=1)
    H_rd = crd[None] / L[:, None, None] - np.einsum("ai,aj->aij", nr, d) / L3[:, None, None]
    H_dd = (
        -(np.einsum("ai,aj->aij", rp, d) + np.einsum("ai,aj->aij", d, rp)) / L3[:, None, None]
        + c[:, None, None] * (-np.eye(2)[None] / L3[:, None, None]
                              + 3.0 * np.einsum("ai,aj->aij", d, d) / (L**5)[:, None, None])
    )
    H4 = np.zeros((r.shape[0], 4, 4))
    H4[:, :2, 2:] = H_rd
    H4[:, 2:, :2] = np.transpose(H_rd, (0, 2, 1))
    H4[:, 2:, 2:] = H_dd
    eye = np.eye(2)
    T = np.zeros((4, 6))
    T[:2, :2], T[:2, 2:4] = eye, -eye
    T[2:, 2:4], T[2:, 4:] = -eye, eye
    return np.einsum("ki,akl,lj->aij", T, H4, T)


def _vertex_hessian(e, s_over_d, at_a):
    """Hessian of the vertex gap ``s |xs - xv|``: ``s (I - e e^T) / |xs - xv|``."""
    eye = np.eye(2)
    Hv = s_over_d[:, None, None] * (eye[None] - np.einsum("ai,aj->aij", e, e))
    Hvert = np.zeros((e.shape[0], 6, 6))
    Hvert[:, :2, :2] = Hv
    for sel, off in ((at_a, 2), (~at_a, 4)):
        Hvert[sel, :2, off:off + 2] = -Hv[sel]
        Hvert[sel, off:off + 2, :2] = -Hv[sel]
        Hvert[sel, off:off + 2, off:off + 2] = Hv[sel]
    return Hvert


def node_to_segment(
    xs: np.ndarray, xm: np.ndarray, k: float, depth: float, smoothing: float,
    need_tangent: bool = True,
) -> ContactTerms | None:
    """Penalty contact of slave nodes against a master chain (current coordinates).

    Parameters
    ----------
    xs : ndarray, shape (ns, 2)
        Current (x, y) of the slave nodes (mm).
    xm : ndarray, shape (nm, 2)
        Current (x, y) of the master chain's nodes, in chain order (mm), ``nm >= 2``.
    k : float
        Penalty stiffness (see :func:`penalty_stiffness`).
    depth : float
        Penetrations deeper than this (mm) are ignored (a node that went through the panel).
    smoothing : float
        Penetration (mm) over which the stiffness ramps up from zero.
    need_tangent : bool

    Returns
    -------
    ContactTerms, or None when no slave penetrates the chain.
    """
    g_all, jseg, inner, kv, r, d, L, ev, dv, sv = _gaps(xs, xm)
    act = np.flatnonzero((g_all < 0.0) & (g_all > -depth))
    if act.size == 0:
        return None
    js, inner, kv = jseg[act], inner[act], kv[act]
    r, d, L = r[act], d[js], L[js]
    gv = g_all[act]
    phi, dphi, d2phi = _penalty(gv, k, smoothing)
    pairs = np.stack([act, js, js + 1], axis=1)
    # segment (perpendicular) gap: g = cross(d, r) / |d|, r = xs - xa, d = xb - xa
    c = gv * L
    gr = np.stack([-d[:, 1], d[:, 0]], axis=1) / L[:, None]
    rp = np.stack([r[:, 1], -r[:, 0]], axis=1)
    gd = rp / L[:, None] - (c / L**3)[:, None] * d
    grad = np.concatenate([gr, -gr - gd, gd], axis=1)
    # vertex gap: g = s |xs - xv|, unit direction e
    e = ev[act] * (sv[act] / dv[act])[:, None]
    at_a = kv == js
    gvert = np.zeros((act.size, 6))
    gvert[:, :2] = e
    gvert[at_a, 2:4] = -e[at_a]
    gvert[~at_a, 4:] = -e[~at_a]
    grad = np.where(inner[:, None], grad, gvert)
    force = dphi[:, None] * grad
    K = None
    if need_tangent:
        H6 = np.where(inner[:, None, None], _segment_hessian(r, d, L, c),
                      _vertex_hessian(e, sv[act] / dv[act], at_a))
        K = d2phi[:, None, None] * np.einsum("ai,aj->aij", grad, grad) + dphi[:, None, None] * H6
    return ContactTerms(energy=float(np.sum(phi)), pairs=pairs, force=force, tangent=K)
