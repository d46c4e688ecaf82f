"""Experimental designs: unit-hypercube samples mapped to physical values by a Problem.

Every design function draws ``unit`` samples in [0, 1)^d and maps them through
:meth:`uq.problem.Problem.ppf`; the :class:`Design` keeps both. Randomness comes only from
the explicit ``seed`` argument (an int, a ``numpy.random.Generator`` or None), which is turned
into a generator once with ``np.random.default_rng(seed)``.

Designs
-------
``random_design``    pseudo-random Monte Carlo
``sobol_design``     scrambled Sobol' QMC (``scipy.stats.qmc.Sobol``)
``lhs_design``       Latin hypercube (``scipy.stats.qmc.LatinHypercube``)
``saltelli_design``  Saltelli cross-sampled design for first/total Sobol' indices (SALib)
``chaospy_design``   any chaospy sampling rule ("sobol", "halton", "hammersley", "latin_hypercube",
                     "random", "additive_recursion", ...), e.g. for PCE training sets
"""

from __future__ import annotations

import logging
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import chaospy
import numpy as np
import pandas as pd
from SALib.sample import sobol as salib_sobol
from scipy.stats import qmc

from .problem import Problem

logger = logging.getLogger(__name__)

__all__ = [
    "Design",
    "random_design",
    "sobol_design",
    "lhs_design",
    "saltelli_design",
    "chaospy_design",
    "DESIGNS",
    "make_design",
    "seed_to_int",
    "replicate_seeds",
    "SALTELLI_SAMPLERS",
]


def seed_to_int(seed: int | np.random.Generator | None) -> int:
    """A reproducible non-negative int seed: ``seed`` itself if an int, else one draw from it.

    Used where a library needs the *same* integer seed in several calls (e.g. extending a
    scrambled Sobol' sequence). ``None`` draws fresh OS entropy (not reproducible).
    """
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
        if seed < 0:
            raise ValueError(f"seed must be >= 0, got {seed}")
        return int(seed)
    return int(np.random.default_rng(seed).integers(1, 2**62))


@dataclass(frozen=True)
class Design:
    """A set of sample points.

    Attributes
    ----------
    unit : ndarray, shape (n, d)
        Points in the unit hypercube.
    values : ndarray, shape (n, d)
        Physical values, ``problem.ppf(unit)``.
    names : tuple of str
        Input names, one per column.
    fixed : dict
        Fixed parameters added to every model call by :meth:`as_dicts`.
    method : str
        Name of the design rule.
    meta : dict
        Rule-specific, JSON-serialisable details (seed, skip, ...).
    """

    unit: np.ndarray
    values: np.ndarray
    names: tuple[str, ...]
    fixed: dict[str, Any] = field(default_factory=dict)
    method: str = ""
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        unit = np.asarray(self.unit, dtype=float)
        values = np.asarray(self.values, dtype=float)
        if unit.ndim != 2 or values.shape != unit.shape or unit.shape[1] != len(self.names):
            raise ValueError(
                f"Design: unit {unit.shape} and values {values.shape} must have shape "
                f"(n, {len(self.names)})"
            )
        unit.setflags(write=False)
        values.setflags(write=False)
        object.__setattr__(self, "unit", unit)
        object.__setattr__(self, "values", values)
        object.__setattr__(self, "names", tuple(self.names))

    def __len__(self) -> int:
        return self.values.shape[0]

    @property
    def n(self) -> int:
        """Number of points."""
        return len(self)

    @property
    def dimension(self) -> int:
        """Number of inputs ``d``."""
        return len(self.names)

    def as_dicts(self) -> list[dict[str, Any]]:
        """Model keyword arguments, one dict per point, fixed parameters included."""
        rows = self.values.tolist()
        return [{**self.fixed, **dict(zip(self.names, r, strict=True))} for r in rows]

    def concat(self, other: Design) -> Design:
        """This design followed by ``other`` (same names and fixed parameters)."""
        if other.names != self.names or other.fixed != self.fixed:
            raise ValueError("Design.concat: names and fixed parameters must match")
        return Design(
            np.vstack([self.unit, other.unit]),
            np.vstack([self.values, other.values]),
            self.names,
            dict(self.fixed),
            self.method,
            {**self.meta, "parts": [self.meta, other.meta]},
        )

    def subset(self, rows: slice | Sequence[int] | np.ndarray) -> Design:
        """The points selected by ``rows``."""
        return Design(
            self.unit[rows], self.values[rows], self.names, dict(self.fixed), self.method,
            dict(self.meta),
        )

    def to_frame(self) -> pd.DataFrame:
        """Physical values, one column per input."""
        return pd.DataFrame(self.values, columns=list(self.names))

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable content (values as nested lists)."""
        return {
            "method": self.method,
            "names": list(self.names),
            "fixed": dict(self.fixed),
            "meta": self.meta,
            "unit": self.unit.tolist(),
            "values": self.values.tolist(),
        }


def _check_n(n: int, what: str = "n") -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"{what} must be an integer >= 1, got {n!r}")
    return int(n)


def _make(problem: Problem, unit: np.ndarray, method: str, **meta: Any) -> Design:
    return Design(unit, problem.ppf(unit), problem.names, dict(problem.fixed), method, meta)


def random_design(
    problem: Problem, n: int, seed: int | np.random.Generator | None = None
) -> Design:
    """``n`` independent pseudo-random points (plain Monte Carlo)."""
    n = _check_n(n)
    rng = np.random.default_rng(seed)
    return _make(problem, rng.random((n, problem.dimension)), "random")


def sobol_design(
    problem: Problem,
    n: int,
    seed: int | np.random.Generator | None = None,
    scramble: bool = True,
) -> Design:
    """``n`` points of a (by default scrambled) Sobol' sequence.

    ``n`` should be a power of 2 for the balance properties of the sequence; other ``n``
    work but are logged.
    """
    n = _check_n(n)
    rng = np.random.default_rng(seed)
    sampler = qmc.Sobol(d=problem.dimension, scramble=scramble, rng=rng)
    if n & (n - 1):
        logger.info("sobol_design: n=%d is not a power of 2; balance is not guaranteed", n)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        unit = sampler.random(n)
    return _make(problem, unit, "sobol", scramble=scramble)


def lhs_design(problem: Problem, n: int, seed: int | np.random.Generator | None = None) -> Design:
    """``n`` points of a random Latin hypercube (one point per stratum and dimension)."""
    n = _check_n(n)
    rng = np.random.default_rng(seed)
    unit = qmc.LatinHypercube(d=problem.dimension, rng=rng).random(n)
    return _make(problem, unit, "lhs")


SALTELLI_SAMPLERS = ("sobol", "random")
"""Base samplers of :func:`saltelli_design`."""


def replicate_seeds(seed: int, replicates: int) -> tuple[int, ...]:
    """Independent scrambling seeds of the ``replicates`` randomised-QMC replicates.

    One replicate keeps ``seed`` itself (the single-scramble design); more replicates draw
    their seeds from ``np.random.default_rng([seed, r])``, so replicate ``r`` is the same
    whatever the number of replicates after it.
    """
    if replicates == 1:
        return (int(seed),)
    return tuple(
        int(np.random.default_rng([seed, r]).integers(1, 2**31 - 1)) for r in range(replicates)
    )


def _saltelli_blocks(base: np.ndarray) -> np.ndarray:
    """Blocks (A, AB_1 .. AB_d, B) from base points ``(N, 2 d)``, shape ``(N, d + 2, d)``."""
    n, two_d = base.shape
    d = two_d // 2
    a, b = base[:, :d], base[:, d:]
    blocks = np.repeat(a[:, None, :], d + 2, axis=1)
    idx = np.arange(d)
    blocks[:, 1 + idx, idx] = b[:, idx]
    blocks[:, d + 1, :] = b
    return blocks


def _check_saltelli_args(n_base: int, seed: int, skip: int, replicates: int, sampler: str) -> int:
    n_base = _check_n(n_base, "n_base")
    if isinstance(replicates, bool) or not isinstance(replicates, (int, np.integer)) or (
        replicates < 1
    ):
        raise ValueError(f"replicates must be an integer >= 1, got {replicates!r}")
    if sampler not in SALTELLI_SAMPLERS:
        raise ValueError(f"sampler must be one of {SALTELLI_SAMPLERS}, got {sampler!r}")
    m, rem = divmod(n_base, int(replicates))
    if rem or m & (m - 1):
        raise ValueError(
            f"n_base must be replicates x a power of 2 (replicates={replicates}), got {n_base}"
        )
    if skip < 0 or skip % replicates or (skip and (skip // replicates) & (skip // replicates - 1)):
        raise ValueError(f"skip must be 0 or replicates x a power of 2, got {skip}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(
            f"seed must be an int >= 0 (the same seed continues the sequence), got {seed!r}"
        )
    return n_base


def saltelli_design(
    problem: Problem,
    n_base: int,
    seed: int,
    skip: int = 0,
    *,
    replicates: int = 1,
    sampler: str = "sobol",
) -> Design:
    """Saltelli design for first- and total-order indices (no second order).

    Parameters
    ----------
    problem : Problem
    n_base : int
        Number of base points ``N``; the design has ``N * (d + 2)`` rows, in blocks of
        ``d + 2`` rows per base point (A, AB_1 .. AB_d, B), the row layout of SALib.
        ``replicates`` x a power of 2.
    seed : int
        Seed of the scrambling (or of the pseudo-random points). The *same* seed must be
        used for the continuation.
    skip : int
        Number of base points already used: ``saltelli_design(p, N, s, skip=N)`` gives the
        next ``N`` base points, so ``concat(design(N), design(N, skip=N))`` equals
        ``design(2N)`` row for row (also with replicates).
    replicates : int
        Number ``R`` of independently scrambled Sobol' sequences (randomised QMC). Block
        ``b`` belongs to replicate ``b % R`` (replicates interleaved, so that the
        continuation property above holds); each replicate holds ``N / R`` base points.
        ``R = 1`` is SALib's design (one scrambled sequence, seeded with ``seed``).
    sampler : {"sobol", "random"}
        Base points from scrambled Sobol' sequences (SALib's sampler) or pseudo-random
        (plain Monte Carlo, ``default_rng(seed)``; the first ``skip + N`` draws).
    """
    n_base = _check_saltelli_args(n_base, seed, skip, replicates, sampler)
    seed, r = int(seed), int(replicates)
    d = problem.dimension
    m, skip_r = n_base // r, int(skip) // r
    if sampler == "random":
        base = np.random.default_rng(seed).random((skip + n_base, 2 * d))[skip:]
        unit = _saltelli_blocks(base).reshape(-1, d)
    else:
        parts = []
        for s in replicate_seeds(seed, r):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)
                u = salib_sobol.sample(
                    problem.to_salib(), m, calc_second_order=False, skip_values=skip_r, seed=s
                )
            parts.append(u.reshape(m, d + 2, d))
        # interleave: base point i of replicate k is block i * R + k
        unit = np.stack(parts, axis=1).reshape(-1, d)
    return _make(
        problem, unit, "saltelli", n_base=n_base, skip=int(skip), seed=seed, replicates=r,
        sampler=sampler,
    )


def chaospy_design(
    problem: Problem,
    n: int,
    rule: str = "sobol",
    seed: int | np.random.Generator | None = None,
) -> Design:
    """``n`` points of a chaospy sampling ``rule`` on the unit hypercube, mapped by ``ppf``.

    Deterministic rules ("sobol", "halton", "hammersley", "additive_recursion", "korobov")
    come from chaospy and ignore the seed. For "random" and "latin_hypercube" chaospy would
    reseed the global numpy generator, so these are drawn from ``default_rng(seed)``
    instead (same point distribution).
    """
    n = _check_n(n)
    d = problem.dimension
    if rule in _RANDOM_RULES:
        # chaospy seeds the *global* numpy generator (numpy.random.seed) for these rules;
        # draw the same kind of points from our own generator instead.
        rng = np.random.default_rng(seed)
        if rule == "random":
            unit = rng.random((n, d))
        else:
            unit = qmc.LatinHypercube(d=d, rng=rng).random(n)
        return _make(problem, unit, f"chaospy:{rule}", rule=rule)
    unit_dist = chaospy.J(*[chaospy.Uniform(0.0, 1.0) for _ in range(d)])
    try:
        unit = unit_dist.sample(n, rule=rule, include_axis_dim=True)
    except (KeyError, ValueError, AssertionError, TypeError) as exc:
        raise ValueError(f"chaospy_design: unknown or invalid rule {rule!r} ({exc})") from None
    unit = np.asarray(unit, dtype=float).T.reshape(n, d)
    return _make(problem, unit, f"chaospy:{rule}", rule=rule)


_RANDOM_RULES = ("random", "latin_hypercube")


DESIGNS = {
    "random": random_design,
    "sobol": sobol_design,
    "lhs": lhs_design,
}
"""Space-filling designs selectable by name in the estimators."""


def make_design(
    problem: Problem, n: int, design: str = "sobol", seed: int | np.random.Generator | None = None
) -> Design:
    """Dispatch to a design by name: one of :data:`DESIGNS` or ``"chaospy:<rule>"``."""
    if design.startswith("chaospy:"):
        return chaospy_design(problem, n, rule=design.split(":", 1)[1], seed=seed)
    if design not in DESIGNS:
        raise ValueError(
            f"design must be one of {sorted(DESIGNS)} or 'chaospy:<rule>', got {design!r}"
        )
    return DESIGNS[design](problem, n, seed=seed)
