"""FElupe model of the hinge for the peer check in :mod:`foldq.studies.bench_felupe`.

The same mesh, material and eigenstretch as :func:`foldq.model.solve_fold`, assembled and
solved by FElupe: :class:`SwollenNeoHooke` wraps ``felupe.NeoHooke`` with the isotropic
swelling eigenstretch and the energy convention, :func:`solve_felupe` steps the swelling from
rest to full with the step controls of :class:`foldq.model.SolverOptions`, an Euler predictor
and Newton with a backtracking energy line search (a custom ``felupe.LinesearchPlugin``
criterion). FElupe is an optional benchmark dependency (``pip install foldq[bench]``).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np
from foldq.model import Materials, SolverOptions
from foldq.model.fold import panel_rotation
from foldq.model.mechanics import lame_from_young
from foldq.model.mesh import HingeMesh
from foldq.model.solver import FoldSolveError

__all__ = ["FelupeSolve", "SwollenNeoHooke", "cell_materials", "felupe_mesh", "solve_felupe"]

log = logging.getLogger(__name__)


class SwollenNeoHooke:
    """FElupe user material: ``felupe.NeoHooke`` with an isotropic swelling eigenstretch.

    ``F = Fe s I`` with ``s = 1 + lam * eps`` per cell; the strain energy per reference volume
    is ``c(s) W(F / s)`` with ``c = s^3`` (``energy="swollen"``) or 1 (``"reference"``).

    Parameters
    ----------
    mu, bulk, eps : ndarray, shape (ncells,)
        Shear and bulk modulus (kPa) and free linear swelling strain of every cell.
    energy : {"swollen", "reference"}
    """

    def __init__(self, mu, bulk, eps, energy: str = "swollen"):
        import felupe as fem

        if energy not in ("swollen", "reference"):
            raise ValueError(f"energy must be 'swollen' or 'reference', got {energy!r}")
        self.base = fem.NeoHooke(mu=np.asarray(mu, float), bulk=np.asarray(bulk, float))
        # per-cell parameters broadcast over the last axis: evaluate all cells at once
        self.base.chunksize = None
        self.eps = np.asarray(eps, dtype=float)
        self.energy = energy
        self.lam = 1.0
        self.x = [np.eye(3), np.zeros(0)]

    def _scale(self):
        s = 1.0 + self.lam * self.eps
        c = s**3 if self.energy == "swollen" else np.ones_like(s)
        return s, c

    def function(self, x):
        s, c = self._scale()
        return [c * self.base.function([x[0] / s, x[-1]])[0]]

    def gradient(self, x):
        s, c = self._scale()
        P, statevars = self.base.gradient([x[0] / s, x[-1]])
        return [(c / s) * P, statevars]

    def hessian(self, x):
        s, c = self._scale()
        return [(c / s**2) * self.base.hessian([x[0] / s, x[-1]])[0]]


@dataclass(frozen=True)
class FelupeSolve:
    """A FElupe solution of the hinge.

    Attributes
    ----------
    angle_deg : float
        Fold angle (deg), ``-2 x`` the panel rotation of :func:`model.fold.panel_rotation`.
    points : ndarray, shape (npoints, 2)
        Reference coordinates of the 9-node mesh (mm).
    displacement : ndarray, shape (npoints, 2)
        Nodal displacement (mm).
    load_steps : tuple of float
        Converged load fractions.
    iterations : int
        Newton iterations in total.
    cut_steps : int
    seconds : float
        Wall time of the set-up and the solve (s).
    """

    angle_deg: float
    points: np.ndarray = field(repr=False)
    displacement: np.ndarray = field(repr=False)
    load_steps: tuple[float, ...]
    iterations: int
    cut_steps: int
    seconds: float

    @property
    def ndof(self) -> int:
        return int(self.displacement.size)


def felupe_mesh(hmesh: HingeMesh):
    """The skfem 4-node mesh as a FElupe 9-node (biquadratic) mesh, same corner numbering."""
    import felupe as fem

    m = hmesh.mesh
    quad = fem.Mesh(np.ascontiguousarray(m.p.T), np.ascontiguousarray(m.t.T), "quad")
    return quad.add_midpoints_edges().add_midpoints_faces()


def cell_materials(hmesh: HingeMesh, mats: Materials):
    gel = hmesh.material == 1
    E = np.where(gel, mats.E_gel, mats.E_pdms)
    nu = np.where(gel, mats.nu_gel, mats.nu_pdms)
    mu, kappa = lame_from_young(E, nu)
    eps = np.where(gel, mats.swelling_strain, mats.pdms_swelling_strain)
    return mu, kappa, eps


def _vector(solid, field) -> np.ndarray:
    r = solid.assemble.vector(field)
    return np.asarray(r.todense() if hasattr(r, "todense") else r).ravel()


class _FelupeHinge:
    """The hinge as a FElupe solid: residual, energy, Euler predictor and one Newton solve."""

    def __init__(self, hmesh: HingeMesh, mats: Materials, opts: SolverOptions):
        import felupe as fem

        self.fem = fem
        self.opts = opts
        self.mesh = felupe_mesh(hmesh)
        self.region = fem.RegionBiQuadraticQuad(self.mesh)  # 3 x 3 Gauss-Legendre
        self.fields = fem.FieldContainer([fem.FieldPlaneStrain(self.region, dim=2)])
        self.umat = SwollenNeoHooke(*cell_materials(hmesh, mats), energy=mats.energy)
        self.solid = fem.SolidBody(self.umat, self.fields)
        self.dof0, self.dof1 = fem.dof.partition(self.fields, self._boundaries())
        self.fref = 1.0
        # energy of the last accepted iterate: the plugin links the body's field to each
        # trial, so the previous iterate cannot be re-evaluated from ``trial.state.x``
        self.current = {"lam": 0.0, "energy": 0.0}

    def _boundaries(self) -> dict:
        fem, X = self.fem, self.mesh.points
        field0 = self.fields[0]
        plane = np.abs(X[:, 0]) < 1e-9
        if self.opts.bc == "encastre":
            return {"plane": fem.Boundary(field0, mask=plane)}
        bottom = np.zeros(len(X), dtype=bool)
        bottom[np.flatnonzero(plane)[np.argmin(X[plane, 1])]] = True
        return {
            "plane": fem.Boundary(field0, mask=plane, skip=(0, 1)),
            "bottom": fem.Boundary(field0, mask=bottom, skip=(1, 0)),
        }

    def _set(self, u: np.ndarray, lam: float) -> None:
        self.umat.lam = lam
        self.fields[0].values[:] = u.reshape(-1, 2)

    def residual(self, u: np.ndarray, lam: float) -> np.ndarray:
        self._set(u, lam)
        return _vector(self.solid, self.fields)

    def energy(self, x, lam: float) -> float:
        self.umat.lam = lam
        F = x.extract()[0]
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
            return float(np.sum(self.umat.function([F, None])[0] * self.region.dV))

    def _check(self, dx, x, f, xtol, ftol, dof1=None, dof0=None, items=None, eps=1e-3):
        fnorm = float(np.linalg.norm(np.asarray(f).ravel()[dof1])) / self.fref
        return float(np.linalg.norm(dx)), fnorm, fnorm <= ftol

    def _energy_decrease(self, trial) -> bool:
        # Armijo on the total energy, the criterion of model.solver's line search
        E0 = self.current["energy"]
        En = self.energy(trial.x, self.current["lam"])
        dof1 = self.dof1
        slope = float(trial.state.dx[dof1] @ np.asarray(trial.state.fun).ravel()[dof1])
        log.debug("line search alpha %.4g: E0 %.10g, E %.10g, slope %.4g", trial.alpha, E0, En,
                  slope)
        ok = bool(np.isfinite(En)) and (
            En <= E0 + 1e-4 * trial.alpha * slope or abs(slope) < 1e-12 * max(abs(E0), 1.0)
        )
        if ok:
            self.current["energy"] = En
        return ok

    def newton(self, u_start: np.ndarray, lam: float) -> tuple[np.ndarray, int]:
        fem, opts = self.fem, self.opts
        self._set(u_start, lam)
        self.current.update(lam=lam, energy=self.energy(self.fields, lam))
        search = fem.LinesearchPlugin(residual=False, max_halvings=5,
                                      criteria=[self._energy_decrease])
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
            res = fem.newtonraphson(
                self.fields, items=[self.solid], dof1=self.dof1, dof0=self.dof0,
                check=self._check, tol=opts.rtol, maxiter=opts.max_iter, plugins=[search],
                verbose=0,
            )
        return np.array(res.x[0].values, dtype=float).ravel(), res.iterations

    def predictor(self, u: np.ndarray, lam: float, dlam: float) -> np.ndarray:
        fem, h = self.fem, 1e-6
        dR = (self.residual(u, lam + h) - self.residual(u, lam - h)) / (2 * h)
        self._set(u, lam)
        K = self.solid.assemble.matrix(self.fields)
        # partition() takes the residual r and solve() returns du with K du = -r
        system = fem.solve.partition(self.fields, K, self.dof1, self.dof0, dR * dlam)
        return u + np.asarray(fem.solve.solve(*system)).ravel()


def _step_to_full_swelling(hinge: _FelupeHinge, u: np.ndarray):
    """Adaptive load stepping from rest to ``lam = 1`` (the step rules of model.solver)."""
    opts = hinge.opts
    lam, dlam = 0.0, opts.initial_step
    steps: list[float] = []
    iterations = cuts = 0
    while lam < 1.0 - 1e-12:
        dlam = min(dlam, 1.0 - lam)
        try:
            un, its = hinge.newton(hinge.predictor(u, lam, dlam), lam + dlam)
        except (hinge.fem.NewtonConvergenceError, FloatingPointError) as err:
            cuts += 1
            log.debug("felupe step %.4f -> %.4f failed (%s); halving", lam, lam + dlam, err)
            dlam *= 0.5
            if dlam < opts.min_step:
                raise FoldSolveError(
                    f"felupe Newton did not converge and the load step fell below "
                    f"{opts.min_step}", lam,
                ) from err
            continue
        iterations += its
        u, lam = un, lam + dlam
        steps.append(lam)
        if its <= 5:
            dlam = min(opts.max_step, 2.0 * dlam)
    return u, tuple(steps), iterations, cuts


def solve_felupe(
    hmesh: HingeMesh, mats: Materials, options: SolverOptions | None = None
) -> FelupeSolve:
    """Solve the hinge with FElupe from rest to full swelling.

    Parameters
    ----------
    hmesh : HingeMesh
        The fold model's mesh and material map (``solve_fold(**params).hmesh``).
    mats : Materials
        Moduli, Poisson ratios, swelling strains and energy convention.
    options : SolverOptions, optional
        Newton and load-stepping controls and boundary conditions (plane strain only).

    Returns
    -------
    FelupeSolve

    Raises
    ------
    ValueError
        ``options.generalized_plane_strain`` is set (not implemented here).
    FoldSolveError
        The load step fell below ``options.min_step``.
    """
    opts = options or SolverOptions()
    if opts.generalized_plane_strain:
        raise ValueError("generalized_plane_strain is not implemented in the FElupe benchmark")
    t0 = time.perf_counter()
    hinge = _FelupeHinge(hmesh, mats, opts)
    X = hinge.mesh.points
    u = np.zeros(hinge.fields[0].values.size)
    hinge.fref = float(np.linalg.norm(hinge.residual(u, 1.0)[hinge.dof1]))
    if hinge.fref == 0.0:
        return FelupeSolve(0.0, X.copy(), u.reshape(-1, 2), (), 0, 0,
                           time.perf_counter() - t0)
    u, steps, iterations, cuts = _step_to_full_swelling(hinge, u)
    phi = panel_rotation(hmesh, X.T, u)
    return FelupeSolve(
        angle_deg=-2.0 * math.degrees(phi),
        points=X.copy(),
        displacement=u.reshape(-1, 2),
        load_steps=steps,
        iterations=iterations,
        cut_steps=cuts,
        seconds=time.perf_counter() - t0,
    )
