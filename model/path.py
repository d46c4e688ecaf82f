"""Temperature-path (incremental) formulation of the hinge cooled from 45 C to 22 C.

The paper assigns temperature-dependent E and nu to the gel (linear in T between the measured
45 C and 22 C values) and a temperature-dependent expansion coefficient. With a hyperelastic
law only the final (22 C) properties matter; if instead the elastic law is integrated along the
cooling path, stress built up while the gel is still stiff is kept when it softens. This module
implements that reading as a total-Lagrangian incremental update at the quadrature points::

    P_{n+1} = P_n + P_NH(F_{n+1}; m_{n+1}, s_{n+1}) - P_NH(F_n; m_{n+1}, s_n)

(``m`` the moduli mu, kappa at step n+1, ``s`` the swelling stretch)

whose tangent is the neo-Hookean tangent at the current moduli. Within one step the update is
the gradient of ``W_NH(F; mu_{n+1}, s_{n+1}) + C_n : F`` with a frozen ``C_n``, so Newton keeps
its energy line search. With constant moduli the update telescopes to ``P_NH(F_{n+1})``: the
hyperelastic model is recovered exactly (checked in the tests).
"""

from __future__ import annotations

import logging
import time
from dataclasses import asdict, dataclass

import numpy as np

from .fold import FoldResult, fold_result, material_field
from .materials import SWELLING_READINGS, T_COLD, T_HOT, free_swelling_curve
from .mechanics import first_piola, lame_from_young
from .mesh import build_mesh
from .solver import FoldSolveError, FoldSolver, MaterialField, NewtonStats, quiet_numerics
from .spec import FoldSpec, parse

__all__ = ["CoolingPath", "PathSolver", "PathModel", "path_fields", "fold_angle_path"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class CoolingPath:
    """The cooling history of the gel.

    Attributes
    ----------
    E_gel_hot, nu_gel_hot : float
        Gel modulus (kPa) and Poisson ratio at ``T_hot`` (paper: 324 kPa, 0.14). The 22 C values
        are the ``E_gel``/``nu_gel`` of the fold parameters; both are linear in T in between.
    reading : {"secant", "integrated", "table"}
        Shape of the free-swelling curve eps(T) along the path (``materials.free_swelling_curve``),
        scaled so that eps(T_cold) equals the fold's ``swelling_strain``.
    n_steps : int
        Temperature increments from ``T_hot`` to ``T_cold`` (uniform in T).
    T_hot, T_cold : float
        Start and end temperature (deg C).
    """

    E_gel_hot: float = 324.0
    nu_gel_hot: float = 0.14
    reading: str = "secant"
    n_steps: int = 23
    T_hot: float = T_HOT
    T_cold: float = T_COLD

    def __post_init__(self):
        if not np.isfinite(self.E_gel_hot) or self.E_gel_hot <= 0:
            raise ValueError(f"E_gel_hot must be a modulus > 0 kPa, got {self.E_gel_hot!r}")
        if not (-1.0 < self.nu_gel_hot < 0.5):
            raise ValueError(f"nu_gel_hot must be in (-1, 0.5), got {self.nu_gel_hot!r}")
        if self.reading not in SWELLING_READINGS:
            raise ValueError(f"reading must be one of {SWELLING_READINGS}, got {self.reading!r}")
        if not isinstance(self.n_steps, int | np.integer) or self.n_steps < 1:
            raise ValueError(f"n_steps must be an integer >= 1, got {self.n_steps!r}")
        if not self.T_hot > self.T_cold:
            raise ValueError("T_hot must exceed T_cold")

    def temperatures(self) -> np.ndarray:
        """Temperatures of the path, shape (n_steps + 1,), from T_hot to T_cold."""
        return np.linspace(self.T_hot, self.T_cold, self.n_steps + 1)

    def fraction(self, T) -> np.ndarray:
        """Swelling fraction eps(T) / eps(T_cold) of the chosen reading (0 at T_hot)."""
        e = free_swelling_curve(np.atleast_1d(T), self.reading, self.T_hot)
        e_end = float(free_swelling_curve(self.T_cold, self.reading, self.T_hot))
        return np.asarray(e) / e_end


def path_fields(
    solver: FoldSolver, p: FoldSpec | dict, path: CoolingPath
) -> list[MaterialField]:
    """Quadrature-point materials at every temperature of ``path``.

    Parameters
    ----------
    solver : FoldSolver
    p : FoldSpec or dict
        Fold parameters (``E_gel``, ``nu_gel`` at T_cold, ``swelling_strain`` ...); a dict is
        parsed with :func:`model.spec.parse`.
    path : CoolingPath

    Returns
    -------
    list of MaterialField, length ``path.n_steps + 1``; the first has zero swelling.
    """
    mats = parse(p).materials
    if mats.gel_model != "thermal":
        raise ValueError("the temperature-path formulation is the thermal analogy's: "
                         f"gel_model must be 'thermal', got {mats.gel_model!r}")
    base = material_field(solver, mats)
    gel = (solver.hmesh.material == 1)[:, None] & np.ones((1, solver.nq), dtype=bool)
    T = path.temperatures()
    w = (T - path.T_cold) / (path.T_hot - path.T_cold)  # 1 at hot, 0 at cold
    frac = path.fraction(T)
    out = []
    for wk, fk in zip(w, frac, strict=True):
        E = wk * path.E_gel_hot + (1.0 - wk) * mats.E_gel
        nu = wk * path.nu_gel_hot + (1.0 - wk) * mats.nu_gel
        mu_g, ka_g = lame_from_young(E, nu)
        mu = np.where(gel, mu_g, base.mu)
        kappa = np.where(gel, ka_g, base.kappa)
        eps = np.where(gel, fk * mats.swelling_strain, fk * mats.pdms_swelling_strain)
        out.append(MaterialField(mu=mu, kappa=kappa, eps=eps, energy=mats.energy))
    return out


def _interp(a: MaterialField, b: MaterialField, t: float) -> MaterialField:
    return MaterialField(
        mu=(1 - t) * a.mu + t * b.mu,
        kappa=(1 - t) * a.kappa + t * b.kappa,
        eps=(1 - t) * a.eps + t * b.eps,
        energy=b.energy,
    )


class PathSolver(FoldSolver):
    """:class:`FoldSolver` with a stress history at the quadrature points.

    Every Newton solve adds the frozen history stress ``C`` (shape (3, 3, nel, nq)) to the
    neo-Hookean stress: residual ``int (P_NH + C) : grad(v)``, energy ``int W_NH + C : F``,
    tangent unchanged.
    """

    _C: np.ndarray | None = None

    @classmethod
    def from_solver(cls, solver: FoldSolver) -> PathSolver:
        """A path solver sharing ``solver``'s mesh, pattern and quadrature data."""
        new = object.__new__(cls)
        new.__dict__.update(solver.__dict__)
        new._C = None
        return new

    def energy(self, u, field, lam):
        E = super().energy(u, field, lam)
        if self._C is not None:
            F = self.deformation_gradient(u)
            E += float(np.sum(np.einsum("iJeq,iJeq->eq", self._C, F) * self.dx))
        return E

    def residual_and_tangent(self, u, field, lam, need_tangent=True):
        R, K = super().residual_and_tangent(u, field, lam, need_tangent)
        if self._C is not None:
            C = self._C
            fe = np.einsum("iJeq,aJeq->eai", C[:2, :2], self.dN * self.dx)
            R = R + np.bincount(self.edofs.ravel(), weights=fe.reshape(-1), minlength=self.ndof)
            if self.options.generalized_plane_strain:
                R[self.ndof_u] += np.sum(C[2, 2] * self.dx)
            R[self.fixed] = 0.0
        return R, K

    def _piola(self, u, field: MaterialField):
        F = self.deformation_gradient(u)
        return first_piola(F, field.mu, field.kappa, 1.0 + field.eps, field.energy)

    def solve_path(
        self, fields: list[MaterialField], max_depth: int = 6
    ) -> tuple[np.ndarray, NewtonStats]:
        """Integrate the cooling path given by ``fields`` (first one: the unswollen state).

        Each step is solved by Newton from the previous state (or the linear extrapolation
        of the last two states); a step that fails is bisected (material fields
        interpolated linearly) up to ``max_depth`` times.

        Returns
        -------
        u : ndarray
            Final state.
        stats : NewtonStats
            ``load_steps`` counts the converged increments, ``cut_steps`` the bisections.

        Raises
        ------
        FoldSolveError
            When a step fails after ``max_depth`` bisections (``load_fraction`` is the
            completed fraction of the path), the stresses at the hot state are not finite or
            the solution is not finite. numpy/scipy warnings are logged at DEBUG.
        """
        with quiet_numerics():
            try:
                u, stats = self._solve_path(fields, max_depth)
            except FloatingPointError as err:
                self._C = None
                raise FoldSolveError(f"{err} at the hot state", 0.0) from err
        if not np.all(np.isfinite(u)):
            raise FoldSolveError("non-finite solution", 1.0, stats.iterations)
        return u, stats

    def _solve_path(self, fields, max_depth):

        t0 = time.perf_counter()
        stats = {"iterations": 0, "factorizations": 0, "residual": np.nan}
        self._C = None
        R0, _ = FoldSolver.residual_and_tangent(
            self, self.initial_state(), fields[-1], 1.0, need_tangent=False
        )
        fref = float(np.linalg.norm(R0)) or 1.0
        u = self.initial_state()
        u_prev = None
        hist = np.zeros((3, 3, self.nel, self.nq))  # P_0 = 0 at the stress-free hot state
        steps = cuts = 0
        n = len(fields) - 1

        def advance(u, u_prev, hist, fa, fb, depth, done, span):
            nonlocal steps, cuts
            # history term: P_n - P_NH(F_n; moduli_{n+1}, s_n)
            fmix = MaterialField(mu=fb.mu, kappa=fb.kappa, eps=fa.eps, energy=fb.energy)
            self._C = hist - self._piola(u, fmix)
            starts = [u] if u_prev is None else [2 * u - u_prev, u]
            for start in starts:
                un, _, _ = self._newton(np.array(start), fb, 1.0, fref, stats)
                if un is not None:
                    hist_new = self._C + self._piola(un, fb)
                    steps += 1
                    return un, u, hist_new
            if depth >= max_depth:
                self._C = None
                raise FoldSolveError(
                    f"path step did not converge after {max_depth} bisections", done,
                    stats["iterations"],
                )
            cuts += 1
            fm = _interp(fa, fb, 0.5)
            u1, up1, h1 = advance(u, None, hist, fa, fm, depth + 1, done, span / 2)
            return advance(u1, up1, h1, fm, fb, depth + 1, done + span / 2, span / 2)

        for k in range(n):
            u, u_prev, hist = advance(u, u_prev, hist, fields[k], fields[k + 1], 0, k / n, 1 / n)
        self._C = None
        self.history = hist
        return u, NewtonStats(
            stats["iterations"], steps, cuts, stats["factorizations"],
            time.perf_counter() - t0, False, stats["residual"],
        )


class PathModel:
    """Fold angle with the temperature-path formulation (mirrors :class:`model.FoldModel`).

    Parameters
    ----------
    path : CoolingPath, optional
        Default path for :meth:`solve`; each call may pass another.
    """

    def __init__(self, path: CoolingPath | None = None):
        self.path = path or CoolingPath()
        self._solvers: dict = {}

    def _solver(self, spec: FoldSpec):
        hmesh = build_mesh(spec.geometry, spec.mesh)
        key = (hmesh.topology_key, spec.options)
        s = self._solvers.get(key)
        if s is None:
            s = PathSolver.from_solver(FoldSolver(hmesh, spec.options))
        else:
            s = PathSolver.from_solver(s.on_mesh(hmesh))
        self._solvers[key] = s
        return s

    def solve(self, path: CoolingPath | None = None, **params) -> FoldResult:
        """Solve the cooling path for fold ``params`` (see :func:`model.defaults`).

        ``params["E_gel"]``, ``params["nu_gel"]`` are the 22 C values; the 45 C values come from
        ``path``. The result's ``params`` carry the path under the key ``"path"``. The path is
        the thermal analogy's incremental formulation, so ``gel_model`` defaults to
        ``"thermal"`` here (``"field"`` raises ValueError).
        """
        path = path or self.path
        spec = parse({"gel_model": "thermal", **params})
        solver = self._solver(spec)
        fields = path_fields(solver, spec, path)
        try:
            u, stats = solver.solve_path(fields)
        except FoldSolveError as err:
            log.debug("path solve failed for %s, %s: %s", params, path, err)
            raise
        res = fold_result(solver, u, stats, spec.params)
        return FoldResult(
            angle_deg=res.angle_deg,
            params={**res.params, "path": asdict(path)},
            hmesh=res.hmesh,
            doflocs=res.doflocs,
            displacement=res.displacement,
            stretch_z=res.stretch_z,
            stats=res.stats,
        )

    def angle(self, path: CoolingPath | None = None, **params) -> float:
        """Fold angle (deg) of the cooling-path solve."""
        return self.solve(path, **params).angle_deg


_MODEL = PathModel()


def fold_angle_path(path: CoolingPath | None = None, **params) -> float:
    """Fold angle (deg) with temperature-dependent gel properties along the cooling path.

    Parameters
    ----------
    path : CoolingPath, optional
        45 C properties, swelling-curve shape and number of steps (default ``CoolingPath()``).
    **params
        Fold parameters as for :func:`model.fold_angle`.
    """
    return _MODEL.angle(path, **params)
