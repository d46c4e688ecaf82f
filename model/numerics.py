"""Failures and numerics of the fold solvers: :class:`FoldSolveError` (every way a solve can
fail), :func:`quiet_numerics` (numpy/scipy warnings logged at DEBUG, never shown) and
:func:`make_basis` (scikit-fem basis of a mesh, a degenerate mesh as FoldSolveError).
"""

from __future__ import annotations

import contextlib
import logging
import warnings
from collections.abc import Iterator

import numpy as np
from skfem import Basis

__all__ = ["MESH_RESOLUTION", "FoldSolveError", "make_basis", "quiet_numerics"]

log = logging.getLogger(__name__)


class FoldSolveError(RuntimeError):
    """The solve failed: no converged equilibrium at full load.

    Every failure of the solver surfaces as this error: Newton not converging within the
    smallest load step, a singular tangent, non-finite stresses or residuals (inverted
    elements), a degenerate mesh (zero or negative element Jacobian, from scikit-fem), or a
    non-finite solution. It is picklable (process pools, run stores).

    Attributes
    ----------
    load_fraction : float
        Fraction of the swelling load (0..1) reached with a converged state.
    reason : str
        What failed (the last failure of a Newton step for non-convergence).
    iterations : int
        Newton iterations spent.
    """

    def __init__(self, reason: str, load_fraction: float, iterations: int = 0):
        self.reason = reason
        self.load_fraction = float(load_fraction)
        self.iterations = int(iterations)
        super().__init__(f"{reason} (converged up to load fraction {self.load_fraction:.3f})")

    def __reduce__(self):  # picklable across process pools
        return (type(self), (self.reason, self.load_fraction, self.iterations))


@contextlib.contextmanager
def quiet_numerics() -> Iterator[None]:
    """Silence floating-point warnings of numpy and scipy inside a solve; log them at DEBUG.

    The solver checks every state for non-finite values itself and reports failures as
    :class:`FoldSolveError`, so numpy's ``RuntimeWarning`` (overflow, invalid value) and scipy's
    ``LinAlgWarning``/``MatrixRankWarning`` of trial states carry no information for the caller
    and are not shown. Filters that turn a warning into an error (``-W error``) still apply.
    ``warnings.catch_warnings`` is process-global: do not run solves in several threads.
    """
    with np.errstate(all="ignore"), warnings.catch_warnings(record=True) as caught:
        try:
            yield
        finally:
            for w in caught:
                log.debug("captured %s: %s", w.category.__name__, w.message)


#: Smallest element extent relative to the largest coordinate: below it the nodes of an
#: element differ only in their last ~4 significant digits (1e-12 = ~4500 ulps), so the
#: element's geometry, Jacobian and stiffness are round-off.
MESH_RESOLUTION = 1e-12


def make_basis(mesh, element, intorder: int) -> Basis:
    """``skfem.Basis`` of a mesh; a degenerate mesh raises FoldSolveError (load fraction 0).

    Degenerate: an element extent (along any axis) below :data:`MESH_RESOLUTION` times the
    largest coordinate, non-finite coordinates, or a zero, negative or non-finite Jacobian
    (scikit-fem raises a bare ``Exception("Zero Jacobian determinant")`` for these). The
    validated fold parameters (``model.params.MIN_LAYER``) never come near this bound.
    """
    p, t = np.asarray(mesh.p), np.asarray(mesh.t)
    if not np.all(np.isfinite(p)):
        raise FoldSolveError("degenerate mesh: non-finite node coordinates", 0.0)
    ext = np.min(p[:, t].max(axis=1) - p[:, t].min(axis=1))
    scale = max(float(np.max(np.abs(p))), 1e-300)
    if ext < MESH_RESOLUTION * scale:
        raise FoldSolveError(f"degenerate mesh: element extent {ext:.3g} mm below "
                             f"{MESH_RESOLUTION:g} x the coordinates ({scale:.3g} mm)", 0.0)
    try:
        with np.errstate(all="ignore"):
            b = Basis(mesh, element, intorder=intorder)
    except (MemoryError, OSError):  # transient resource errors are not a property of the mesh
        raise
    except Exception as err:  # scikit-fem raises a bare Exception
        raise FoldSolveError(f"degenerate mesh: {err}", 0.0) from err
    if not (np.all(np.isfinite(b.dx)) and np.all(b.dx > 0.0)):
        raise FoldSolveError("degenerate mesh: element with a zero, negative or non-finite "
                             "Jacobian", 0.0)
    return b
