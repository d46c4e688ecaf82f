"""Regression polynomial chaos expansions (PCE): sparse (OMP) by default, or full least squares.

Germ
----
The expansion is built in a standard *germ* per input (orthonormal polynomials,
:mod:`uq.pce_basis`):

* normal, log-normal, truncated normal and fitted (normal or KDE) inputs: a standard normal
  germ (probabilists' Hermite polynomials);
* uniform inputs: a uniform germ on [-1, 1] (Legendre polynomials).

Physical samples are ``x = F^-1(G(z))`` (:meth:`uq.problem.Problem.from_germ`), which is exactly
affine for normal and uniform inputs (so a polynomial model in those inputs is reproduced
exactly by an expansion of sufficient order) and ``exp`` of an affine map for log-normal
inputs. For truncated normal and KDE inputs the map is a smooth monotone transform. Sobol'
indices are invariant under such per-input monotone transforms, so indices computed in the
germ are those of the model in its physical inputs. The inputs must be independent.

Fitting (``method="sparse"``, default)
--------------------------------------
For every candidate basis, a hyperbolic (q-norm) truncation ``(sum alpha_i**q)**(1/q) <= p``
with ``q`` in ``cross_truncation`` (default 0.5, 0.75, 1) and every order ``p = 1..max_order``
whose basis has at most ``max_candidates`` terms (the whole affordable range: no early
stop), orthogonal matching pursuit selects terms one at a time (:func:`uq.sparse.omp_path`,
at most ``n / 2`` of them, see ``max_fraction``; a path stops 30 steps after its best
step), each active set is refitted by least
squares and scored by its *corrected* leave-one-out error (Blatman & Sudret 2011); the
best (p, active set) of each q is kept, and the *smallest* q whose corrected LOO error is
within a factor ``Q_FACTOR = 2`` of the best of all q is the expansion (its corrected LOO
error is ``loo``). The factor prefers the sparser candidate family (low-order interactions
first) because the LOO error of a greedy selection is optimistic by far more than 2 and
more candidates make it more so: on Sobol' G with a = (0, 0.5, 1, 2, 4, 8) at n = 150 the
overall minimum gave a median index error of 0.059, the rule 0.042 (5 seeds), and Ishigami,
Sobol' G (a = 0, 1, 4.5, 9, 99 x 4) and a 5-input product of linear factors (all
interactions) are as good or better.

Fitting (``method="ols"``)
--------------------------
Ordinary least squares on the full basis of each order ``p = 1..max_order`` with
``n >= oversampling * P`` (every affordable order is tried); closed-form LOO residuals
``e_i = (y_i - yhat_i) / (1 - h_ii)``, relative LOO error ``mean(e**2) / var(y)``; the
lowest order whose LOO error is within round-off (1e-12) of the minimum is chosen.

Confidence intervals
--------------------
Two parts. (1) A Bayesian bootstrap (Rubin 1981) of the coefficients of the selected terms:
every refit weights *all* training points by ``n * Dirichlet(1, ..., 1)`` weights, so no
refit loses points and becomes rank deficient (the multiplicity bootstrap, with ~63 %
distinct points, made 115 of 200 refits of a cubic at n = 30 rank deficient). Refits that are
rank deficient anyway are counted (``n_rank_deficient``), dropped and logged. This part is
conditional on the selected terms. (2) The truncation error it cannot see, from
``err = max(loo, cv_error)``, where ``cv_error`` is a 10-fold cross-validation of the
*whole selection* (OMP path and its length redone on every fold): the LOO error of a greedily
selected model is optimistic (Sobol' G, n = 100: corrected LOO 6e-4, validation error
0.04-0.14), the cross-validated one is honest but pessimistic near the sample size where a
sparse expansion is just recovered (Ishigami, n = 50). An expansion that misses a fraction
``err`` of the variance moves an index ``S`` by at most about ``2 sqrt(err S) + err``
(Cauchy-Schwarz on the partial variances); we use
``hw_trunc = z sqrt(err S (1 - S)) + err`` and ``hw = sqrt(hw_boot**2 + hw_trunc**2)``.
The CIs are therefore conservative where the error estimate is.

A relative error ``max(loo, cv_error)`` above ``LOO_WARN`` (0.1) triggers a ``UserWarning``
and sets ``loo_warning``: the surrogate may then miss more than a tenth of the output
variance and its indices should not be trusted. The cross-validated error is part of the
test because the LOO error of a sparse fit can be optimistic by two orders of magnitude
(Sobol' G, 6 inputs, n = 50: corrected LOO 0.001-0.002, validation error 0.10-0.27); near
the sample size where a sparse fit is just recovered it can warn on a fit that is in fact
exact (Ishigami, n = 50): the fit is then fragile to losing a tenth of its points.
Failed evaluations are dropped from the training set (counted
in ``n_failed``).
"""

from __future__ import annotations

import logging
import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from .evaluate import Evaluation, evaluate
from .pce_basis import design_matrix, germ_distribution, germ_kinds, germ_tables
from .pce_basis import sobol_from_coefficients as _indices
from .pce_fit import bootstrap, cv_error, halfwidth, select_ols, select_sparse
from .problem import Problem
from .sampling import Design, make_design
from .store import RunStore

logger = logging.getLogger(__name__)

__all__ = ["PCEResult", "pce", "fit_pce", "germ_distribution", "LOO_WARN", "METHODS"]

LOO_WARN = 0.1
"""Relative LOO error above which a fit is flagged (``loo_warning``) and a warning raised."""
METHODS = ("sparse", "ols")
SPARSE_TRUNCATIONS = (0.5, 0.75, 1.0)
"""q-norms searched by the sparse fit when ``cross_truncation`` is None."""
_MAX_ORDER = 20
Q_FACTOR = 2.0
"""The sparse fit takes the smallest q whose corrected LOO is within this factor of the best."""


@dataclass(frozen=True)
class PCEResult:
    """A fitted polynomial chaos surrogate with its error and Sobol' indices.

    Attributes
    ----------
    problem : Problem
    order : int
        Order ``p`` of the selected candidate basis.
    cross_truncation : float
        Its q-norm.
    multi_indices : ndarray of int, shape (P, d)
        Degree of each input in each (selected) basis term.
    coefficients : ndarray, shape (P,)
        Coefficients of the orthonormal basis.
    loo : float
        Relative leave-one-out error: corrected (``method="sparse"``) or plain
        ``mean(e_loo**2) / var(y)`` (``"ols"``).
    loo_rmse : float
        Root mean square LOO residual, in output units.
    mean, variance : float
        Output mean and variance from the coefficients.
    S1, ST : ndarray, shape (d,)
    S1_ci, ST_ci : ndarray, shape (d,)
        CI half-widths: Bayesian-bootstrap percentile half-width widened by the truncation
        error (see the module docstring).
    n_evals, n_failed : int
        Training evaluations and how many failed (dropped).
    order_loo : dict
        Smallest LOO error of every order tried.
    conf_level : float
    n_bootstrap : int
    method : {"sparse", "ols"}
    loo_warning : bool
        True when ``max(loo, cv_error) > LOO_WARN``: the surrogate's indices are unreliable.
    n_rank_deficient : int
        Bootstrap refits that were rank deficient (dropped from the CIs).
    cv_error : float
        Relative 10-fold cross-validation error of the whole selection (the LOO error when
        n < 20); ``max(loo, cv_error)`` widens the CIs and sets ``loo_warning``.
    """

    problem: Problem
    order: int
    cross_truncation: float
    multi_indices: np.ndarray
    coefficients: np.ndarray
    loo: float
    loo_rmse: float
    mean: float
    variance: float
    S1: np.ndarray
    ST: np.ndarray
    S1_ci: np.ndarray
    ST_ci: np.ndarray
    n_evals: int
    n_failed: int
    order_loo: dict[int, float]
    conf_level: float = 0.95
    n_bootstrap: int = 0
    polys: tuple[Any, ...] = field(default=(), repr=False, compare=False)
    method: str = "sparse"
    loo_warning: bool = False
    n_rank_deficient: int = 0
    cv_error: float = math.nan

    @property
    def n_terms(self) -> int:
        """Number of terms of the expansion."""
        return int(self.multi_indices.shape[0])

    @property
    def names(self) -> tuple[str, ...]:
        return self.problem.names

    @property
    def q2(self) -> float:
        """``Q2 = 1 - LOO``."""
        return 1.0 - self.loo

    @property
    def sd(self) -> float:
        return float(np.sqrt(self.variance))

    def _as_array(self, samples: Mapping[str, Any] | np.ndarray | Design) -> np.ndarray:
        if isinstance(samples, Design):
            samples = samples.values
        if isinstance(samples, Mapping):
            missing = [n for n in self.names if n not in samples]
            if missing:
                raise ValueError(f"predict: samples lack inputs {missing}")
            cols = [np.atleast_1d(np.asarray(samples[n], dtype=float)) for n in self.names]
            cols = np.broadcast_arrays(*cols)
            return np.column_stack([c.ravel() for c in cols])
        x = np.asarray(samples, dtype=float)
        if x.ndim == 1 and x.size == self.problem.dimension:
            x = x[None, :]
        if x.ndim != 2 or x.shape[1] != self.problem.dimension:
            raise ValueError(
                f"predict: samples must have shape (m, {self.problem.dimension}), got {x.shape}"
            )
        return x

    def predict(self, samples: Mapping[str, Any] | np.ndarray | Design) -> np.ndarray:
        """Surrogate values at physical inputs.

        Parameters
        ----------
        samples : dict, ndarray of shape (m, d) or Design
            A dict name -> value(s) (extra keys such as fixed parameters are ignored), an
            array with one column per input, or a Design.

        Returns
        -------
        ndarray, shape (m,)
        """
        x = self._as_array(samples)
        z = self.problem.to_germ(x)
        return design_matrix(germ_kinds(self.problem), self.multi_indices, z) @ self.coefficients

    def __call__(self, **params: Any) -> float:
        """The surrogate as a model ``f(**params) -> float`` (usable with :func:`evaluate`)."""
        return float(self.predict({n: params[n] for n in self.names})[0])

    def to_frame(self) -> pd.DataFrame:
        """One row per input: S1, S1_ci, ST, ST_ci."""
        return pd.DataFrame(
            {"S1": self.S1, "S1_ci": self.S1_ci, "ST": self.ST, "ST_ci": self.ST_ci},
            index=pd.Index(list(self.names), name="name"),
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable content (enough to rebuild the polynomial)."""
        return {
            "problem": self.problem.to_dict(),
            "order": self.order,
            "cross_truncation": self.cross_truncation,
            "multi_indices": self.multi_indices.tolist(),
            "coefficients": self.coefficients.tolist(),
            "loo": self.loo,
            "q2": self.q2,
            "loo_rmse": self.loo_rmse,
            "mean": self.mean,
            "variance": self.variance,
            "S1": self.S1.tolist(),
            "ST": self.ST.tolist(),
            "S1_ci": self.S1_ci.tolist(),
            "ST_ci": self.ST_ci.tolist(),
            "n_evals": self.n_evals,
            "n_failed": self.n_failed,
            "order_loo": {str(k): v for k, v in self.order_loo.items()},
            "conf_level": self.conf_level,
            "n_bootstrap": self.n_bootstrap,
            "method": self.method,
            "loo_warning": self.loo_warning,
            "n_rank_deficient": self.n_rank_deficient,
            "cv_error": self.cv_error,
        }


def _check_fit_args(
    method: str, max_order: int | None, cross_truncation: float | Sequence[float] | None,
    oversampling: float, n_bootstrap: int, conf_level: float, max_candidates: int,
    max_fraction: float,
) -> tuple[int, tuple[float, ...]]:
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    if max_order is None:
        max_order = _MAX_ORDER
    if isinstance(max_order, bool) or not isinstance(max_order, int) or max_order < 1:
        raise ValueError(f"max_order must be an integer >= 1, got {max_order!r}")
    if cross_truncation is None:
        qs = SPARSE_TRUNCATIONS if method == "sparse" else (1.0,)
    elif isinstance(cross_truncation, (int, float)):
        qs = (float(cross_truncation),)
    else:
        qs = tuple(float(q) for q in cross_truncation)
    if not qs or not all(0 < q <= 1 for q in qs):
        raise ValueError(f"cross_truncation must be in (0, 1], got {cross_truncation!r}")
    if method == "ols" and len(qs) != 1:
        raise ValueError("cross_truncation: method='ols' takes a single q-norm")
    if not 0 < conf_level < 1:
        raise ValueError(f"conf_level must be in (0, 1), got {conf_level!r}")
    if not oversampling >= 1:
        raise ValueError(f"oversampling must be >= 1, got {oversampling!r}")
    if isinstance(n_bootstrap, bool) or not isinstance(n_bootstrap, int) or n_bootstrap < 0:
        raise ValueError(f"n_bootstrap must be an integer >= 0, got {n_bootstrap!r}")
    if isinstance(max_candidates, bool) or not isinstance(max_candidates, int) or (
        max_candidates < 2
    ):
        raise ValueError(f"max_candidates must be an integer >= 2, got {max_candidates!r}")
    if not 0 < max_fraction < 1:
        raise ValueError(f"max_fraction must be in (0, 1), got {max_fraction!r}")
    return max_order, qs


def _training_set(
    problem: Problem, inputs: np.ndarray | Evaluation, outputs: np.ndarray | None,
    germ: np.ndarray | None, output: int | None,
) -> tuple[np.ndarray, np.ndarray, int, int]:
    """Germ values and outputs of the successful evaluations, the total and failed counts."""
    if getattr(problem, "dependent", False):
        raise ValueError(
            "fit_pce: the problem has dependent inputs; fit on problem.independent() (the "
            "surrogate is then valid on the dependent law too) and use uq.shapley_effects"
        )
    failed = None
    if isinstance(inputs, Evaluation):
        ev = inputs
        if tuple(ev.names) != problem.names:
            raise ValueError(f"evaluation inputs {ev.names} do not match problem {problem.names}")
        inputs, outputs, failed = ev.inputs, ev.outputs, ev.failed
    if outputs is None:
        raise ValueError("outputs are required when inputs is an array")
    x = np.asarray(inputs, dtype=float)
    y = np.asarray(outputs, dtype=float)
    if y.ndim == 2:
        if output is None or not 0 <= output < y.shape[1]:
            raise ValueError(f"outputs have {y.shape[1]} columns: give output in [0, {y.shape[1]})")
        y = y[:, output]
    if x.ndim != 2 or x.shape != (y.size, problem.dimension):
        raise ValueError(
            f"inputs must have shape (n, {problem.dimension}) matching outputs (n={y.size}), "
            f"got {x.shape}"
        )
    z = problem.to_germ(x) if germ is None else np.asarray(germ, dtype=float)
    ok = np.isfinite(y) & np.all(np.isfinite(z), axis=1)
    if failed is not None:
        ok &= ~np.asarray(failed, dtype=bool)
    n_failed = int((~ok).sum())
    if n_failed:
        logger.warning("fit_pce: dropping %d failed evaluations of %d", n_failed, y.size)
    return z[ok], y[ok], int(y.size), n_failed


def fit_pce(
    problem: Problem,
    inputs: np.ndarray | Evaluation,
    outputs: np.ndarray | None = None,
    *,
    method: str = "sparse",
    germ: np.ndarray | None = None,
    output: int | None = None,
    max_order: int | None = None,
    cross_truncation: float | Sequence[float] | None = None,
    oversampling: float = 1.5,
    max_candidates: int = 2000,
    max_fraction: float = 0.5,
    n_bootstrap: int = 200,
    conf_level: float = 0.95,
    seed: int | np.random.Generator | None = None,
) -> PCEResult:
    """Fit a PCE to precomputed evaluations (analysis only: never calls the model).

    Parameters
    ----------
    problem : Problem
        Independent inputs.
    inputs : ndarray of shape (n, d) or Evaluation
        Physical training inputs (or an Evaluation carrying inputs and outputs).
    outputs : ndarray of shape (n,) or (n, k), optional
        Training outputs (NaN = failed), required when ``inputs`` is an array.
    method : {"sparse", "ols"}
        Orthogonal matching pursuit with corrected LOO over q-norm bases (default), or
        ordinary least squares on full bases (see the module docstring).
    germ : ndarray of shape (n, d), optional
        Germ values of the inputs if known exactly (e.g. ``problem.germ_ppf(design.unit)``);
        default ``problem.to_germ(inputs)``.
    output : int, optional
        Column for a multi-output model.
    max_order : int, optional
        Highest order tried (default 20; the sparse search also stops at ``max_candidates``
        terms, the OLS one at ``n / oversampling`` terms).
    cross_truncation : float or sequence of float, optional
        q-norm(s) in (0, 1]; default (0.5, 0.75, 1) for "sparse", 1 for "ols".
    oversampling : float
        ``"ols"`` only: orders are tried while ``n >= oversampling * P``.
    max_candidates : int
        ``"sparse"`` only: largest candidate basis.
    max_fraction : float
        ``"sparse"`` only: at most ``max_fraction * n`` active terms. Greedy selection on
        all points biases the LOO error of nearly interpolating models (measured on
        Ishigami at n = 50: LOO 1e-8 for a validation error of 1); half the points keeps
        the corrected LOO error honest.
    n_bootstrap : int
        Bayesian-bootstrap refits for the CIs of S1/ST (0 for none: CIs are NaN).
    conf_level : float
    seed : int, Generator or None
        Seed of the bootstrap.
    """
    max_order, qs = _check_fit_args(method, max_order, cross_truncation, oversampling,
                                    n_bootstrap, conf_level, max_candidates, max_fraction)
    z, y, n_total, n_failed = _training_set(problem, inputs, outputs, germ, output)
    n = y.size
    tables = germ_tables(germ_kinds(problem), z, max_order)
    if method == "ols":
        fit = select_ols(tables, y, max_order, qs[0], oversampling)
    else:
        fit = select_sparse(tables, y, max_order, qs, max_candidates, max_fraction,
                            Q_FACTOR) if n >= 3 else None
    if fit is None:
        raise ValueError(
            f"not enough successful evaluations ({n}) for a PCE of order 1 in "
            f"{problem.dimension} inputs"
        )
    s1, st, var = _indices(fit.coef, fit.idx)
    const = np.flatnonzero(fit.idx.sum(axis=1) == 0)
    mean = float(fit.coef[const].sum())
    s1_ci = np.full(problem.dimension, np.nan)
    st_ci = np.full(problem.dimension, np.nan)
    n_bad = 0
    rng = np.random.default_rng(seed)
    cv = cv_error(fit, tables, y, method, max_fraction, rng)
    err = max(cv, fit.loo)
    if n_bootstrap:
        b1, bt, n_bad = bootstrap(fit, tables, y, n_bootstrap, rng)
        if n_bad:
            logger.warning("fit_pce: %d of %d bootstrap refits were rank deficient (dropped)",
                           n_bad, n_bootstrap)
        if len(b1) >= 2:
            s1_ci = halfwidth(b1, s1, err, conf_level)
            st_ci = halfwidth(bt, st, err, conf_level)
    flag = bool(err > LOO_WARN)
    if flag:
        msg = (f"fit_pce: relative error {err:.3g} > {LOO_WARN} (LOO {fit.loo:.3g}, 10-fold "
               f"cross-validation of the selection {cv:.3g}): the PCE may miss more than "
               f"{LOO_WARN:.0%} of the output variance; its indices are unreliable "
               f"(n = {n}, order {fit.order})")
        logger.warning(msg)
        warnings.warn(msg, UserWarning, stacklevel=2)
    logger.info("fit_pce: %s, order %d, q %.2g, %d terms, LOO %.3g", method, fit.order, fit.q,
                fit.idx.shape[0], fit.loo)
    return PCEResult(
        problem=problem, order=fit.order, cross_truncation=fit.q, multi_indices=fit.idx,
        coefficients=fit.coef, loo=float(fit.loo), loo_rmse=fit.rmse, mean=mean, variance=var,
        S1=s1, ST=st, S1_ci=s1_ci, ST_ci=st_ci, n_evals=n_total, n_failed=n_failed,
        order_loo=fit.order_loo, conf_level=float(conf_level), n_bootstrap=n_bootstrap,
        method=method, loo_warning=flag, n_rank_deficient=n_bad, cv_error=cv,
    )


def pce(
    f: Callable[..., Any],
    problem: Problem,
    n_evals: int = 200,
    max_order: int | None = None,
    seed: int | np.random.Generator | None = None,
    *,
    method: str = "sparse",
    design: str = "sobol",
    store: RunStore | None = None,
    executor: Any = None,
    progress: bool = True,
    model_id: str | None = None,
    output: int | None = None,
    cross_truncation: float | Sequence[float] | None = None,
    oversampling: float = 1.5,
    n_bootstrap: int = 200,
    conf_level: float = 0.95,
    chunksize: int = 1,
) -> PCEResult:
    """Sample, evaluate and fit a regression PCE of ``f``.

    Parameters
    ----------
    f : callable
        Model ``f(**params) -> float`` (or 1-D array; choose ``output``).
    problem : Problem
    n_evals : int
        Training-set size.
    max_order : int, optional
        Highest order tried; the basis is chosen by (corrected) LOO error.
    seed : int, Generator or None
        One generator is made from it and used for the design and then the bootstrap.
    method : {"sparse", "ols"}
        See :func:`fit_pce`.
    design : str
        Training design: "sobol" (default), "lhs", "random" or "chaospy:<rule>".
    store, executor, progress, model_id, chunksize
        Passed to :func:`uq.evaluate.evaluate`.
    output, cross_truncation, oversampling, n_bootstrap, conf_level
        Passed to :func:`fit_pce`.
    """
    rng = np.random.default_rng(seed)
    samples = make_design(problem, n_evals, design=design, seed=rng)
    ev = evaluate(f, samples, executor=executor, store=store, progress=progress,
                  model_id=model_id, chunksize=chunksize)
    return fit_pce(problem, ev, method=method, germ=problem.germ_ppf(samples.unit),
                   output=output, max_order=max_order, cross_truncation=cross_truncation,
                   oversampling=oversampling, n_bootstrap=n_bootstrap, conf_level=conf_level,
                   seed=rng)
