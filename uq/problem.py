"""Declarative uncertainty problems: named inputs with distributions, plus fixed parameters.

A :class:`Problem` is the single description of "what is uncertain" that every design,
estimator and surrogate in :mod:`uq` works from. Samples are always drawn on the unit
hypercube first and mapped to physical values through :meth:`Problem.ppf`, so that one
quasi-random or Saltelli design works for any mixture of marginal distributions.

The marginals live in :mod:`uq.distributions` (re-exported here). Inputs are independent
unless the problem has a :class:`~uq.distributions.GaussianCopula` (``copula=``): then
:meth:`Problem.ppf` maps independent unit samples to the dependent law (normal scores
correlated by the Cholesky factor), so every design samples it. Sobol' indices and PCE
assume independence and refuse such a problem; :func:`uq.shapley.shapley_effects` and
:func:`uq.shapley.grouped_sobol` give indices that mean something under dependence, and
:meth:`Problem.independent` drops the dependence.

Examples
--------
>>> from foldq.uq.problem import Input, Problem
>>> p = Problem(
...     inputs=[
...         Input("E_gel", "truncnormal", mean=22.0, sd=11.0, low=0.0),
...         Input("h", "uniform", low=0.4, high=0.6),
...     ],
...     fixed={"n_steps": 20},
... )
>>> p.names, p.dimension
(('E_gel', 'h'), 2)
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import chaospy
import numpy as np
import pandas as pd
from scipy import stats

from .distributions import (
    DISTRIBUTIONS,
    KDE,
    Distribution,
    GaussianCopula,
    LogNormal,
    Normal,
    ScipyMarginal,
    TruncNormal,
    Uniform,
    as_distribution,
    clip_unit,
    fitted,
    lognormal,
    normal,
    truncnormal,
    uniform,
)

logger = logging.getLogger(__name__)

__all__ = [
    "Distribution",
    "Normal",
    "TruncNormal",
    "Uniform",
    "LogNormal",
    "KDE",
    "ScipyMarginal",
    "GaussianCopula",
    "normal",
    "truncnormal",
    "uniform",
    "lognormal",
    "fitted",
    "Input",
    "Problem",
    "DISTRIBUTIONS",
]



@dataclass(frozen=True, init=False)
class Input:
    """One uncertain input: a ``name`` (a Python identifier, passed to the model as keyword),
    a marginal distribution and optional ``units``.

    Parameters
    ----------
    name : str
        Keyword under which the model receives the value.
    dist : str, Distribution or frozen scipy.stats distribution
        A distribution object, any frozen ``scipy.stats`` distribution (wrapped in
        :class:`ScipyMarginal`), or one of the names in :data:`DISTRIBUTIONS` together with
        its parameters as keywords, e.g. ``Input("E_gel", "truncnormal", mean=22, sd=11,
        low=0)``.
    units : str, optional
        Free text, for reports only.
    **params
        Parameters of the named distribution.
    """

    name: str
    dist: Distribution
    units: str = ""

    def __init__(self, name: str, dist: str | Distribution, units: str = "", **params: Any):
        if not isinstance(name, str) or not name.isidentifier():
            raise ValueError(f"Input name must be a Python identifier, got {name!r}")
        if isinstance(dist, str):
            if dist not in DISTRIBUTIONS:
                raise ValueError(
                    f"Input {name!r}: dist must be one of {sorted(DISTRIBUTIONS)}, got {dist!r}"
                )
            try:
                dist = DISTRIBUTIONS[dist](**params)
            except TypeError as exc:
                raise ValueError(f"Input {name!r}: bad parameters for {dist!r}: {exc}") from None
            except ValueError as exc:
                raise ValueError(f"Input {name!r}: {exc}") from None
        elif as_distribution(dist) is None:
            raise ValueError(
                f"Input {name!r}: dist must be a distribution name, a Distribution or a frozen "
                f"scipy.stats distribution, got {type(dist).__name__}"
            )
        elif params:
            raise ValueError(f"Input {name!r}: params {sorted(params)} given with a Distribution")
        object.__setattr__(self, "name", name)
        object.__setattr__(self, "dist", as_distribution(dist) if not isinstance(dist, str)
                           else dist)
        object.__setattr__(self, "units", str(units))

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable description."""
        return {"name": self.name, "units": self.units, **self.dist.to_dict()}


@dataclass(frozen=True)
class Problem:
    """Uncertain inputs (independent, or dependent through a copula) plus fixed parameters.

    Parameters
    ----------
    inputs : sequence of Input
        The uncertain inputs, in the column order of all designs.
    fixed : mapping, optional
        Parameters passed unchanged to every model call (must not overlap the inputs).
    copula : GaussianCopula, optional
        Dependence between some of the inputs (None: all independent).
    """

    inputs: tuple[Input, ...]
    fixed: dict[str, Any] = field(default_factory=dict)
    copula: GaussianCopula | None = None

    def __post_init__(self) -> None:
        inputs = tuple(self.inputs)
        if not inputs:
            raise ValueError("Problem: inputs must hold at least one Input")
        for inp in inputs:
            if not isinstance(inp, Input):
                raise ValueError(
                    f"Problem: inputs must be Input objects, got {type(inp).__name__}"
                )
        names = [i.name for i in inputs]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"Problem: inputs has duplicate names {dup}")
        if not isinstance(self.fixed, Mapping):
            raise ValueError("Problem: fixed must be a mapping of name -> value")
        fixed = dict(self.fixed)
        for k in fixed:
            if not isinstance(k, str) or not k.isidentifier():
                raise ValueError(f"Problem: fixed names must be identifiers, got {k!r}")
        overlap = sorted(set(fixed) & set(names))
        if overlap:
            raise ValueError(f"Problem: fixed overlaps inputs {overlap}")
        if self.copula is not None:
            if not isinstance(self.copula, GaussianCopula):
                raise ValueError("Problem: copula must be a GaussianCopula or None")
            self.copula.matrix(names)  # raises if it names unknown inputs
        object.__setattr__(self, "inputs", inputs)
        object.__setattr__(self, "fixed", fixed)

    @property
    def dependent(self) -> bool:
        """True when the inputs have a dependence structure (a copula)."""
        return self.copula is not None

    def independent(self) -> Problem:
        """The same marginals without the dependence."""
        return replace(self, copula=None)

    def with_copula(self, copula: GaussianCopula | None) -> Problem:
        """The same marginals with the dependence ``copula`` (None: independent)."""
        return replace(self, copula=copula)

    def correlation(self) -> np.ndarray:
        """Correlation matrix ``(d, d)`` of the normal scores (identity when independent)."""
        if self.copula is None:
            return np.eye(self.dimension)
        return self.copula.matrix(self.names)

    def _correlate(self, u: np.ndarray, inverse: bool = False) -> np.ndarray:
        """Independent unit samples to copula-dependent ones (or back with ``inverse``)."""
        if self.copula is None:
            return u
        pos = [self.names.index(n) for n in self.copula.names]
        chol = np.linalg.cholesky(self.copula.corr)
        z = stats.norm.ppf(clip_unit(u[:, pos]))
        z = np.linalg.solve(chol, z.T).T if inverse else z @ chol.T
        out = u.copy()
        out[:, pos] = stats.norm.cdf(z)
        return out

    @property
    def names(self) -> tuple[str, ...]:
        """Input names, in column order."""
        return tuple(i.name for i in self.inputs)

    @property
    def dimension(self) -> int:
        """Number of uncertain inputs ``d``."""
        return len(self.inputs)

    def index(self, name: str) -> int:
        """Column of the input ``name``."""
        try:
            return self.names.index(name)
        except ValueError:
            raise ValueError(f"Problem: unknown input name {name!r}, have {self.names}") from None

    def _check_cols(self, a: np.ndarray, what: str) -> np.ndarray:
        a = np.asarray(a, dtype=float)
        if a.ndim == 1 and self.dimension == 1:
            a = a[:, None]
        if a.ndim != 2 or a.shape[1] != self.dimension:
            raise ValueError(f"{what} must have shape (n, {self.dimension}), got {a.shape}")
        return a

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """Map unit-hypercube samples ``u`` of shape (n, d) to physical samples (n, d)."""
        u = self._check_cols(u, "u")
        if u.size and (np.nanmin(u) < 0 or np.nanmax(u) > 1):
            raise ValueError("u must lie in the unit hypercube [0, 1]^d")
        u = self._correlate(u)
        out = np.empty_like(u)
        for j, inp in enumerate(self.inputs):
            out[:, j] = inp.dist.ppf(u[:, j])
        return out

    def marginal_ppf(self, u: np.ndarray) -> np.ndarray:
        """Map unit samples (n, d) column by column through the marginals (no dependence)."""
        u = self._check_cols(u, "u")
        return np.column_stack([inp.dist.ppf(u[:, j]) for j, inp in enumerate(self.inputs)])

    def cdf(self, x: np.ndarray) -> np.ndarray:
        """Map physical samples (n, d) to the independent unit hypercube (inverse of
        :meth:`ppf`, the dependence removed)."""
        x = self._check_cols(x, "x")
        out = np.empty_like(x)
        for j, inp in enumerate(self.inputs):
            out[:, j] = inp.dist.cdf(x[:, j])
        return self._correlate(out, inverse=True)

    def germ_ppf(self, u: np.ndarray) -> np.ndarray:
        """Unit samples (n, d) to germ samples (n, d); see :class:`Distribution`."""
        u = self._check_cols(u, "u")
        return np.column_stack([inp.dist.germ_ppf(u[:, j]) for j, inp in enumerate(self.inputs)])

    def to_germ(self, x: np.ndarray) -> np.ndarray:
        """Physical samples (n, d) to germ samples (n, d)."""
        x = self._check_cols(x, "x")
        return np.column_stack([inp.dist.to_germ(x[:, j]) for j, inp in enumerate(self.inputs)])

    def from_germ(self, z: np.ndarray) -> np.ndarray:
        """Germ samples (n, d) to physical samples (n, d)."""
        z = self._check_cols(z, "z")
        return np.column_stack(
            [inp.dist.from_germ(z[:, j]) for j, inp in enumerate(self.inputs)]
        )

    def to_chaospy(self) -> chaospy.Distribution:
        """Joint chaospy distribution (independent marginals, ``chaospy.J``)."""
        if self.copula is not None:
            raise ValueError("to_chaospy: a problem with a copula has no chaospy.J equivalent")
        return chaospy.J(*(inp.dist.to_chaospy() for inp in self.inputs))

    def to_salib(self) -> dict[str, Any]:
        """SALib problem dict on the *unit hypercube*.

        SALib designs assume uniform bounds, so the returned problem has bounds [0, 1] for
        every input; map its samples to physical values with :meth:`ppf` (which is what
        :func:`uq.sampling.saltelli_design` does). This makes non-uniform inputs work.
        """
        return {
            "num_vars": self.dimension,
            "names": list(self.names),
            "bounds": [[0.0, 1.0]] * self.dimension,
        }

    def with_fixed(self, **fixed: Any) -> Problem:
        """A copy with more fixed parameters; an input given here is removed from the inputs."""
        inputs = tuple(i for i in self.inputs if i.name not in fixed)
        copula = None
        if self.copula is not None:
            copula = self.copula.restricted([i.name for i in inputs])
            if copula is not None and copula.names != self.copula.names:
                gone = sorted(set(fixed) & set(self.copula.names))
                logger.info("with_fixed: the remaining inputs keep their marginal copula (not "
                            "conditioned on the fixed %s)", gone)
        return Problem(inputs=inputs, fixed={**self.fixed, **fixed}, copula=copula)

    def to_frame(self) -> pd.DataFrame:
        """One row per input: name, units, distribution, parameters, mean and sd."""
        rows = []
        for inp in self.inputs:
            rows.append(
                {
                    "name": inp.name,
                    "units": inp.units,
                    "dist": inp.dist.kind,
                    "params": inp.dist.params(),
                    "mean": inp.dist.moments()[0],
                    "sd": inp.dist.moments()[1],
                }
            )
        return pd.DataFrame(rows).set_index("name")

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable description."""
        out = {"inputs": [i.to_dict() for i in self.inputs], "fixed": dict(self.fixed)}
        if self.copula is not None:
            out["copula"] = self.copula.to_dict()
        return out
