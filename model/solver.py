"""Total-Lagrangian finite-strain solver: assembly, Newton, adaptive load stepping.

The solver is built once per mesh topology and reuses the quadrature data, the sparse
pattern and the previous solution. Per Newton iteration the stress and tangent are computed once
at all quadrature points (vectorised numpy) and contracted with the shape-function gradients;
the global matrix is filled through a precomputed scatter map into a fixed CSR pattern.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu
from skfem import ElementQuad2

from . import contact
from .mechanics import energy_density, tangent_plane
from .mesh import HingeMesh
from .numerics import FoldSolveError, make_basis, quiet_numerics

__all__ = [
    "csr_pattern", "SolverOptions", "FoldSolveError", "NewtonStats", "FoldSolver", "MaterialField",
    "make_basis", "quiet_numerics",
]

log = logging.getLogger(__name__)


def csr_pattern(rows: np.ndarray, cols: np.ndarray, n: int):
    """Fixed CSR pattern of an ``n x n`` matrix assembled from (row, col) entry lists.

    Returns
    -------
    scatter : ndarray of int
        Position in the CSR data array of every entry (duplicates share a position), so
        ``np.bincount(scatter, weights=values, minlength=nnz)`` fills the data array.
    nnz : int
    indptr, indices : ndarray
        The CSR structure (sorted column indices per row).
    row_of : ndarray
        Row of every stored entry.
    """
    key = rows.astype(np.int64) * n + cols
    ukey, scatter = np.unique(key, return_inverse=True)
    r = ukey // n
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.add.at(indptr, r + 1, 1)
    return scatter, ukey.size, np.cumsum(indptr), ukey % n, r


@dataclass(frozen=True)
class SolverOptions:
    """Newton and load-stepping controls.

    Attributes
    ----------
    rtol : float
        Convergence when the residual norm falls below ``rtol`` times the norm of the
        unbalanced swelling force at the undeformed state.
    max_iter : int
        Newton iterations per load step before the step is cut.
    initial_step, min_step, max_step : float
        Load-fraction increments for adaptive stepping from rest.
    generalized_plane_strain : bool
        Solve for a uniform out-of-plane stretch with zero resultant force instead of
        plane strain (out-of-plane stretch 1).
    bc : {"symmetry", "encastre"}
        ``"symmetry"``: u_x = 0 on the symmetry plane x = 0, u_y = 0 at its bottom point;
        ``"encastre"``: u_x = u_y = 0 on the whole plane (the paper's wording).
    intorder : int
        Quadrature order (4: 3 x 3 Gauss points for the biquadratic element).
    contact : bool
        Frictionless penalty contact of the gel's free vertical face (at ``x = gel_end``, above
        the panel top) against the panel's top face: without it the swelling gel wraps around
        the panel corner and interpenetrates the panel. Node-to-segment (the nodes of the gel
        face against the piecewise-linear chain of panel-top nodes within
        ``3 (gel_top - panel_thickness) + 0.5`` mm of the corner), consistent tangent.
    contact_penalty : float
        Penalty stiffness per contact node in units of the largest gel shear modulus (the
        penetration is about ``element size / contact_penalty``).
    contact_smoothing : float
        Penetration (mm) over which the penalty stiffness ramps up from zero (a C2 penalty:
        cubic in the penetration below it, quadratic beyond).
    warm_max_iter : int, optional
        Newton iterations allowed for a warm start at full load before the solve restarts
        from rest (default ``max_iter``). A neighbour's solution moved to another geometry
        starts with a residual of the order of the swelling force, and the damped phase of
        Newton can take 10-15 iterations before it turns quadratic; ``model.solve_batch``
        allows 40.
    """

    rtol: float = 1e-8
    max_iter: int = 14
    initial_step: float = 0.2
    min_step: float = 1e-3
    max_step: float = 1.0
    generalized_plane_strain: bool = False
    bc: str = "symmetry"
    intorder: int = 4
    contact: bool = True
    contact_penalty: float = 100.0
    contact_smoothing: float = 0.005
    warm_max_iter: int | None = None

    def __post_init__(self):
        if self.bc not in ("symmetry", "encastre"):
            raise ValueError(f"bc must be 'symmetry' or 'encastre', got {self.bc!r}")
        if not (0 < self.min_step <= self.initial_step <= self.max_step <= 1.0):
            raise ValueError("need 0 < min_step <= initial_step <= max_step <= 1")
        if not (np.isfinite(self.contact_penalty) and self.contact_penalty > 0):
            raise ValueError(f"contact_penalty must be > 0, got {self.contact_penalty!r}")
        if not (np.isfinite(self.contact_smoothing) and self.contact_smoothing > 0):
            raise ValueError(f"contact_smoothing must be > 0 mm, got {self.contact_smoothing!r}")
        if not (np.isfinite(self.rtol) and self.rtol > 0):
            raise ValueError(f"rtol must be > 0, got {self.rtol!r}")
        if isinstance(self.max_iter, bool) or not isinstance(self.max_iter, int) or (
            self.max_iter < 1
        ):
            raise ValueError(f"max_iter must be an integer >= 1, got {self.max_iter!r}")
        w = self.warm_max_iter
        if w is not None and (isinstance(w, bool) or not isinstance(w, int) or w < 1):
            raise ValueError(f"warm_max_iter must be None or an integer >= 1, got {w!r}")


@dataclass(frozen=True)
class MaterialField:
    """Material parameters at every quadrature point, shape (nelements, nqp).

    ``eps`` is the free linear swelling strain at full load; the load fraction scales it.
    ``law`` (optional) replaces the neo-Hookean at the points of ``law_mask``: an object with
    ``energy_density(F, lam)`` and ``tangent_plane(F, lam)`` (layout of
    :func:`model.mechanics.tangent_plane`), e.g. the field-theory gel of ``model.gel_field``.
    """

    mu: np.ndarray
    kappa: np.ndarray
    eps: np.ndarray
    energy: str = "swollen"
    law: object | None = None
    law_mask: np.ndarray | None = None


@dataclass(frozen=True)
class NewtonStats:
    """Solver statistics of one solve."""

    iterations: int
    load_steps: int
    cut_steps: int
    factorizations: int
    seconds: float
    warm_start: bool
    residual: float


class FoldSolver:
    """Newton solver for the swelling-driven hinge on one mesh topology.

    Parameters
    ----------
    hmesh : HingeMesh
    options : SolverOptions, optional
    """

    def __init__(self, hmesh: HingeMesh, options: SolverOptions | None = None):
        self.options = options or SolverOptions()
        self.hmesh = hmesh
        self.basis = make_basis(hmesh.mesh, ElementQuad2(), self.options.intorder)
        b = self.basis
        self.nb = b.Nbfun
        self.nel = hmesh.mesh.nelements
        self.nq = b.dx.shape[1]
        self._set_quadrature()
        sdofs = b.element_dofs.T  # (nel, nb) scalar dofs
        self.ndof_u = 2 * b.N
        self.edofs = (2 * sdofs[:, :, None] + np.arange(2)).reshape(self.nel, 2 * self.nb)
        gps = self.options.generalized_plane_strain
        self.ndof = self.ndof_u + (1 if gps else 0)
        self._build_pattern()
        self._build_bc()
        self._build_contact()

    def on_mesh(self, hmesh: HingeMesh) -> FoldSolver:
        """This solver moved to a mesh of the same topology (new coordinates).

        The sparse pattern, scatter map and boundary conditions are shared; only the
        quadrature data are recomputed. Returns ``self`` when the coordinates are equal.
        """
        if hmesh is self.hmesh or (
            hmesh.mesh.p.shape == self.hmesh.mesh.p.shape
            and np.array_equal(hmesh.mesh.p, self.hmesh.mesh.p)
            and np.array_equal(hmesh.mesh.t, self.hmesh.mesh.t)
        ):
            return self
        if hmesh.topology_key != self.hmesh.topology_key:
            raise ValueError("on_mesh needs a mesh of the same topology")
        new = object.__new__(FoldSolver)
        new.__dict__.update(self.__dict__)
        new.hmesh = hmesh
        new._set_quadrature()
        new._build_contact()
        return new

    def _set_quadrature(self):
        b = make_basis(self.hmesh.mesh, ElementQuad2(), self.options.intorder)
        self.basis = b
        self.dN = np.stack([b.basis[a][0].grad for a in range(self.nb)])  # (nb, 2, nel, nq)
        self.dx = b.dx  # (nel, nq)
        self.qp = np.asarray(b.global_coordinates())  # (2, nel, nq)

    # ------------------------------------------------------------------ set-up
    def _build_pattern(self):
        ne = 2 * self.nb
        rows = np.repeat(self.edofs, ne, axis=1).ravel()
        cols = np.tile(self.edofs, (1, ne)).ravel()
        if self.options.generalized_plane_strain:
            # the stretch couples to every displacement dof of its element and to itself
            n = self.ndof_u
            rows = np.concatenate([rows, self.edofs.ravel(), np.full(self.edofs.size, n), [n]])
            cols = np.concatenate([cols, np.full(self.edofs.size, n), self.edofs.ravel(), [n]])
        (self._scatter, self._nnz, self._indptr, self._indices,
         self._rows) = csr_pattern(rows, cols, self.ndof)

    def _build_bc(self):
        loc = self.basis.doflocs
        on_plane = np.flatnonzero(np.abs(loc[0]) < 1e-9)
        fixed = [2 * on_plane]
        if self.options.bc == "encastre":
            fixed.append(2 * on_plane + 1)
        else:
            bottom = on_plane[np.argmin(loc[1, on_plane])]
            fixed.append(np.array([2 * bottom + 1]))
        self._set_fixed(np.concatenate(fixed))

    def _set_fixed(self, fixed: np.ndarray) -> None:
        """Record the fixed dofs and their masks on the CSR pattern (zeroed rows/columns, unit
        diagonal); shared by the 2D and 3D solvers, which differ only in which dofs are fixed.
        """
        self.fixed = np.unique(fixed)
        is_fixed = np.zeros(self.ndof, dtype=bool)
        is_fixed[self.fixed] = True
        self._zero = is_fixed[self._rows] | is_fixed[self._indices]
        self._diag_fixed = np.flatnonzero(
            self._zero & (self._rows == self._indices) & is_fixed[self._rows]
        )
        self.free = np.flatnonzero(~is_fixed)
        self._is_free = ~is_fixed

    def _build_contact(self):
        """Slave nodes (gel free face) and master chain (panel top) for the contact option."""
        self._slave = self._master = np.zeros(0, dtype=int)
        g = self.hmesh.geometry
        if not self.options.contact or g.variant == "bilayer":
            return
        is_gel, is_pdms = contact.node_materials(self.basis.element_dofs,
                                                 self.hmesh.material, self.basis.N)
        self._slave, self._master = g.contact_nodes(self.basis.doflocs, is_gel, is_pdms)

    def _contact(self, u, field, need_tangent):
        """Penalty energy, force and tangent of the gel-panel contact (:mod:`model.contact`).

        Returns ``(energy, dofs, force, K)`` with ``dofs`` of shape (na, 6), ``force`` (na, 6)
        and ``K`` (na, 6, 6) for the ``na`` active node-segment pairs.
        """
        if self._slave.size == 0:
            return 0.0, None, None, None
        k = contact.penalty_stiffness(field.mu, self.hmesh.material == 1,
                                      self.options.contact_penalty)
        loc = self.basis.doflocs
        ux = u[: self.ndof_u].reshape(-1, 2)
        xs = loc[:, self._slave].T + ux[self._slave]
        xm = loc[:, self._master].T + ux[self._master]
        terms = contact.node_to_segment(xs, xm, k, 0.5 * self.hmesh.geometry.panel_thickness,
                                        self.options.contact_smoothing, need_tangent)
        if terms is None:
            return 0.0, None, None, None
        pr = terms.pairs
        nodes = np.stack([self._slave[pr[:, 0]], self._master[pr[:, 1]],
                          self._master[pr[:, 2]]], axis=1)
        dofs = (2 * nodes[:, :, None] + np.arange(2)).reshape(-1, 6)
        return terms.energy, dofs, terms.force, terms.tangent

    # ---------------------------------------------------------------- kernels
    def deformation_gradient(self, u: np.ndarray) -> np.ndarray:
        """F of shape (3, 3, nel, nq) for the state vector ``u`` (with stretch if GPS)."""
        ue = u[: self.ndof_u][self.edofs].reshape(self.nel, self.nb, 2)
        H = np.einsum("eai,aJeq->iJeq", ue, self.dN)
        F = np.zeros((3, 3, self.nel, self.nq))
        F[:2, :2] = H
        F[0, 0] += 1.0
        F[1, 1] += 1.0
        F[2, 2] = u[self.ndof_u] if self.options.generalized_plane_strain else 1.0
        return F

    def energy(self, u: np.ndarray, field: MaterialField, lam: float) -> float:
        """Total strain energy (per unit out-of-plane depth) at load fraction ``lam``."""
        F = self.deformation_gradient(u)
        W = energy_density(F, field.mu, field.kappa, 1.0 + lam * field.eps, field.energy)
        if field.law is not None:
            W[field.law_mask] = field.law.energy_density(F[:, :, field.law_mask], lam)
        return float(np.sum(W * self.dx)) + self._contact(u, field, False)[0]

    def residual_and_tangent(
        self, u: np.ndarray, field: MaterialField, lam: float, need_tangent: bool = True
    ):
        """Internal force vector and (optionally) the tangent matrix at load fraction ``lam``."""
        F = self.deformation_gradient(u)
        s = 1.0 + lam * field.eps
        # trial states may invert elements (J <= 0): caught below, not worth a warning
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            P, A, A_p3, A_33 = tangent_plane(F, field.mu, field.kappa, s, field.energy)
            if field.law is not None:
                m = field.law_mask
                P[:, :, m], A[..., m], A_p3[..., m], A_33[m] = field.law.tangent_plane(
                    F[:, :, m], lam)
        if not np.all(np.isfinite(P)):
            raise FloatingPointError("non-finite stress (element inverted)")
        dNdx = self.dN * self.dx  # (nb, 2, nel, nq)
        fe = np.einsum("iJeq,aJeq->eai", P[:2, :2], dNdx)
        R = np.bincount(self.edofs.ravel(), weights=fe.reshape(-1), minlength=self.ndof)
        gps = self.options.generalized_plane_strain
        if gps:
            R[self.ndof_u] = np.sum(P[2, 2] * self.dx)
        _, cdofs, cforce, cK = self._contact(u, field, need_tangent)
        if cdofs is not None:
            R += np.bincount(cdofs.ravel(), weights=cforce.ravel(), minlength=self.ndof)
        R[self.fixed] = 0.0
        if not need_tangent:
            return R, None
        Ke = self._element_matrices(A, dNdx).reshape(-1)
        if gps:
            kus = np.einsum("iJeq,aJeq->eai", A_p3, dNdx).reshape(-1)
            kss = np.sum(A_33 * self.dx)
            vals = np.concatenate([Ke, kus, kus, [kss]])
        else:
            vals = Ke
        data = np.bincount(self._scatter, weights=vals, minlength=self._nnz)
        data[self._zero] = 0.0
        data[self._diag_fixed] = 1.0
        K = sp.csc_matrix((data, self._indices, self._indptr), shape=(self.ndof, self.ndof))
        if cdofs is not None:
            rows = np.repeat(cdofs, 6, axis=1).ravel()
            cols = np.tile(cdofs, (1, 6)).ravel()
            vals = cK.ravel()
            keep = self._is_free[rows] & self._is_free[cols]
            K = K + sp.csc_matrix(
                (vals[keep], (rows[keep], cols[keep])), shape=(self.ndof, self.ndof)
            )
        return R, K

    def _element_matrices(self, A, dNdx):
        """``K_e[a, i, b, k] = sum_q dN[a, J] A[i, J, k, L] dNdx[b, L]`` as batched matmuls.

        Equal to ``einsum("aJeq,iJkLeq,bLeq->eaibk", dN, A, dNdx)``, about 5x faster.
        """
        nel, nq, nb = self.nel, self.nq, self.nb
        Ae = np.moveaxis(A, (4, 5), (0, 1)).reshape(nel, nq, 8, 2)  # e q (i J k) L
        Bq = dNdx.transpose(2, 3, 1, 0)  # e q L b
        tmp = np.matmul(Ae, Bq).reshape(nel, nq, 2, 2, 2, nb)  # e q i J k b
        tmp = tmp.transpose(0, 1, 3, 2, 4, 5).reshape(nel, nq * 2, 4 * nb)  # e (q J) (i k b)
        left = self.dN.transpose(2, 0, 3, 1).reshape(nel, nb, nq * 2)  # e a (q J)
        Ke = np.matmul(left, tmp).reshape(nel, nb, 2, 2, nb)  # e a i k b
        return Ke.transpose(0, 1, 2, 4, 3)

    @staticmethod
    def factorize(K):
        """Sparse LU of the (symmetric) tangent: SuperLU in symmetric mode.

        Raises
        ------
        FloatingPointError
            The tangent is singular or not finite (SuperLU's RuntimeError); the caller cuts the
            step or raises :class:`FoldSolveError`.
        """
        if not np.all(np.isfinite(K.data)):
            raise FloatingPointError("non-finite tangent")
        try:
            return splu(
                K, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.01,
                options={"SymmetricMode": True},
            )
        except RuntimeError as err:  # "Factor is exactly singular"
            raise FloatingPointError(f"singular tangent ({err})") from err

    def initial_state(self) -> np.ndarray:
        u = np.zeros(self.ndof)
        if self.options.generalized_plane_strain:
            u[self.ndof_u] = 1.0
        return u

    # ----------------------------------------------------------------- Newton
    def _newton(self, u, field, lam, fref, stats, max_iter=None):
        """Newton iterations at fixed load with a backtracking energy line search.

        Returns ``(u, iterations, lu)``, with ``u = None`` when it failed (the cause in
        ``stats["reason"]``); ``lu`` is the last factorisation (reused by the next step's
        predictor).
        """
        opts = self.options
        max_iter = max_iter or opts.max_iter
        lu = None
        try:
            R, K = self.residual_and_tangent(u, field, lam)
        except FloatingPointError as err:
            stats["reason"] = str(err)
            return None, 0, None
        E0 = None
        for it in range(1, max_iter + 1):
            rn = np.linalg.norm(R)
            if not np.isfinite(rn):
                stats["reason"] = "non-finite residual"
                return None, it, lu
            if rn <= opts.rtol * fref:
                stats["residual"] = rn / fref
                return u, it - 1, lu
            try:
                lu = self.factorize(K)
            except FloatingPointError as err:
                stats["reason"] = str(err)
                return None, it, None
            stats["factorizations"] += 1
            stats["iterations"] += 1
            du = lu.solve(-R)
            slope = float(du @ R)
            alpha = 1.0
            if E0 is None:
                E0 = self._safe_energy(u, field, lam)
            for _ in range(6):
                un = u + alpha * du
                En = self._safe_energy(un, field, lam)
                # accept any finite energy decrease (Armijo with a small constant); near the
                # solution round-off dominates the energy, so also accept when |du R| is tiny
                if np.isfinite(En) and (
                    En <= E0 + 1e-4 * alpha * slope or abs(slope) < 1e-12 * max(abs(E0), 1.0)
                ):
                    break
                alpha *= 0.5
            else:
                stats["reason"] = "line search found no energy decrease"
                return None, it, lu
            u, E0 = un, En
            try:
                R, K = self.residual_and_tangent(u, field, lam)
            except FloatingPointError as err:
                stats["reason"] = str(err)
                return None, it, lu
        stats["reason"] = f"no convergence in {max_iter} iterations"
        return None, max_iter, lu

    def _safe_energy(self, u, field, lam):
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
            return self.energy(u, field, lam)

    def _load_derivative(self, u, field, lam):
        """dR/dlam at fixed u (central difference of the residual)."""
        h = 1e-6
        Rp, _ = self.residual_and_tangent(u, field, lam + h, need_tangent=False)
        Rm, _ = self.residual_and_tangent(u, field, lam - h, need_tangent=False)
        return (Rp - Rm) / (2 * h)

    def solve(
        self,
        field: MaterialField,
        u0: np.ndarray | None = None,
        callback: Callable[[float, np.ndarray], None] | None = None,
    ) -> tuple[np.ndarray, NewtonStats]:
        """Solve for the equilibrium at full swelling.

        Parameters
        ----------
        field : MaterialField
        u0 : ndarray, optional
            A nearby equilibrium at full load (warm start): Newton starts from it at load
            fraction 1; if that fails, the solve restarts from rest with load stepping.
        callback : callable, optional
            Called as ``callback(load_fraction, u)`` after every converged step.

        Returns
        -------
        u : ndarray
            Nodal displacements (interleaved x, y per node; the out-of-plane stretch last
            with generalised plane strain); always finite.
        stats : NewtonStats

        Raises
        ------
        FoldSolveError
            For every failure (see its docstring): the step size falls below
            ``options.min_step``, the tangent at rest is singular, the stresses at rest are not
            finite, or the solution is not finite. numpy/scipy warnings are logged at DEBUG
            (:func:`quiet_numerics`), never shown.
        """
        t0 = time.perf_counter()
        stats = {"iterations": 0, "factorizations": 0, "residual": np.nan, "reason": ""}
        with quiet_numerics():
            try:
                R0, _ = self.residual_and_tangent(self.initial_state(), field, 1.0,
                                                  need_tangent=False)
            except FloatingPointError as err:
                raise FoldSolveError(f"{err} at rest", 0.0) from err
            fref = np.linalg.norm(R0)
            if not np.isfinite(fref):
                raise FoldSolveError("non-finite swelling force at rest", 0.0)
            if fref == 0.0:
                return self.initial_state(), NewtonStats(0, 0, 0, 0, time.perf_counter() - t0,
                                                         False, 0.0)
            warm = u0 is not None
            u = None
            if warm:
                u, _, _ = self._newton(np.array(u0, dtype=float), field, 1.0, fref, stats,
                                       self.options.warm_max_iter)
                if u is not None:
                    if callback:
                        callback(1.0, u)
                    steps, cuts = 1, 0
                else:
                    log.debug("warm start failed (%s); stepping from rest", stats["reason"])
            if u is None:
                u, steps, cuts = self._step_from_rest(field, fref, stats, callback)
            if not np.all(np.isfinite(u)):
                raise FoldSolveError("non-finite solution", 1.0, stats["iterations"])
        return u, NewtonStats(
            stats["iterations"], steps, cuts, stats["factorizations"],
            time.perf_counter() - t0, warm, stats["residual"],
        )

    def _step_from_rest(self, field, fref, stats, callback):
        """Adaptive load stepping from the undeformed state; returns ``(u, steps, cuts)``."""
        opts = self.options
        u = self.initial_state()
        lam, dlam = 0.0, opts.initial_step
        steps = cuts = 0
        # the unstressed tangent gives the first (linear-elastic) predictor
        try:
            lu = self.factorize(self.residual_and_tangent(u, field, 0.0)[1])
        except FloatingPointError as err:
            raise FoldSolveError(f"{err} at rest", 0.0) from err
        stats["factorizations"] += 1
        while lam < 1.0 - 1e-12:
            dlam = min(dlam, 1.0 - lam)
            pred = u
            if lu is not None:
                # Euler predictor: K du = -dR/dlam dlam with the last factorisation
                try:
                    pred = u + lu.solve(-self._load_derivative(u, field, lam) * dlam)
                except FloatingPointError:
                    pred = u
            un, its, lu_new = self._newton(pred, field, lam + dlam, fref, stats)
            if un is None:
                cuts += 1
                dlam *= 0.5
                if dlam < opts.min_step:
                    raise FoldSolveError(
                        "Newton did not converge and the load step fell below "
                        f"{opts.min_step}; last failure: {stats['reason']}", lam,
                        stats["iterations"],
                    )
                continue
            u, lu = un, (lu_new or lu)
            lam += dlam
            steps += 1
            if callback:
                callback(lam, u)
            if its <= 5:
                dlam = min(opts.max_step, dlam * 2.0)
        return u, steps, cuts
