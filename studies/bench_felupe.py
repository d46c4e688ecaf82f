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

Run ``python -m foldq.studies.bench_felupe [--out DIR]`` to write ``DIR/bench_felupe.json``
(default ``./foldq-results``; ``make bench`` passes ``--out results``). FElupe is an
optional benchmark dependency (``pip install foldq[bench]``).
"""

from __future__ import annotations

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
from foldq.model.solver import FoldSolver
from scipy.spatial import cKDTree

from . import io
from .felupe_peer import FelupeSolve, SwollenNeoHooke, solve_felupe

__all__ = [
    "BenchCase",
    "BenchConfig",
    "BenchResult",
    "CaseResult",
    "FelupeSolve",
    "SwollenNeoHooke",
    "DEFAULT_CASES",
    "run",
    "solve_felupe",
]

log = logging.getLogger(__name__)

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


def write(result: BenchResult, path: Path) -> Path:
    """Write ``result.to_dict()`` as JSON to ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    io.write_json(path, result.to_dict())
    return path


if __name__ == "__main__":
    from .paths import main_out

    path = main_out(__doc__.splitlines()[0], "bench_felupe.json")
    result = run()
    out = write(result, path)
    print(result.to_frame().to_string(index=False))
    print(f"max |diff| {result.max_difference_deg:.2e} deg (tolerance "
          f"{result.config.tolerance_deg} deg): {'PASS' if result.passed else 'FAIL'}; "
          f"time ratio felupe/foldq {result.time_ratio:.2f}; written {out}")
