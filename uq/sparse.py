"""Sparse regression for polynomial chaos: orthogonal matching pursuit with corrected LOO.

Array functions only (no polynomials, no problems): :func:`omp_path` runs orthogonal matching
pursuit (OMP, Pati, Rezaiifar & Krishnaprasad 1993) on a design matrix, and after every step
refits the active terms by least squares and scores them by the *corrected* leave-one-out
error of Chapelle, Vapnik & Bengio (2002), as used for sparse PCE by Blatman & Sudret (2011,
"Adaptive sparse polynomial chaos expansion based on least angle regression", J. Comput.
Phys. 230, 2345-2367, eq. 44-46)::

    eps_LOO = mean(((y - yhat) / (1 - h))**2) / var(y)
    eps_corrected = eps_LOO * n / (n - k) * (1 + trace((Psi_A^T Psi_A)^-1))

(``h`` the diagonal of the hat matrix, ``k`` the active terms). :func:`best_on_path` picks
the step with the smallest corrected error.

Why OMP written here rather than scikit-learn's ``lars_path``/``OrthogonalMatchingPursuit``:
the hybrid scheme needs, at *every* step, the least-squares refit on the active set, the hat
diagonal and ``trace((Psi_A^T Psi_A)^-1)``. OMP's own incremental QR factorisation gives all
three for O(n k) per step, and observation weights (the Bayesian bootstrap of :mod:`uq.pce`)
are a row scaling. With scikit-learn we would still refit and factorise every active set
ourselves, so it would add a dependency (and joblib, threadpoolctl) for the 15-line greedy
selection loop.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

logger = logging.getLogger(__name__)

__all__ = ["OMPStep", "omp_path", "best_on_path"]

_DEPENDENT = 1e-8  # a candidate column whose new direction is below this (relative) is skipped


@dataclass(frozen=True)
class OMPStep:
    """One step of the OMP path: the active columns, their coefficients and the errors.

    Attributes
    ----------
    active : ndarray of int, shape (k,)
        Columns of the design matrix in the model, in the order they entered.
    coef : ndarray, shape (k,)
        Least-squares coefficients of the active columns.
    loo : float
        Relative leave-one-out error ``mean(e_loo**2) / var(y)``.
    loo_corrected : float
        ``loo`` times the Chapelle correction factor (inf when ``k >= n - 1``).
    """

    active: np.ndarray
    coef: np.ndarray
    loo: float
    loo_corrected: float


def omp_path(
    psi: np.ndarray,
    y: np.ndarray,
    *,
    max_terms: int | None = None,
    weights: np.ndarray | None = None,
    first: int | None = 0,
    patience: int | None = None,
) -> list[OMPStep]:
    """Orthogonal matching pursuit path with least-squares refits and (corrected) LOO errors.

    Parameters
    ----------
    psi : ndarray, shape (n, P)
        Design matrix (basis functions evaluated at the training points).
    y : ndarray, shape (n,)
        Training outputs.
    max_terms : int, optional
        Largest active set (default ``min(P, n - 2)``).
    weights : ndarray, shape (n,), optional
        Positive observation weights (weighted least squares; rows scaled by ``sqrt(w)``).
    first : int or None
        Column that enters first (the constant term, 0 by default); None: greedy from start.
    patience : int, optional
        Stop when the corrected LOO error has not improved for this many steps (default:
        run to ``max_terms``).

    Returns
    -------
    list of OMPStep
        One entry per active-set size.
    """
    psi = np.asarray(psi, dtype=float)
    y = np.asarray(y, dtype=float)
    n, p = psi.shape
    if weights is None:
        var_y = float(np.var(y))
    else:
        w = np.asarray(weights, dtype=float)
        w = w * n / np.sum(w)  # mean weight 1
        var_y = float(np.mean(w * (y - np.mean(w * y)) ** 2))
        sw = np.sqrt(w)
        psi, y = psi * sw[:, None], y * sw
    k_max = min(p, n - 2) if max_terms is None else min(max_terms, p, n - 2)
    norms = np.linalg.norm(psi, axis=0)
    usable = norms > 0
    q = np.zeros((n, max(k_max, 0)))
    r_inv = np.zeros((max(k_max, 0), max(k_max, 0)))  # inverse of the triangular factor R
    qty = np.zeros(max(k_max, 0))
    active: list[int] = []
    resid = y.copy()
    h = np.zeros(n)
    trace = 0.0  # trace((Psi_A^T Psi_A)^-1) = ||R^-1||_F^2
    path: list[OMPStep] = []
    best, since = np.inf, 0
    while len(active) < k_max:
        k = len(active)
        if first is not None and not active:
            j = int(first)
        else:
            score = np.abs(psi.T @ resid) / np.where(usable, norms, 1.0)
            score[~usable] = -1.0
            j = int(np.argmax(score))
            if score[j] <= 0:
                break
        v = psi[:, j].copy()
        proj = np.zeros(k)
        for _ in range(2):  # Gram-Schmidt, twice for orthogonality to round-off
            c = q[:, :k].T @ v
            v -= q[:, :k] @ c
            proj += c
        nv = float(np.linalg.norm(v))
        usable[j] = False
        if nv <= _DEPENDENT * norms[j]:
            continue  # numerically in the span of the active columns: never a rank-deficient fit
        # R_new = [[R, proj], [0, nv]]  =>  R_new^-1 = [[R^-1, -R^-1 proj / nv], [0, 1 / nv]]
        col = -(r_inv[:k, :k] @ proj) / nv
        r_inv[:k, k] = col
        r_inv[k, k] = 1.0 / nv
        trace += float(col @ col) + 1.0 / nv**2
        q[:, k] = v / nv
        qty[k] = q[:, k] @ y
        h += q[:, k] ** 2
        resid = resid - qty[k] * q[:, k]
        active.append(j)
        coef = r_inv[: k + 1, : k + 1] @ qty[: k + 1]
        loo, loo_c = _loo(resid, h, var_y, n, k + 1, trace)
        path.append(OMPStep(np.array(active), coef, loo, loo_c))
        if loo_c < best:
            best, since = loo_c, 0
        else:
            since += 1
            if patience is not None and since >= patience:
                break
    return path


def _loo(
    resid: np.ndarray, h: np.ndarray, var_y: float, n: int, k: int, trace: float
) -> tuple[float, float]:
    """Relative LOO error and its corrected value for ``k`` active terms."""
    if var_y <= 0:
        return 0.0, 0.0
    if k >= n - 1 or np.any(h >= 1 - 1e-10):
        return float("inf"), float("inf")
    loo = float(np.mean((resid / (1.0 - h)) ** 2)) / var_y
    return loo, loo * n / (n - k) * (1.0 + trace)


def best_on_path(path: list[OMPStep]) -> OMPStep:
    """The step with the smallest corrected LOO error (the smallest model on ties)."""
    if not path:
        raise ValueError("best_on_path: empty OMP path")
    errs = np.array([s.loo_corrected for s in path])
    return path[int(np.argmin(errs))]
