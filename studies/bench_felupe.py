"""Peer check of the fold model against FElupe: same mesh, material, eigenstretch and loading.

The hinge of :func:`model.solve_fold` is solved a second time with FElupe
(``RegionBiQuadraticQuad`` + ``FieldPlaneStrain`` + ``SolidBody``, Newton from
``felupe.newtonraphson``) and the fold angle is measured with the same
:func:`model.fold.panel_rotation`. What is shared and what is independent:

* **Shared input**: the skfem ``MeshQuad`` and material map of ``solve_fold(**params).hmesh``
  (converted to a 9-node FElupe mesh by adding edge and face midpoints, i.e. the same
  biquadratic Lagrange space and the same 3 x 3 Gauss rule), the physical parameters, the
  boundary conditions (u_x = 0 on x = 0, u_y = 0 at its bottom point) and the Newton and
  load-stepping controls of :class:`model.SolverOptions`.
* **Independent**: assembly, the plane-strain kinematics and the constitutive law. The
  stress and tangent come from ``felupe.NeoHooke`` (``mu/2 (J^-2/3 I1 - 3) + K/2 (J - 1)^2``,
  the same strain energy as ``model.mechanics``), wrapped in :class:`SwollenNeoHooke`, which
  applies the isotropic eigenstretch ``Fe = F / s`` and the energy convention
  (``s^3 W(Fe)`` per reference volume for ``energy="swollen"``): ``P = c/s Pe(Fe)``,
  ``A = c/s^2 Ae(Fe)``.
* **Same algorithm, felupe's parts**: adaptive load stepping of the swelling stretch with the
  step controls of ``SolverOptions``, an Euler predictor (``K du = -dR/dlam dlam`` assembled
  by felupe), and Newton with a backtracking energy line search (a custom criterion of
  ``felupe.LinesearchPlugin``) converged to ``|R_free| <= rtol |R_free(u=0, lam=1)|``. Plain
  Newton without a line search diverges on this problem in a first step to 10 % load.

Run ``python -m studies.bench_felupe`` to write ``results/bench_felupe.json``. FElupe is an
optional benchmark dependency (``pip install foldq[bench]``).
"""

from __future__ import annotations

import json
import logging
import math
import platform
import statistics
import time
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, replace
from dataclasses import fields as dataclass_fields
from pathlib import Path

import numpy as np
import pandas as pd
from foldq.model import Materials, SolverOptions, model_version, solve_fold
from foldq.model.fold import material_field, panel_rotation
from foldq.model.mechanics import lame_from_young
from foldq.model.mesh import HingeMesh
from foldq.model.solver import FoldSolveError, FoldSolver
from scipy.spatial import cKDTree

__all__ = [
    "BenchCase",
    "BenchConfig",
    "BenchResult",
    "CaseResult",
    "FelupeSolve",
    "SwollenNeoHooke",
    "DEFAULT_CASES",
    "RESULTS_PATH",
    "run",
    "solve_felupe",
]

log = logging.getLogger(__name__)

RESULTS_PATH = Path(__file__).resolve().parent.parent / "results" / "bench_felupe.json"

_MATERIAL_KEYS = (
    "E_gel",
    "nu_gel",
    "E_pdms",
    "nu_pdms",
    "swelling_strain",
    "pdms_swelling_strain",
    "energy",
)


@dataclass(frozen=True)
class BenchCase:
    """One parameter set of the benchmark.

    Attributes
    ----------
    name : str
    overrides : tuple of (str, float)
        Parameters of :func:`model.fold_angle` that differ from ``model.defaults()``.
    """

    name: str
    overrides: tuple[tuple[str, float], ...] = ()

    @property
    def params(self) -> dict:
        return dict(self.overrides)


#: The default hinge and one printed sample (h_gel 0.779, h_pdms 0.473 mm).
DEFAULT_CASES = (
    BenchCase("default"),
    BenchCase("printed_sample", (("h_gel", 0.779), ("h_pdms", 0.473))),
)


@dataclass(frozen=True)
class BenchConfig:
    """Benchmark configuration.

    Attributes
    ----------
    cases : tuple of BenchCase
    repeats : int
        Timed solves per case and code; the median wall time is reported.
    tolerance_deg : float
        Largest accepted difference of the fold angles (deg).
    """

    cases: tuple[BenchCase, ...] = DEFAULT_CASES
    repeats: int = 3
    tolerance_deg: float = 0.3

    def __post_init__(self):
        if not self.cases:
            raise ValueError("cases must not be empty")
        if not isinstance(self.repeats, int) or self.repeats < 1:
            raise ValueError(f"repeats must be an integer >= 1, got {self.repeats!r}")
        if not self.tolerance_deg > 0:
            raise ValueError(f"tolerance_deg must be > 0, got {self.tolerance_deg!r}")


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


def _felupe_mesh(hmesh: HingeMesh):
    """The skfem 4-node mesh as a FElupe 9-node (biquadratic) mesh, same corner numbering."""
    import felupe as fem

    m = hmesh.mesh
    quad = fem.Mesh(np.ascontiguousarray(m.p.T), np.ascontiguousarray(m.t.T), "quad")
    return quad.add_midpoints_edges().add_midpoints_faces()


def _cell_materials(hmesh: HingeMesh, mats: Materials):
    gel = hmesh.material == 1
    E = np.where(gel, mats.E_gel, mats.E_pdms)
    nu = np.where(gel, mats.nu_gel, mats.nu_pdms)
    mu, kappa = lame_from_young(E, nu)
    eps = np.where(gel, mats.swelling_strain, mats.pdms_swelling_strain)
    return mu, kappa, eps


def _vector(solid, field) -> np.ndarray:
    r = solid.assemble.vector(field)
    return np.asarray(r.todense() if hasattr(r, "todense") else r).ravel()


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
    import felupe as fem

    opts = options or SolverOptions()
    if opts.generalized_plane_strain:
        raise ValueError("generalized_plane_strain is not implemented in the FElupe benchmark")
    t0 = time.perf_counter()
    mesh = _felupe_mesh(hmesh)
    region = fem.RegionBiQuadraticQuad(mesh)  # 3 x 3 Gauss-Legendre
    fields = fem.FieldContainer([fem.FieldPlaneStrain(region, dim=2)])
    umat = SwollenNeoHooke(*_cell_materials(hmesh, mats), energy=mats.energy)
    solid = fem.SolidBody(umat, fields)

    X = mesh.points
    plane = np.abs(X[:, 0]) < 1e-9
    if opts.bc == "encastre":
        bounds = {"plane": fem.Boundary(fields[0], mask=plane)}
    else:
        bottom = np.zeros(len(X), dtype=bool)
        bottom[np.flatnonzero(plane)[np.argmin(X[plane, 1])]] = True
        bounds = {
            "plane": fem.Boundary(fields[0], mask=plane, skip=(0, 1)),
            "bottom": fem.Boundary(fields[0], mask=bottom, skip=(1, 0)),
        }
    dof0, dof1 = fem.dof.partition(fields, bounds)
    dV = region.dV

    def residual(u, lam):
        umat.lam = lam
        fields[0].values[:] = u.reshape(-1, 2)
        return _vector(solid, fields)

    def energy(x, lam):
        umat.lam = lam
        F = x.extract()[0]
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
            return float(np.sum(umat.function([F, None])[0] * dV))

    u = np.zeros(fields[0].values.size)
    fref = float(np.linalg.norm(residual(u, 1.0)[dof1]))
    if fref == 0.0:
        return FelupeSolve(0.0, X.copy(), u.reshape(-1, 2), (), 0, 0,
                           time.perf_counter() - t0)

    def check(dx, x, f, xtol, ftol, dof1=None, dof0=None, items=None, eps=1e-3):
        fnorm = float(np.linalg.norm(np.asarray(f).ravel()[dof1])) / fref
        return float(np.linalg.norm(dx)), fnorm, fnorm <= ftol

    # energy of the last accepted iterate: the plugin links the body's field to each trial,
    # so the previous iterate cannot be re-evaluated from ``trial.state.x``
    current = {"lam": 0.0, "energy": 0.0}

    def energy_decrease(trial):
        # Armijo on the total energy, the criterion of model.solver's line search
        E0 = current["energy"]
        En = energy(trial.x, current["lam"])
        slope = float(trial.state.dx[dof1] @ np.asarray(trial.state.fun).ravel()[dof1])
        log.debug("line search alpha %.4g: E0 %.10g, E %.10g, slope %.4g", trial.alpha, E0, En,
                  slope)
        ok = bool(np.isfinite(En)) and (
            En <= E0 + 1e-4 * trial.alpha * slope or abs(slope) < 1e-12 * max(abs(E0), 1.0)
        )
        if ok:
            current["energy"] = En
        return ok

    def newton(u_start, lam):
        umat.lam = lam
        fields[0].values[:] = u_start.reshape(-1, 2)
        current.update(lam=lam, energy=energy(fields, lam))
        search = fem.LinesearchPlugin(residual=False, max_halvings=5, criteria=[energy_decrease])
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
            res = fem.newtonraphson(
                fields, items=[solid], dof1=dof1, dof0=dof0, check=check, tol=opts.rtol,
                maxiter=opts.max_iter, plugins=[search], verbose=0,
            )
        return np.array(res.x[0].values, dtype=float).ravel(), res.iterations

    def predictor(u, lam, dlam):
        h = 1e-6
        dR = (residual(u, lam + h) - residual(u, lam - h)) / (2 * h)
        umat.lam = lam
        fields[0].values[:] = u.reshape(-1, 2)
        K = solid.assemble.matrix(fields)
        # partition() takes the residual r and solve() returns du with K du = -r
        system = fem.solve.partition(fields, K, dof1, dof0, dR * dlam)
        du = np.asarray(fem.solve.solve(*system)).ravel()
        return u + du

    lam, dlam = 0.0, opts.initial_step
    steps: list[float] = []
    iterations = cuts = 0
    while lam < 1.0 - 1e-12:
        dlam = min(dlam, 1.0 - lam)
        try:
            un, its = newton(predictor(u, lam, dlam), lam + dlam)
        except (fem.NewtonConvergenceError, FloatingPointError) as err:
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
    phi = panel_rotation(hmesh, X.T, u)
    return FelupeSolve(
        angle_deg=-2.0 * math.degrees(phi),
        points=X.copy(),
        displacement=u.reshape(-1, 2),
        load_steps=tuple(steps),
        iterations=iterations,
        cut_steps=cuts,
        seconds=time.perf_counter() - t0,
    )


@dataclass(frozen=True)
class CaseResult:
    """Fold angles and wall times of one case (angles in deg, times in s).

    ``angle_foldq`` is foldq solved from rest on the benchmark problem (``foldq_options``:
    the model's options with the features the FElupe model lacks switched off, i.e.
    ``contact=False``); ``angle_foldq_model`` is ``solve_fold(**params).angle_deg`` with the
    model's own options, so ``angle_foldq_model - angle_foldq`` is the effect of those features.
    """

    name: str
    params: dict
    angle_foldq: float
    angle_foldq_model: float
    angle_felupe: float
    foldq_options: dict
    mesh_spec: dict
    seconds_foldq: tuple[float, ...]
    seconds_felupe: tuple[float, ...]
    ndof_foldq: int
    ndof_felupe: int
    nodes_match: float
    load_steps_foldq: tuple[float, ...]
    load_steps_felupe: tuple[float, ...]
    iterations_foldq: int
    iterations_felupe: int

    @property
    def difference_deg(self) -> float:
        """felupe minus foldq (deg)."""
        return self.angle_felupe - self.angle_foldq

    @property
    def model_feature_effect_deg(self) -> float:
        """``solve_fold`` minus the benchmark problem's foldq angle (deg)."""
        return self.angle_foldq_model - self.angle_foldq

    @property
    def median_foldq(self) -> float:
        return statistics.median(self.seconds_foldq)

    @property
    def median_felupe(self) -> float:
        return statistics.median(self.seconds_felupe)

    @property
    def time_ratio(self) -> float:
        """Median wall time felupe / foldq."""
        return self.median_felupe / self.median_foldq

    def to_dict(self) -> dict:
        d = asdict(self)
        d.update(
            difference_deg=self.difference_deg,
            model_feature_effect_deg=self.model_feature_effect_deg,
            median_seconds_foldq=self.median_foldq,
            median_seconds_felupe=self.median_felupe,
            time_ratio=self.time_ratio,
        )
        return d


@dataclass(frozen=True)
class BenchResult:
    """Result of :func:`run`."""

    cases: tuple[CaseResult, ...]
    config: BenchConfig
    felupe_version: str
    model_version: str
    versions: dict = field(default_factory=dict)

    @property
    def max_difference_deg(self) -> float:
        return max(abs(c.difference_deg) for c in self.cases)

    @property
    def passed(self) -> bool:
        """All angles agree within ``config.tolerance_deg``."""
        return self.max_difference_deg <= self.config.tolerance_deg

    @property
    def time_ratio(self) -> float:
        """Sum of median felupe times over the sum of median foldq times."""
        return sum(c.median_felupe for c in self.cases) / sum(c.median_foldq for c in self.cases)

    def to_dict(self) -> dict:
        return {
            "felupe_version": self.felupe_version,
            "model_version": self.model_version,
            "versions": self.versions,
            "timing": _TIMING_NOTE,
            "tolerance_deg": self.config.tolerance_deg,
            "repeats": self.config.repeats,
            "max_difference_deg": self.max_difference_deg,
            "passed": self.passed,
            "time_ratio_felupe_over_foldq": self.time_ratio,
            "cases": [c.to_dict() for c in self.cases],
        }

    def to_frame(self) -> pd.DataFrame:
        cols = ("name", "angle_foldq", "angle_felupe", "difference_deg", "median_foldq",
                "median_felupe", "time_ratio", "ndof_foldq", "ndof_felupe")
        return pd.DataFrame([{k: getattr(c, k) for k in cols} for c in self.cases])


def _nodes_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Hausdorff distance of two node sets, shape (n, 2) (inf when their sizes differ)."""
    if a.shape != b.shape:
        return math.inf
    return float(max(cKDTree(b).query(a)[0].max(), cKDTree(a).query(b)[0].max()))


def _json_safe(obj):
    if isinstance(obj, Mapping):
        return {k: _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_json_safe(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


_TIMING_NOTE = (
    "wall time per solve from rest to full swelling, median of `repeats`; foldq: FoldSolver "
    "construction (basis, sparse pattern) + material_field + solve; felupe: 9-node mesh "
    "conversion + RegionBiQuadraticQuad + SolidBody + solve; both on the same HingeMesh"
)


def _versions() -> dict:
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version()}
    for pkg in ("felupe", "scikit-fem", "numpy", "scipy"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = None
    return out


#: SolverOptions switches of model features that the FElupe model does not reproduce.
_UNMATCHED_FEATURES = {"contact": False}


def _bulk_options(p: Mapping) -> SolverOptions:
    """The fold model's solver options for ``p`` with the unmatched features switched off."""
    opts = SolverOptions(generalized_plane_strain=bool(p["generalized_plane_strain"]), bc=p["bc"])
    names = {f.name for f in dataclass_fields(SolverOptions)}
    off = {k: v for k, v in _UNMATCHED_FEATURES.items() if k in names}
    return replace(opts, **off) if off else opts


def _run_case(case: BenchCase, repeats: int) -> CaseResult:
    ref = solve_fold(**case.params)  # mesh, material map and all parameters from the model
    p = ref.params
    hmesh = ref.hmesh
    mats = Materials(**{k: p[k] for k in _MATERIAL_KEYS})
    opts = _bulk_options(p)

    t_foldq, t_felupe = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        solver = FoldSolver(hmesh, opts)
        steps: list[float] = []
        u, stats = solver.solve(material_field(solver, mats),
                                callback=lambda lam, _u, s=steps: s.append(lam))
        t_foldq.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        fe = solve_felupe(hmesh, mats, opts)
        t_felupe.append(time.perf_counter() - t0)
    angle_foldq = -2.0 * math.degrees(panel_rotation(hmesh, solver.basis.doflocs, u))
    res = CaseResult(
        name=case.name,
        params=dict(p),
        angle_foldq=angle_foldq,
        angle_foldq_model=ref.angle_deg,
        foldq_options=asdict(opts),
        mesh_spec=asdict(hmesh.spec),
        angle_felupe=fe.angle_deg,
        seconds_foldq=tuple(t_foldq),
        seconds_felupe=tuple(t_felupe),
        ndof_foldq=int(solver.ndof),
        ndof_felupe=fe.ndof,
        nodes_match=_nodes_distance(solver.basis.doflocs.T, fe.points),
        load_steps_foldq=tuple(steps),
        load_steps_felupe=fe.load_steps,
        iterations_foldq=stats.iterations,
        iterations_felupe=fe.iterations,
    )
    log.info(
        "%s: foldq %.4f deg, felupe %.4f deg (diff %.2e); median %.3f s vs %.3f s (ratio %.2f)",
        case.name, res.angle_foldq, res.angle_felupe, res.difference_deg, res.median_foldq,
        res.median_felupe, res.time_ratio,
    )
    if res.nodes_match > 1e-9:
        log.warning("%s: felupe and foldq node sets differ by %.3g mm", case.name,
                    res.nodes_match)
    return res


def run(config: BenchConfig | None = None) -> BenchResult:
    """Solve every case with foldq and FElupe and compare fold angles and wall times.

    Parameters
    ----------
    config : BenchConfig, optional

    Returns
    -------
    BenchResult
    """
    import felupe as fem

    config = config or BenchConfig()
    cases = tuple(_run_case(c, config.repeats) for c in config.cases)
    return BenchResult(
        cases=cases, config=config, felupe_version=fem.__version__,
        model_version=model_version(), versions=_versions(),
    )


def write(result: BenchResult, path: Path = RESULTS_PATH) -> Path:
    """Write ``result.to_dict()`` as JSON to ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(_json_safe(result.to_dict()), indent=2) + "\n")
    return path


if __name__ == "__main__":
    result = run()
    out = write(result)
    print(result.to_frame().to_string(index=False))
    print(f"max |diff| {result.max_difference_deg:.2e} deg (tolerance "
          f"{result.config.tolerance_deg} deg): {'PASS' if result.passed else 'FAIL'}; "
          f"time ratio felupe/foldq {result.time_ratio:.2f}; written {out}")
