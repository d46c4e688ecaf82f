"""Variance-based (Sobol') sensitivity indices with the Saltelli design, run sequentially.

:func:`sobol` samples a Saltelli design (first and total indices only, ``N (d + 2)`` runs),
evaluates it through :func:`uq.evaluate.evaluate` and analyses it with the Saltelli 2010
estimators (those of :func:`SALib.analyze.sobol.analyze`, to which the point estimates are
identical). While any CI half-width is >= ``tol`` it doubles ``N`` by *continuing* the
sequences (same seeds, ``skip = N``): the extended design's first rows are the previous
design, so every earlier run is reused and only the new ``N (d + 2)`` points are computed. It
stops with ``stopped_by="tolerance"`` when all half-widths are below ``tol``, or
``stopped_by="budget"`` when doubling again would exceed ``max_evals``.

Confidence intervals
--------------------
Scrambled Sobol' points are not independent, so a bootstrap that resamples them as if they
were overstates the error of a quasi-random design by one to two orders of magnitude. The
default design is therefore *randomised QMC*: ``R`` independently scrambled Sobol'
sequences (``replicates``, default 16). The indices are estimated from all blocks pooled; the
CI half-width is ``t_{R-1} * sd(S_r) / sqrt(R)`` from the spread of the ``R`` per-replicate
estimates ``S_r`` (Owen 2013, *Monte Carlo theory, methods and examples*, ch. 17 "Randomized
QMC"; L'Ecuyer & Lemieux 2002). The bootstrap (SALib's, ``z * bootstrap sd``) is kept for
plain Monte Carlo designs (``design="random"``), whose points are independent.

:func:`analyze_sobol` is the analysis-only path for precomputed outputs; it never calls the
model.

Failures
--------
A Saltelli design consists of blocks of ``d + 2`` rows (A, AB_1..AB_d, B) per base point, and
the estimators need all rows of a block. With ``on_failure="drop"`` (default) every block
containing a failed (or non-finite) evaluation is dropped whole, and ``n_failed`` and
``n_blocks_dropped`` are reported (and logged); the indices are then those of the model
conditional on the surviving blocks, which is unbiased only if failures are unrelated to the
inputs. ``on_failure="raise"`` raises a ``ValueError`` with the count instead.
"""

from __future__ import annotations

import logging
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import pandas as pd
from SALib.analyze import sobol as salib_analyze
from scipy import stats

from .evaluate import Evaluation, evaluate
from .problem import Problem
from .sampling import SALTELLI_SAMPLERS, saltelli_design, seed_to_int
from .sobol_control import SobolControl, as_control, controlled_estimates
from .store import RunStore

logger = logging.getLogger(__name__)

__all__ = ["SobolResult", "sobol", "analyze_sobol", "default_replicates"]

_ON_FAILURE = ("drop", "raise")
DEFAULT_REPLICATES = 16
"""Default (largest) number of independent scrambles of the sequential driver."""
MIN_PER_REPLICATE = 4
"""Base points per scramble the default keeps when ``n_start`` is small: with 2 points per
scramble the t-intervals of the controlled estimators covered 0.91-0.93 instead of 0.95 on
Ishigami and Sobol' G (``results/bench_uq.json``, 100 seeds), with 4 they cover 0.95."""


def default_replicates(n_start: int) -> int:
    """Scrambles the sequential driver uses for a first stage of ``n_start`` base points.

    The most scrambles (at most 16) that leave each a power of 2 of at least 4 points
    (32 -> 8 x 4, 64 -> 16 x 4, 256 -> 16 x 16); when ``n_start`` allows none, the former
    rule ``min(16, n_start // 2)``, at least 2 (4 -> 2 x 2, 6 -> 3 x 2).
    """
    per = MIN_PER_REPLICATE
    while per <= n_start // 2:
        if n_start % per == 0 and n_start // per <= DEFAULT_REPLICATES:
            return n_start // per
        per *= 2
    return max(2, min(DEFAULT_REPLICATES, n_start // 2))


@dataclass(frozen=True)
class SobolResult:
    """First-order and total Sobol' indices with bootstrap CI half-widths.

    Attributes
    ----------
    names : tuple of str
    S1, ST : ndarray, shape (d,)
        First-order and total indices.
    S1_ci, ST_ci : ndarray, shape (d,)
        Half-widths of the ``conf_level`` CIs: from the replicate spread
        (``ci_method="replicates"``) or the bootstrap (``"bootstrap"``, ``z * bootstrap sd``).
    n_base : int
        Number of Saltelli base points ``N`` used in the analysis (after dropping blocks).
    n_evals : int
        Number of model evaluations in the design (``N_total (d + 2)``, failures included).
    n_failed : int
        Failed evaluations; ``n_blocks_dropped`` blocks containing them were dropped.
    n_blocks_dropped : int
    stopped_by : {"tolerance", "budget"} or None
        Why the sequential run stopped (None for :func:`analyze_sobol`).
    tol : float or None
        The target half-width.
    conf_level : float
    seed : int or None
        Scrambling seed of the design (reuse it to extend the study).
    history : tuple of dict
        Per stage: ``n_base``, ``n_evals``, ``max_halfwidth``.
    ci_method : {"replicates", "bootstrap"}
    replicates : int
        Number of independent randomised-QMC replicates (1 for the bootstrap).
    control : str or None
        The control variate's name (:mod:`uq.sobol_control`), None for the plain estimators.
    S1_ci_plain, ST_ci_plain : ndarray or None
        With a control: the plain estimators' half-widths on the same runs (how much the
        control narrowed the CIs); None without one.
    """

    names: tuple[str, ...]
    S1: np.ndarray
    ST: np.ndarray
    S1_ci: np.ndarray
    ST_ci: np.ndarray
    n_base: int
    n_evals: int
    n_failed: int = 0
    n_blocks_dropped: int = 0
    stopped_by: str | None = None
    tol: float | None = None
    conf_level: float = 0.95
    seed: int | None = None
    history: tuple[dict[str, Any], ...] = field(default_factory=tuple)
    ci_method: str = "bootstrap"
    replicates: int = 1
    control: str | None = None
    S1_ci_plain: np.ndarray | None = None
    ST_ci_plain: np.ndarray | None = None

    @property
    def max_halfwidth(self) -> float:
        """Largest CI half-width over all S1 and ST."""
        return float(np.max(np.concatenate([self.S1_ci, self.ST_ci])))

    @property
    def max_halfwidth_plain(self) -> float | None:
        """With a control: the plain estimators' largest half-width on the same runs."""
        if self.S1_ci_plain is None or self.ST_ci_plain is None:
            return None
        return float(np.max(np.concatenate([self.S1_ci_plain, self.ST_ci_plain])))

    def to_frame(self) -> pd.DataFrame:
        """One row per input: S1, S1_ci, ST, ST_ci."""
        return pd.DataFrame(
            {"S1": self.S1, "S1_ci": self.S1_ci, "ST": self.ST, "ST_ci": self.ST_ci},
            index=pd.Index(list(self.names), name="name"),
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable content."""
        return {
            "names": list(self.names),
            "S1": self.S1.tolist(),
            "ST": self.ST.tolist(),
            "S1_ci": self.S1_ci.tolist(),
            "ST_ci": self.ST_ci.tolist(),
            "n_base": self.n_base,
            "n_evals": self.n_evals,
            "n_failed": self.n_failed,
            "n_blocks_dropped": self.n_blocks_dropped,
            "stopped_by": self.stopped_by,
            "tol": self.tol,
            "conf_level": self.conf_level,
            "seed": self.seed,
            "history": list(self.history),
            "ci_method": self.ci_method,
            "replicates": self.replicates,
            "control": self.control,
            "S1_ci_plain": None if self.S1_ci_plain is None else self.S1_ci_plain.tolist(),
            "ST_ci_plain": None if self.ST_ci_plain is None else self.ST_ci_plain.tolist(),
        }


def _select_output(y: np.ndarray, output: int | None) -> np.ndarray:
    if y.ndim == 1:
        if output not in (None, 0):
            raise ValueError(f"output must be None or 0 for a scalar model, got {output!r}")
        return y
    if y.ndim == 2:
        if output is None:
            raise ValueError(f"outputs have {y.shape[1]} columns: choose one with output=<index>")
        if not 0 <= output < y.shape[1]:
            raise ValueError(f"output must be in [0, {y.shape[1]}), got {output!r}")
        return y[:, output]
    raise ValueError(f"outputs must have shape (n,) or (n, k), got {y.shape}")


def _saltelli(blocks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Saltelli 2010 estimators of (S1, ST) from output blocks ``(N, d + 2)``.

    Outputs are standardised over all blocks first, as SALib does, so the estimates equal
    :func:`SALib.analyze.sobol.analyze` on the same outputs.
    """
    sd = blocks.std()
    if not sd > 0:
        d = blocks.shape[1] - 2
        return np.zeros(d), np.zeros(d)
    y = (blocks - blocks.mean()) / sd
    a, ab, b = y[:, 0:1], y[:, 1:-1], y[:, -1:]
    var = np.var(np.concatenate([a, b]))
    s1 = np.mean(b * (ab - a), axis=0) / var
    st = 0.5 * np.mean((a - ab) ** 2, axis=0) / var
    return s1, st


def _failure_mask(
    y: np.ndarray, failed: np.ndarray | None, rows: int, on_failure: str
) -> tuple[np.ndarray, int]:
    """Mask of the Saltelli blocks containing a failure, and the number of failed rows."""
    bad = ~np.isfinite(y)
    if failed is not None:
        failed = np.asarray(failed, dtype=bool)
        if failed.shape != y.shape:
            raise ValueError(f"failed must have shape {y.shape}, got {failed.shape}")
        bad |= failed
    n_failed = int(bad.sum())
    blocks_bad = bad.reshape(-1, rows).any(axis=1)
    if n_failed:
        n_dropped = int(blocks_bad.sum())
        if on_failure == "raise":
            raise ValueError(
                f"{n_failed} of {y.size} evaluations failed (in {n_dropped} Saltelli blocks); "
                "use on_failure='drop' to drop those blocks"
            )
        logger.warning(
            "analyze_sobol: %d failed evaluations, dropping %d of %d Saltelli blocks",
            n_failed, n_dropped, blocks_bad.size,
        )
    return blocks_bad, n_failed


def _estimate(blocks: np.ndarray, g_blocks: np.ndarray | None,
              control: SobolControl | None) -> tuple[np.ndarray, np.ndarray]:
    """(S1, ST): plain Saltelli 2010 / Jansen, or corrected by the control variate."""
    if control is None:
        return _saltelli(blocks)
    return controlled_estimates(blocks, g_blocks, control)


def _replicate_ci(
    blocks: np.ndarray, labels: np.ndarray, replicates: int, conf_level: float,
    g_blocks: np.ndarray | None = None, control: SobolControl | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """t-interval half-widths of (S1, ST) from the spread of the per-replicate estimates.

    A replicate left with fewer than 2 complete blocks (failures) is skipped and logged; with
    fewer than 2 usable replicates the half-widths are infinite (no error estimate).
    """
    est = []
    for r in range(replicates):
        mine = labels == r
        if mine.sum() < 2:
            logger.warning("analyze_sobol: replicate %d has %d complete blocks; skipped", r,
                           int(mine.sum()))
            continue
        g = None if g_blocks is None else g_blocks[mine]
        est.append(np.concatenate(_estimate(blocks[mine], g, control)))
    d = blocks.shape[1] - 2
    if len(est) < 2:
        return np.full(d, np.inf), np.full(d, np.inf)
    est = np.asarray(est)
    t = stats.t.ppf(0.5 + conf_level / 2, df=len(est) - 1)
    hw = t * est.std(axis=0, ddof=1) / np.sqrt(len(est))
    return hw[:d], hw[d:]


def _check_analysis_args(
    num_resamples: int, conf_level: float, on_failure: str, replicates: int | None
) -> None:
    if on_failure not in _ON_FAILURE:
        raise ValueError(f"on_failure must be one of {_ON_FAILURE}, got {on_failure!r}")
    if not 0 < conf_level < 1:
        raise ValueError(f"conf_level must be in (0, 1), got {conf_level!r}")
    if isinstance(num_resamples, bool) or not isinstance(num_resamples, int) or num_resamples < 2:
        raise ValueError(f"num_resamples must be an integer >= 2, got {num_resamples!r}")
    if replicates is not None and (
        isinstance(replicates, bool) or not isinstance(replicates, int) or replicates < 2
    ):
        raise ValueError(f"replicates must be None or an integer >= 2, got {replicates!r}")


def analyze_sobol(
    problem: Problem,
    outputs: Evaluation | np.ndarray,
    *,
    failed: np.ndarray | None = None,
    output: int | None = None,
    replicates: int | None = None,
    num_resamples: int = 200,
    conf_level: float = 0.95,
    seed: int | np.random.Generator | None = None,
    on_failure: str = "drop",
    control: Any = None,
    inputs: np.ndarray | None = None,
) -> SobolResult:
    """Sobol' indices from precomputed outputs of a Saltelli design (no model calls).

    Parameters
    ----------
    problem : Problem
    outputs : Evaluation or ndarray, shape (N (d + 2),) or (N (d + 2), k)
        Outputs in the row order of :func:`uq.sampling.saltelli_design`; NaN = failure.
    failed : ndarray of bool, optional
        Failure mask (default: from the Evaluation, or the NaN rows).
    output : int, optional
        Column to analyse for a multi-output model.
    replicates : int, optional
        For a randomised-QMC design (``saltelli_design(..., replicates=R)``): ``R``; block
        ``b`` belongs to replicate ``b % R`` and the CIs come from the replicate spread
        (t-interval). None (default): bootstrap CIs, which are valid for plain Monte Carlo
        designs (``sampler="random"``) and far too wide for a single scrambled sequence.
    num_resamples : int
        Bootstrap resamples for the CIs (bootstrap only).
    conf_level : float
        CI level in (0, 1).
    seed : int, Generator or None
        Seed of the bootstrap.
    on_failure : {"drop", "raise"}
        See the module docstring.
    control : SobolControl or PCEResult, optional
        A surrogate with exactly known indices used as a control variate
        (:mod:`uq.sobol_control`): evaluated on the design's inputs, it narrows the CIs by
        as much as it resembles the model, and leaves the estimators' expectation unchanged.
    inputs : ndarray, shape (N (d + 2), d), optional
        The design's inputs, needed with ``control`` when ``outputs`` is an array (an
        Evaluation carries them).
    """
    _check_analysis_args(num_resamples, conf_level, on_failure, replicates)
    _check_independent(problem)
    ctrl = as_control(control, problem.names)
    if isinstance(outputs, Evaluation):
        if ctrl is not None and inputs is None and tuple(outputs.names) != problem.names:
            raise ValueError(f"the evaluation's inputs {tuple(outputs.names)} are not the "
                             f"problem's {problem.names}: the control would see other columns")
        failed = outputs.failed if failed is None else failed
        inputs = outputs.inputs if inputs is None else inputs
        outputs = outputs.outputs
    y = _select_output(np.asarray(outputs, dtype=float), output)
    rows = problem.dimension + 2
    if y.size == 0 or y.size % rows:
        raise ValueError(
            f"outputs must have N * (d + 2) = N * {rows} rows (a Saltelli design without "
            f"second order), got {y.size}"
        )
    blocks_bad, n_failed = _failure_mask(y, failed, rows, on_failure)
    blocks = y.reshape(-1, rows)[~blocks_bad]
    n_base = blocks.shape[0]
    if n_base < 2:
        raise ValueError(f"only {n_base} complete Saltelli blocks left; need at least 2")
    g_blocks = None if ctrl is None else _control_blocks(ctrl, inputs, y.size, rows,
                                                         problem.dimension)[~blocks_bad]
    s1, st = _estimate(blocks, g_blocks, ctrl)
    labels = None
    if replicates is not None:
        labels = (np.arange(blocks_bad.size) % replicates)[~blocks_bad]
        s1_ci, st_ci = _replicate_ci(blocks, labels, replicates, conf_level, g_blocks, ctrl)
    elif ctrl is None:
        s1_ci, st_ci = _bootstrap_ci(problem, blocks, num_resamples, conf_level, seed)
    else:
        s1_ci, st_ci = _bootstrap_ci_controlled(blocks, g_blocks, ctrl, num_resamples,
                                                conf_level, seed)
    plain = (None, None)
    if ctrl is not None:
        plain = (_replicate_ci(blocks, labels, replicates, conf_level) if labels is not None
                 else _bootstrap_ci(problem, blocks, num_resamples, conf_level, seed))
    return SobolResult(
        names=problem.names,
        S1=s1,
        ST=st,
        S1_ci=s1_ci,
        ST_ci=st_ci,
        n_base=n_base,
        n_evals=int(y.size),
        n_failed=n_failed,
        n_blocks_dropped=int(blocks_bad.sum()),
        conf_level=float(conf_level),
        ci_method="bootstrap" if replicates is None else "replicates",
        replicates=1 if replicates is None else int(replicates),
        control=None if ctrl is None else ctrl.name,
        S1_ci_plain=plain[0],
        ST_ci_plain=plain[1],
    )


def _control_blocks(ctrl: SobolControl, inputs, n: int, rows: int, d: int) -> np.ndarray:
    """The control's outputs on the design, as blocks ``(N, d + 2)``."""
    if inputs is None:
        raise ValueError("control needs the design's inputs: pass an Evaluation or inputs=")
    x = np.asarray(inputs, dtype=float)
    if x.shape != (n, d):
        raise ValueError(f"inputs must have shape ({n}, {d}), got {x.shape}")
    g = np.asarray(ctrl.predict(x), dtype=float).reshape(-1)
    if g.shape != (n,) or not np.all(np.isfinite(g)):
        raise ValueError(f"control.predict must return {n} finite values, got shape {g.shape}")
    return g.reshape(-1, rows)


def _bootstrap_ci_controlled(blocks, g_blocks, ctrl, num_resamples, conf_level, seed):
    """``z * bootstrap sd`` half-widths of the controlled estimators (blocks resampled)."""
    rng = np.random.default_rng(seed)
    n = blocks.shape[0]
    est = []
    for _ in range(num_resamples):
        i = rng.integers(0, n, n)
        est.append(np.concatenate(controlled_estimates(blocks[i], g_blocks[i], ctrl)))
    hw = stats.norm.ppf(0.5 + conf_level / 2) * np.std(est, axis=0, ddof=1)
    d = blocks.shape[1] - 2
    return hw[:d], hw[d:]


def _bootstrap_ci(
    problem: Problem,
    blocks: np.ndarray,
    num_resamples: int,
    conf_level: float,
    seed: int | np.random.Generator | None,
) -> tuple[np.ndarray, np.ndarray]:
    """SALib's bootstrap half-widths (``z * sd`` over resampled blocks)."""
    # SALib treats seed=0 as "no seed" (global generator), so always pass an int >= 1.
    boot_seed = int(np.random.default_rng(seed).integers(1, 2**62))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        si = salib_analyze.analyze(
            problem.to_salib(),
            blocks.ravel(),
            calc_second_order=False,
            num_resamples=num_resamples,
            conf_level=conf_level,
            seed=boot_seed,
        )
    return np.asarray(si["S1_conf"], dtype=float), np.asarray(si["ST_conf"], dtype=float)


def _check_independent(problem: Problem) -> None:
    if getattr(problem, "dependent", False):
        raise ValueError(
            "Sobol' indices need independent inputs, but the problem has a dependence "
            "structure: use uq.shapley_effects (or grouped indices) for dependent inputs, or "
            "problem.independent() to ignore the dependence"
        )


def _resolve_replicates(design: str, replicates: int | None, n_start: int) -> int | None:
    """Replicates of the sequential driver (None = bootstrap on a Monte Carlo design)."""
    if design not in SALTELLI_SAMPLERS:
        raise ValueError(f"design must be one of {SALTELLI_SAMPLERS}, got {design!r}")
    if design == "random":
        if replicates is not None:
            raise ValueError("replicates applies to design='sobol' only (random uses bootstrap)")
        return None
    if replicates is None:
        return default_replicates(n_start)
    if isinstance(replicates, bool) or not isinstance(replicates, int) or replicates < 2:
        raise ValueError(f"replicates must be an integer >= 2, got {replicates!r}")
    return replicates


def sobol(
    f: Callable[..., Any],
    problem: Problem,
    n_start: int = 256,
    tol: float = 0.05,
    max_evals: int = 50_000,
    seed: int | np.random.Generator | None = None,
    store: RunStore | None = None,
    executor: Any = None,
    *,
    design: str = "sobol",
    replicates: int | None = None,
    progress: bool = True,
    model_id: str | None = None,
    output: int | None = None,
    num_resamples: int = 200,
    conf_level: float = 0.95,
    on_failure: str = "drop",
    chunksize: int = 1,
    control: Any = None,
) -> SobolResult:
    """Sequential Saltelli/Sobol' analysis of ``f`` until every CI half-width < ``tol``.

    Parameters
    ----------
    f : callable
        Model ``f(**params) -> float`` (or 1-D array, then choose ``output``).
    problem : Problem
    n_start : int
        Initial number of base points ``N`` (``replicates`` x a power of 2); each stage
        doubles it.
    tol : float
        Target CI half-width for every S1 and ST (> 0).
    max_evals : int
        Budget of model evaluations (the design has ``N (d + 2)`` rows); must allow the
        first stage.
    seed : int, Generator or None
        Seed of the design scrambling and of the bootstrap (recorded in the result).
    store, executor
        Passed to :func:`uq.evaluate.evaluate`; with a store, a rerun or a larger
        ``max_evals`` reuses every stored run.
    design : {"sobol", "random"}
        Randomised QMC (``replicates`` independently scrambled Sobol' sequences, CIs from
        the replicate spread) or plain Monte Carlo (bootstrap CIs).
    replicates : int, optional
        Number of scrambles ``R >= 2`` (design "sobol"); default :func:`default_replicates`
        (at most 16, of at least 4 points each when ``n_start`` allows). 16 rather than
        fewer: the t-interval then has 15 degrees of freedom, so a stage whose half-width
        happens to be small (and stops the run) is rarer; at least 4 base points per
        scramble, because with 2 the intervals under-cover.
    progress, model_id, chunksize
        Passed to :func:`uq.evaluate.evaluate`.
    output, num_resamples, conf_level, on_failure, control
        Passed to :func:`analyze_sobol`. With ``control`` (e.g. a PCE of ``f`` fitted on
        other runs) the stopping rule applies to the controlled CIs; each stage's history
        also records the plain estimators' largest half-width on the same runs.
    """
    rows = problem.dimension + 2
    control = as_control(control, problem.names)
    if isinstance(n_start, bool) or not isinstance(n_start, int) or n_start < 2:
        raise ValueError(f"n_start must be an integer >= 2, got {n_start!r}")
    if not (isinstance(tol, (int, float)) and tol > 0):
        raise ValueError(f"tol must be > 0, got {tol!r}")
    reps = _resolve_replicates(design, replicates, n_start)
    per = n_start // (reps or 1)
    if n_start % (reps or 1) or per & (per - 1) or (reps and per < 2):
        raise ValueError(
            f"n_start must be replicates x a power of 2 (>= 2 per replicate; replicates="
            f"{reps or 1}), got {n_start}"
        )
    if n_start * rows > max_evals:
        raise ValueError(
            f"max_evals={max_evals} is below the first stage's n_start * (d + 2) = "
            f"{n_start * rows} evaluations"
        )
    _check_analysis_args(num_resamples, conf_level, on_failure, reps)
    _check_independent(problem)
    seed_int = seed_to_int(seed)
    boot_seed = int(np.random.default_rng([seed_int, 1]).integers(1, 2**62))

    def run(n: int, skip: int) -> Evaluation:
        plan = saltelli_design(problem, n, seed_int, skip, replicates=reps or 1, sampler=design)
        return evaluate(f, plan, executor=executor, store=store, progress=progress,
                        model_id=model_id, chunksize=chunksize)

    n_base = n_start
    ev = run(n_base, 0)
    history: list[dict[str, Any]] = []
    while True:
        res = analyze_sobol(problem, ev, output=output, replicates=reps,
                            num_resamples=num_resamples, conf_level=conf_level, seed=boot_seed,
                            on_failure=on_failure, control=control)
        hw = res.max_halfwidth
        stage = {"n_base": n_base, "n_evals": ev.n, "max_halfwidth": hw}
        if control is not None:
            stage["max_halfwidth_plain"] = res.max_halfwidth_plain
        history.append(stage)
        logger.info("sobol: N=%d, %d evaluations, max CI half-width %.4g%s", n_base, ev.n, hw,
                    "" if control is None else
                    f" (plain {stage['max_halfwidth_plain']:.4g}, control {control.name})")
        if hw < tol:
            stopped_by = "tolerance"
            break
        if 2 * n_base * rows > max_evals:
            stopped_by = "budget"
            break
        ev = ev.concat(run(n_base, n_base))
        n_base *= 2
    return replace(res, stopped_by=stopped_by, tol=float(tol), seed=seed_int,
                   history=tuple(history))
