"""foldq.model: finite-strain FE model of the swelling hydrogel/PDMS hinge.

The black box for UQ and other models is :func:`fold_angle`; :func:`solve_fold` returns the full
result (deformed mesh, displacement, solver statistics); :func:`defaults` lists every parameter.
"""

from . import params
from .analytic import timoshenko_curvature, timoshenko_fold_angle
from .batch import BatchResult, FoldAngles, fold_angles, solve_batch
from .fold import (
    DEFAULT_HINGE_WIDTH,
    FoldModel,
    FoldResult,
    FoldSolveError,
    FoldSpec,
    check_params,
    defaults,
    fold_angle,
    model_version,
    solve_fold,
)
from .geometry import HingeGeometry
from .materials import Materials, free_swelling_curve, swelling_strain
from .mesh import MeshSpec, build_mesh
from .solver import FoldSolver, SolverOptions

__all__ = [
    "BatchResult",
    "DEFAULT_HINGE_WIDTH",
    "FoldAngles",
    "FoldModel",
    "FoldResult",
    "FoldSolveError",
    "FoldSolver",
    "FoldSpec",
    "HingeGeometry",
    "Materials",
    "MeshSpec",
    "SolverOptions",
    "build_mesh",
    "check_params",
    "defaults",
    "fold_angle",
    "fold_angles",
    "free_swelling_curve",
    "model_version",
    "params",
    "solve_batch",
    "solve_fold",
    "swelling_strain",
    "timoshenko_curvature",
    "timoshenko_fold_angle",
]
