"""The fold model as a black box: ``fold_angle(**params) -> degrees``.

``fold_angle`` and ``solve_fold`` take the physical parameters of the hinge as keywords (see
:func:`defaults`); :class:`FoldModel` is the reusable solver object behind them, which keeps the
mesh topology, sparse pattern and solutions between calls.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from . import params as _params
from .gel_field import FieldGelLaw, fit_gel_field
from .materials import Materials
from .mechanics import lame_from_young
from .mesh import HingeMesh, build_mesh
from .params import DEFAULT_HINGE_WIDTH
from .solver import FoldSolveError, FoldSolver, MaterialField, NewtonStats, quiet_numerics
from .spec import FoldSpec, parse

__all__ = [
    "DEFAULT_HINGE_WIDTH",
    "FoldModel",
    "FoldResult",
    "FoldSolveError",
    "FoldSpec",
    "check_params",
    "fold_result",
    "defaults",
    "material_arrays",
    "material_field",
    "fold_angle",
    "solve_fold",
    "panel_rotation",
    "model_version",
]

log = logging.getLogger(__name__)

#: Physical parameters of ``fold_angle`` (numbers) and their units (from ``model.params``).
PARAMETERS = _params.units()
#: Model choices accepted as keywords too.
OPTIONS = _params.option_names()


def model_version() -> str:
    """Identity of the fold model for run stores (bump on any change of its numbers)."""
    return "foldq.model/4"


def defaults() -> dict:
    """Every default parameter of :func:`fold_angle` (physical values and model choices).

    Generated from the table in :mod:`model.params` (name, unit, default, allowed range).
    """
    return _params.defaults()


def check_params(params: Mapping) -> dict:
    """Validate fold parameters and fill in the defaults.

    Returns
    -------
    dict
        Every parameter, converted (see :meth:`FoldSpec.from_params`, which also builds the
        specs; pass a FoldSpec down instead of re-checking the dict).

    Raises
    ------
    ValueError
        Unknown names or values outside their range; the message names the parameter.
    """
    return FoldSpec.from_params(params).params


def material_field(solver: FoldSolver, mats: Materials, E_gel_field=None) -> MaterialField:
    """Quadrature-point material arrays for ``solver``'s mesh.

    Parameters
    ----------
    E_gel_field : callable, optional
        ``E_gel_field(x, y) -> E`` (kPa) at quadrature points, replacing the uniform gel
        modulus (used by model extensions such as a cross-link gradient).
    """
    qp = solver.qp if E_gel_field is not None else None
    return material_arrays(solver.hmesh.material, solver.nq, mats, E_gel_field, qp)


def material_arrays(
    material: np.ndarray, nq: int, mats: Materials, E_gel_field=None, qp=None
) -> MaterialField:
    """Quadrature-point material arrays from an element material map (2D or 3D meshes).

    Parameters
    ----------
    material : ndarray of int, shape (nelements,)
        0 PDMS, 1 gel.
    nq : int
        Quadrature points per element.
    mats : Materials
    E_gel_field : callable, optional
        ``E_gel_field(x, y) -> E`` (kPa), evaluated at ``qp[0], qp[1]``.
    qp : ndarray, shape (dim, nelements, nq), optional
        Quadrature-point coordinates (mm), needed with ``E_gel_field``.
    """
    gel = (material == 1)[:, None] & np.ones((1, nq), dtype=bool)
    E_gel = mats.E_gel if E_gel_field is None else E_gel_field(*qp[:2])
    E = np.where(gel, E_gel, mats.E_pdms)
    nu = np.where(gel, mats.nu_gel, mats.nu_pdms)
    mu, kappa = lame_from_young(E, nu)
    eps = np.where(gel, mats.swelling_strain, mats.pdms_swelling_strain)
    if mats.gel_model == "field":
        scale = (None if E_gel_field is None
                 else np.broadcast_to(E_gel / mats.E_gel, gel.shape)[gel])
        law = FieldGelLaw(fit_gel_field(mats.E_gel, mats.nu_gel, mats.swelling_strain), scale)
        return MaterialField(mu=mu, kappa=kappa, eps=np.where(gel, 0.0, eps),
                             energy=mats.energy, law=law, law_mask=gel)
    return MaterialField(mu=mu, kappa=kappa, eps=eps, energy=mats.energy)


def panel_rotation(hmesh: HingeMesh, doflocs: np.ndarray, u: np.ndarray) -> float:
    """Least-squares rigid rotation (rad, counter-clockwise) of the outer half of the panel.

    For ``variant="bilayer"`` (no panel) the rotation of the free end cross-section.
    """
    g = hmesh.geometry
    x0 = max(g.gel_end, g.panel_start) if g.variant != "bilayer" else 0.0
    sel = doflocs[0] >= x0 + 0.5 * (g.half_length - x0) if g.variant != "bilayer" else (
        doflocs[0] >= g.half_length - 1e-9
    )
    X = doflocs[:, sel]
    x = X + np.vstack([u[0 : 2 * doflocs.shape[1] : 2][sel], u[1 : 2 * doflocs.shape[1] : 2][sel]])
    Xc = X - X.mean(axis=1, keepdims=True)
    xc = x - x.mean(axis=1, keepdims=True)
    H = Xc @ xc.T
    return math.atan2(H[0, 1] - H[1, 0], H[0, 0] + H[1, 1])


@dataclass(frozen=True)
class FoldResult:
    """One solved fold.

    Attributes
    ----------
    angle_deg : float
        Fold angle (deg): relative rotation of the two panels, positive when the gel swells
        (the paper's theta2 sense, convex gel side).
    params : dict
        All parameters of the solve (defaults filled in).
    hmesh : HingeMesh
        The half-model mesh.
    doflocs : ndarray, shape (2, nnodes)
        Reference coordinates of the quadratic nodes (mm).
    displacement : ndarray, shape (2, nnodes)
        Nodal displacement (mm).
    stretch_z : float
        Out-of-plane stretch (1 in plane strain).
    stats : NewtonStats
    """

    angle_deg: float
    params: dict
    hmesh: HingeMesh = field(repr=False)
    doflocs: np.ndarray = field(repr=False)
    displacement: np.ndarray = field(repr=False)
    stretch_z: float
    stats: NewtonStats

    @property
    def state(self) -> np.ndarray:
        """The solver's state vector (interleaved displacements, then the out-of-plane stretch
        with generalised plane strain): a warm start for a nearby solve
        (:meth:`FoldModel.solve_spec` ``u0``)."""
        u = self.displacement.T.ravel()
        if self.params.get("generalized_plane_strain"):
            u = np.concatenate([u, [self.stretch_z]])
        return u

    @property
    def deformed(self) -> np.ndarray:
        """Deformed node coordinates, shape (2, nnodes)."""
        return self.doflocs + self.displacement

    def to_dict(self) -> dict:
        return {
            "angle_deg": self.angle_deg,
            "newton_iterations": self.stats.iterations,
            "load_steps": self.stats.load_steps,
            "seconds": self.stats.seconds,
            "stretch_z": self.stretch_z,
            "ndof": int(self.displacement.size),
            "params": dict(self.params),
        }

    def to_frame(self) -> pd.DataFrame:
        """Nodes with reference and deformed coordinates and displacements (mm)."""
        return pd.DataFrame(
            {
                "X": self.doflocs[0],
                "Y": self.doflocs[1],
                "ux": self.displacement[0],
                "uy": self.displacement[1],
                "x": self.deformed[0],
                "y": self.deformed[1],
            }
        )


class FoldModel:
    """Reusable fold solver: caches one :class:`FoldSolver` per mesh topology.

    Parameters
    ----------
    warm : {"reference", "previous", None}
        Initial guess for each solve. ``"reference"`` (default) starts Newton from the solution
        of the default parameters on the same topology, so the result depends on the inputs
        only (identical numbers whatever the evaluation order); ``"previous"`` starts from the
        last solution on that topology (fastest in sweeps); ``None`` always steps from rest.
    """

    def __init__(self, warm: str | None = "reference"):
        if warm not in ("reference", "previous", None):
            raise ValueError(f"warm must be 'reference', 'previous' or None, got {warm!r}")
        self.warm = warm
        self._solvers: dict = {}
        self._start: dict = {}

    def _solver(self, spec: FoldSpec) -> tuple[FoldSolver, tuple]:
        hmesh = build_mesh(spec.geometry, spec.mesh)
        key = (hmesh.topology_key, spec.options)
        solver = self._solvers.get(key)
        solver = FoldSolver(hmesh, spec.options) if solver is None else solver.on_mesh(hmesh)
        self._solvers[key] = solver
        return solver, key

    def solve(self, E_gel_field=None, **params) -> FoldResult:
        """Solve the fold for ``params`` (see :func:`defaults`); raises FoldSolveError."""
        return self.solve_spec(parse(params), E_gel_field)

    def topology(self, spec: FoldSpec) -> tuple:
        """Key of the mesh topology of ``spec``: solutions transfer between equal keys."""
        return (build_mesh(spec.geometry, spec.mesh).topology_key, spec.options)

    def solve_spec(self, spec: FoldSpec, E_gel_field=None, u0=None) -> FoldResult:
        """Solve the fold for a checked :class:`FoldSpec`.

        Parameters
        ----------
        spec : FoldSpec
        E_gel_field : callable, optional
            See :func:`material_field`.
        u0 : ndarray, optional
            Initial guess (the :meth:`FoldResult.state` of a solve on the same topology),
            overriding the model's ``warm`` policy for this call.

        Raises
        ------
        FoldSolveError
            For every failure of the solve (non-convergence, singular tangent, degenerate
            mesh, non-finite stresses or result); logged at DEBUG with the parameters.
        """
        try:
            with quiet_numerics():
                solver, key = self._solver(spec)
                fld = material_field(solver, spec.materials, E_gel_field)
                if u0 is not None:
                    u0 = np.asarray(u0, dtype=float)
                    if u0.shape != (solver.ndof,):
                        raise ValueError(f"u0 must have shape ({solver.ndof},) (the state of a "
                                         f"solve on the same topology), got {u0.shape}")
                elif self.warm == "previous":
                    u0 = self._start.get(key)
                elif self.warm == "reference":
                    u0 = self._reference_start(key, solver, spec)
                u, stats = solver.solve(fld, u0=u0)
                result = fold_result(solver, u, stats, spec.params)
        except FoldSolveError as err:
            log.debug("fold solve failed for %s: %s", spec.params, err)
            raise
        if self.warm == "previous":
            self._start[key] = u
        return result

    #: Parameters of the reference solve taken from the spec (they fix the mesh topology).
    _REFERENCE_KEEP = ("variant", "gel_model", "energy", "bc", "generalized_plane_strain", "refine",
                       "panel_thickness", "strip_length", "overlap", "bridge_margin", "bond",
                       "panel")

    def _reference_start(self, key, solver, spec: FoldSpec):
        if key not in self._start:
            try:
                ref = FoldSpec.from_params({k: spec[k] for k in self._REFERENCE_KEEP})
                rsolver = solver.on_mesh(build_mesh(ref.geometry, ref.mesh))
                if rsolver.hmesh.topology_key != solver.hmesh.topology_key:
                    self._start[key] = None
                else:
                    self._start[key], _ = rsolver.solve(material_field(rsolver, ref.materials))
            except (FoldSolveError, ValueError):
                self._start[key] = None
        return self._start[key]

    def angle(self, **params) -> float:
        """Fold angle in degrees."""
        return self.solve(**params).angle_deg

def fold_result(solver: FoldSolver, u: np.ndarray, stats: NewtonStats, p: dict) -> FoldResult:
    """The :class:`FoldResult` of a converged state ``u`` of ``solver`` (2D solvers).

    Raises
    ------
    FoldSolveError
        The angle or the out-of-plane stretch is not finite (never returned as a result).
    """
    loc = solver.basis.doflocs
    phi = panel_rotation(solver.hmesh, loc, u)
    n = loc.shape[1]
    disp = np.vstack([u[0 : 2 * n : 2], u[1 : 2 * n : 2]])
    lz = float(u[-1]) if solver.options.generalized_plane_strain else 1.0
    angle = -2.0 * math.degrees(phi)
    if not (math.isfinite(angle) and math.isfinite(lz)):
        raise FoldSolveError("non-finite fold angle", 1.0, stats.iterations)
    return FoldResult(
        angle_deg=angle,
        params=p,
        hmesh=solver.hmesh,
        doflocs=loc,
        displacement=disp,
        stretch_z=lz,
        stats=stats,
    )


_MODEL = FoldModel(warm=None)


def solve_fold(**params) -> FoldResult:
    """Solve the hinge for ``params`` and return the full :class:`FoldResult`.

    Parameters are those of :func:`fold_angle`.
    """
    return _MODEL.solve(**params)


def fold_angle(**params) -> float:
    """Fold angle (deg) of the hinge cooled from 45 C to 22 C.

    Parameters
    ----------
    h_gel, h_pdms : float
        Gel thickness and PDMS thickness under the gel in the hinge (mm).
    hinge_width : float
        Gel length along the strip (mm); default ``DEFAULT_HINGE_WIDTH``.
    E_gel, nu_gel : float
        Swollen gel (22 C) Young's modulus (kPa) and Poisson ratio.
    E_pdms, nu_pdms : float
        PDMS Young's modulus (kPa) and Poisson ratio.
    swelling_strain : float
        Free linear swelling strain of the gel from 45 C to 22 C.
    pdms_swelling_strain : float
        Free linear swelling strain of the PDMS (default 0).
    variant, energy, bc, generalized_plane_strain, refine
        Model choices, see :func:`defaults`.

    Returns
    -------
    float
        Fold angle in degrees, positive in the paper's theta2 sense.

    Raises
    ------
    ValueError
        Unknown parameter name, a value of the wrong type, or outside its range (the message
        names the field and the allowed values; see ``model.params``).
    FoldSolveError
        Any failure of the solve (non-convergence, singular tangent, degenerate mesh,
        non-finite stresses or angle), with its reason and load fraction; a non-finite angle
        is never returned. numpy/scipy warnings are logged at DEBUG, not shown.
    """
    return _MODEL.angle(**params)

