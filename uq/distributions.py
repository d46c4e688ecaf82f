"""Univariate marginal distributions of the uncertain inputs, and their dependence.

Marginals map unit samples to physical values (``ppf``) and back (``cdf``), and declare the
*germ* in which polynomial chaos expansions are built (standard normal or uniform on [-1, 1]).
Built-in families: :class:`Normal`, :class:`TruncNormal`, :class:`Uniform`, :class:`LogNormal`
(by the mean and sd of the variable), :class:`KDE`, and :class:`ScipyMarginal`, which wraps
*any* frozen ``scipy.stats`` distribution (``Input("k", scipy.stats.gamma(2.0, scale=0.5))``).

Dependence between inputs is a :class:`GaussianCopula` (with normal marginals: a multivariate
normal); :meth:`GaussianCopula.fit` estimates it from a small data set such as the measured
thicknesses of a few printed samples.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import chaospy
import numpy as np
from scipy import stats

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
    "as_distribution",
    "DISTRIBUTIONS",
]

# Unit samples are clipped into the open interval (0, 1) so that ppf never returns +-inf.
_U_LOW = np.finfo(float).tiny
_U_HIGH = np.nextafter(1.0, 0.0)


def clip_unit(u: np.ndarray) -> np.ndarray:
    """``u`` clipped into the open interval (0, 1), so that a ppf never returns +-inf."""
    return np.clip(np.asarray(u, dtype=float), _U_LOW, _U_HIGH)


def _check_finite(field_name: str, value: float, owner: str) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{owner}: {field_name} must be a real number, got {value!r}") from None
    if not math.isfinite(value):
        raise ValueError(f"{owner}: {field_name} must be finite, got {value!r}")
    return value


@dataclass(frozen=True)
class Distribution:
    """Base class of the univariate marginals.

    Every distribution maps unit samples ``u`` in (0, 1) to physical values (:meth:`ppf`),
    and declares a *germ* (``"normal"`` or ``"uniform"``): the standard variable in which
    polynomial chaos expansions are built (see :mod:`uq.pce`). ``from_germ`` and ``to_germ``
    map between germ and physical values; they are exact affine maps for normal and uniform
    inputs, so polynomial models stay polynomial in the germ.
    """

    germ = "uniform"

    @property
    def kind(self) -> str:
        """Short name of the distribution family (as accepted by :class:`Input`)."""
        return type(self).__name__.lower()

    def _scipy(self) -> Any:  # pragma: no cover - overridden
        raise NotImplementedError

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """Quantile function: unit samples ``u`` (any shape) to physical values."""
        return self._scipy().ppf(clip_unit(u))

    def cdf(self, x: np.ndarray) -> np.ndarray:
        """Cumulative distribution function of physical values ``x``."""
        return self._scipy().cdf(np.asarray(x, dtype=float))

    def moments(self) -> tuple[float, float]:
        """Mean and standard deviation of the variable itself."""
        d = self._scipy()
        return float(d.mean()), float(d.std())

    def germ_ppf(self, u: np.ndarray) -> np.ndarray:
        """Unit samples to germ values (standard normal or uniform on [-1, 1])."""
        u = clip_unit(u)
        if self.germ == "normal":
            return stats.norm.ppf(u)
        return 2.0 * u - 1.0

    def from_germ(self, z: np.ndarray) -> np.ndarray:
        """Germ values to physical values (generic: ``ppf(germ_cdf(z))``)."""
        z = np.asarray(z, dtype=float)
        u = stats.norm.cdf(z) if self.germ == "normal" else (z + 1.0) / 2.0
        return self.ppf(u)

    def to_germ(self, x: np.ndarray) -> np.ndarray:
        """Physical values to germ values (generic: ``germ_ppf(cdf(x))``)."""
        return self.germ_ppf(self.cdf(x))

    def to_chaospy(self) -> chaospy.Distribution:  # pragma: no cover - overridden
        """The equivalent chaospy distribution."""
        raise NotImplementedError

    def params(self) -> dict[str, Any]:
        """Parameters as a JSON-serialisable dict."""
        out = {}
        for k, v in self.__dict__.items():
            out[k] = list(v) if isinstance(v, tuple) else v
        return out

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable description ``{"dist": kind, **params}``."""
        return {"dist": self.kind, **self.params()}


@dataclass(frozen=True)
class Normal(Distribution):
    """Normal distribution with ``mean`` and standard deviation ``sd`` (> 0)."""

    mean: float
    sd: float
    germ = "normal"

    def __post_init__(self) -> None:
        object.__setattr__(self, "mean", _check_finite("mean", self.mean, "normal"))
        object.__setattr__(self, "sd", _check_finite("sd", self.sd, "normal"))
        if self.sd <= 0:
            raise ValueError(f"normal: sd must be > 0, got {self.sd!r}")

    def _scipy(self) -> Any:
        return stats.norm(self.mean, self.sd)

    def from_germ(self, z: np.ndarray) -> np.ndarray:
        return self.mean + self.sd * np.asarray(z, dtype=float)

    def to_germ(self, x: np.ndarray) -> np.ndarray:
        return (np.asarray(x, dtype=float) - self.mean) / self.sd

    def to_chaospy(self) -> chaospy.Distribution:
        return chaospy.Normal(self.mean, self.sd)

    def params(self) -> dict[str, Any]:
        return {"mean": self.mean, "sd": self.sd}


@dataclass(frozen=True)
class TruncNormal(Distribution):
    """Normal distribution N(``mean``, ``sd``) truncated to [``low``, ``high``].

    ``mean`` and ``sd`` are the parameters of the *parent* normal before truncation (so
    ``truncnormal(22, 11, low=0)`` is "22 +/- 11 kPa, bounded positive"); the truncated
    variable's own mean and sd are given by :meth:`moments`. The bounds must contain the
    mean. Germ: standard normal, mapped through ``ppf(Phi(z))``.
    """

    mean: float
    sd: float
    low: float = -math.inf
    high: float = math.inf
    germ = "normal"

    def __post_init__(self) -> None:
        owner = "truncnormal"
        object.__setattr__(self, "mean", _check_finite("mean", self.mean, owner))
        object.__setattr__(self, "sd", _check_finite("sd", self.sd, owner))
        if self.sd <= 0:
            raise ValueError(f"{owner}: sd must be > 0, got {self.sd!r}")
        low, high = float(self.low), float(self.high)
        if math.isnan(low) or math.isnan(high):
            raise ValueError(f"{owner}: low and high must not be NaN")
        if not low < high:
            raise ValueError(f"{owner}: low must be < high, got low={low!r}, high={high!r}")
        if not low <= self.mean <= high:
            raise ValueError(
                f"{owner}: bounds [low, high] = [{low!r}, {high!r}] must contain the mean "
                f"{self.mean!r}"
            )
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)

    def _scipy(self) -> Any:
        a = (self.low - self.mean) / self.sd
        b = (self.high - self.mean) / self.sd
        return stats.truncnorm(a, b, loc=self.mean, scale=self.sd)

    def to_chaospy(self) -> chaospy.Distribution:
        return chaospy.TruncNormal(self.low, self.high, self.mean, self.sd)

    def params(self) -> dict[str, Any]:
        return {"mean": self.mean, "sd": self.sd, "low": self.low, "high": self.high}


@dataclass(frozen=True)
class Uniform(Distribution):
    """Uniform distribution on [``low``, ``high``]. Germ: uniform on [-1, 1] (affine)."""

    low: float
    high: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "low", _check_finite("low", self.low, "uniform"))
        object.__setattr__(self, "high", _check_finite("high", self.high, "uniform"))
        if not self.low < self.high:
            raise ValueError(
                f"uniform: low must be < high, got low={self.low!r}, high={self.high!r}"
            )

    def _scipy(self) -> Any:
        return stats.uniform(self.low, self.high - self.low)

    def ppf(self, u: np.ndarray) -> np.ndarray:
        return self.low + (self.high - self.low) * clip_unit(u)

    def from_germ(self, z: np.ndarray) -> np.ndarray:
        z = np.asarray(z, dtype=float)
        return 0.5 * (self.low + self.high) + 0.5 * (self.high - self.low) * z

    def to_germ(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        return (2.0 * x - (self.low + self.high)) / (self.high - self.low)

    def to_chaospy(self) -> chaospy.Distribution:
        return chaospy.Uniform(self.low, self.high)


@dataclass(frozen=True)
class LogNormal(Distribution):
    """Log-normal variable given by the ``mean`` (> 0) and ``sd`` (> 0) *of the variable itself*.

    The log-space parameters are ``sigma**2 = log(1 + sd**2 / mean**2)`` and
    ``mu = log(mean) - sigma**2 / 2`` (:attr:`mu`, :attr:`sigma`). Germ: standard normal,
    ``x = exp(mu + sigma z)``.
    """

    mean: float
    sd: float
    germ = "normal"

    def __post_init__(self) -> None:
        object.__setattr__(self, "mean", _check_finite("mean", self.mean, "lognormal"))
        object.__setattr__(self, "sd", _check_finite("sd", self.sd, "lognormal"))
        if self.mean <= 0:
            raise ValueError(f"lognormal: mean must be > 0, got {self.mean!r}")
        if self.sd <= 0:
            raise ValueError(f"lognormal: sd must be > 0, got {self.sd!r}")

    @property
    def sigma(self) -> float:
        """Standard deviation of ``log(x)``."""
        return math.sqrt(math.log1p((self.sd / self.mean) ** 2))

    @property
    def mu(self) -> float:
        """Mean of ``log(x)``."""
        return math.log(self.mean) - 0.5 * self.sigma**2

    def _scipy(self) -> Any:
        return stats.lognorm(self.sigma, scale=math.exp(self.mu))

    def from_germ(self, z: np.ndarray) -> np.ndarray:
        return np.exp(self.mu + self.sigma * np.asarray(z, dtype=float))

    def to_germ(self, x: np.ndarray) -> np.ndarray:
        return (np.log(np.asarray(x, dtype=float)) - self.mu) / self.sigma

    def to_chaospy(self) -> chaospy.Distribution:
        return chaospy.LogNormal(self.mu, self.sigma)

    def params(self) -> dict[str, Any]:
        return {"mean": self.mean, "sd": self.sd}


@dataclass(frozen=True)
class KDE(Distribution):
    """Gaussian kernel density estimate of measured ``values`` with bandwidth ``bandwidth``.

    The CDF is the average of normal CDFs centred on the values; the quantile function is
    obtained by monotone interpolation of the CDF on a 4097-point grid (relative error of
    the quantiles ~1e-6 of the spread). Germ: standard normal, through ``ppf(Phi(z))``.
    """

    values: tuple[float, ...]
    bandwidth: float
    germ = "normal"

    def __post_init__(self) -> None:
        vals = tuple(float(v) for v in self.values)
        if len(vals) < 2 or not all(math.isfinite(v) for v in vals):
            raise ValueError("kde: values must hold at least 2 finite numbers")
        object.__setattr__(self, "values", vals)
        bw = _check_finite("bandwidth", self.bandwidth, "kde")
        if bw <= 0:
            raise ValueError(f"kde: bandwidth must be > 0, got {bw!r}")
        object.__setattr__(self, "bandwidth", bw)

    def _grid(self) -> tuple[np.ndarray, np.ndarray]:
        v = np.asarray(self.values)
        x = np.linspace(v.min() - 9 * self.bandwidth, v.max() + 9 * self.bandwidth, 4097)
        return x, self.cdf(x)

    def cdf(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        v = np.asarray(self.values)
        return stats.norm.cdf((x[..., None] - v) / self.bandwidth).mean(axis=-1)

    def ppf(self, u: np.ndarray) -> np.ndarray:
        x, c = self._grid()
        return np.interp(clip_unit(u), c, x)

    def moments(self) -> tuple[float, float]:
        return float(np.mean(self.values)), math.sqrt(np.var(self.values) + self.bandwidth**2)

    def to_chaospy(self) -> chaospy.Distribution:
        return chaospy.GaussianKDE(np.asarray(self.values), h_mat=self.bandwidth**2)


# ---------------------------------------------------------------------------------------
# factory functions (the public, lower-case spelling)


def normal(mean: float, sd: float) -> Normal:
    """Normal distribution with ``mean`` and standard deviation ``sd`` (> 0)."""
    return Normal(mean, sd)


def truncnormal(
    mean: float, sd: float, low: float = -math.inf, high: float = math.inf
) -> TruncNormal:
    """Normal N(``mean``, ``sd``) truncated to [``low``, ``high``]; see :class:`TruncNormal`."""
    return TruncNormal(mean, sd, low, high)


def uniform(low: float, high: float) -> Uniform:
    """Uniform distribution on [``low``, ``high``] with ``low < high``."""
    return Uniform(low, high)


def lognormal(mean: float, sd: float) -> LogNormal:
    """Log-normal with the given ``mean`` and ``sd`` of the variable itself (not of its log)."""
    return LogNormal(mean, sd)


def fitted(
    values: Sequence[float],
    method: str = "normal",
    low: float | None = None,
    high: float | None = None,
) -> Distribution:
    """A distribution fitted to a small list of measured ``values``.

    Parameters
    ----------
    values : sequence of float
        Measurements, at least 2 (e.g. five printed hinge thicknesses, in mm).
    method : {"normal", "kde"}
        ``"normal"`` (default) fits a normal with the sample mean and the sample standard
        deviation (``ddof=1``). With a handful of values this is the sensible choice: a
        KDE of five points mostly reproduces their arbitrary arrangement, while the normal
        is the maximum-entropy law for the observed mean and variance. ``"kde"`` gives a
        Gaussian KDE with Scott's bandwidth ``sd * n**(-1/5)``, for larger data sets.
        The sampling uncertainty of the fitted parameters themselves is *not* propagated.
    low, high : float, optional
        Physical bounds (e.g. ``low=0`` for a thickness); with ``method="normal"`` they give
        a :class:`TruncNormal` with the fitted parent mean and sd.

    Returns
    -------
    Distribution
    """
    vals = np.asarray(values, dtype=float).ravel()
    if vals.size < 2 or not np.all(np.isfinite(vals)):
        raise ValueError(f"fitted: values must hold at least 2 finite numbers, got {values!r}")
    sd = float(np.std(vals, ddof=1))
    if sd <= 0:
        raise ValueError("fitted: values must not all be equal (sd would be 0)")
    mean = float(np.mean(vals))
    if method == "normal":
        if low is None and high is None:
            return Normal(mean, sd)
        return TruncNormal(
            mean,
            sd,
            -math.inf if low is None else low,
            math.inf if high is None else high,
        )
    if method == "kde":
        if low is not None or high is not None:
            raise ValueError("fitted: low/high are only supported with method='normal'")
        return KDE(tuple(vals), sd * vals.size ** (-1.0 / 5.0))
    raise ValueError(f"fitted: method must be one of 'normal', 'kde', got {method!r}")


DISTRIBUTIONS = {
    "normal": normal,
    "truncnormal": truncnormal,
    "uniform": uniform,
    "lognormal": lognormal,
    "fitted": fitted,
}
"""Names accepted by ``Input(name, dist, **params)``, mapped to their factory functions."""




# ---------------------------------------------------------------------------------------
# any scipy.stats marginal


@dataclass(frozen=True)
class ScipyMarginal(Distribution):
    """Any frozen ``scipy.stats`` univariate distribution as a marginal.

    Parameters
    ----------
    frozen : scipy.stats frozen distribution
        E.g. ``scipy.stats.gamma(2.0, scale=0.5)`` or ``scipy.stats.beta(2, 5, loc=0.3)``.
    germ : {"auto", "normal", "uniform"}
        PCE germ; "auto" takes "uniform" for a bounded support and "normal" otherwise. The
        germ map is ``ppf(G(z))`` (smooth and monotone), see :mod:`uq.pce`.
    """

    frozen: Any
    germ: str = "auto"

    def __post_init__(self) -> None:
        fz = self.frozen
        for attr in ("ppf", "cdf", "mean", "std", "support"):
            if not callable(getattr(fz, attr, None)):
                raise ValueError(
                    f"scipy: frozen must be a frozen scipy.stats distribution (has no {attr!r})"
                )
        if getattr(fz.dist, "_ctor_param", None) is None and not hasattr(fz, "args"):
            raise ValueError("scipy: frozen must be a frozen scipy.stats distribution")
        lo, hi = (float(v) for v in fz.support())
        germ = self.germ
        if germ == "auto":
            germ = "uniform" if math.isfinite(lo) and math.isfinite(hi) else "normal"
        if germ not in ("normal", "uniform"):
            raise ValueError(f"scipy: germ must be 'auto', 'normal' or 'uniform', got {germ!r}")
        sd = float(fz.std())
        if not (math.isfinite(float(fz.mean())) and math.isfinite(sd) and sd > 0):
            raise ValueError("scipy: the distribution must have a finite mean and sd > 0")
        object.__setattr__(self, "germ", germ)

    @property
    def kind(self) -> str:
        return "scipy"

    def _scipy(self) -> Any:
        return self.frozen

    def to_chaospy(self) -> chaospy.Distribution:
        raise ValueError(
            f"scipy: no chaospy equivalent of scipy.stats.{self.frozen.dist.name}; the uq "
            "estimators do not need one"
        )

    def params(self) -> dict[str, Any]:
        return {
            "name": self.frozen.dist.name,
            "args": [float(a) for a in self.frozen.args],
            "kwds": {k: float(v) for k, v in self.frozen.kwds.items()},
            "germ": self.germ,
        }


def as_distribution(dist: Any) -> Distribution | None:
    """``dist`` itself if a Distribution, wrapped if a frozen scipy.stats one, else None."""
    if isinstance(dist, Distribution):
        return dist
    if hasattr(dist, "dist") and callable(getattr(dist, "ppf", None)) and hasattr(dist, "args"):
        return ScipyMarginal(dist)
    return None


# ---------------------------------------------------------------------------------------
# dependence


@dataclass(frozen=True)
class GaussianCopula:
    """Gaussian copula of some inputs: their normal scores ``Phi^-1(F_i(x_i))`` are jointly
    normal with correlation matrix ``corr``. Inputs not named are independent of all others.

    With normal marginals this is exactly a multivariate normal with that correlation.

    Parameters
    ----------
    names : sequence of str
        The dependent inputs (at least 2), in the order of the rows of ``corr``.
    corr : array_like, shape (k, k)
        Symmetric positive-definite correlation matrix with unit diagonal.
    """

    names: tuple[str, ...]
    corr: np.ndarray = field(repr=False)

    def __post_init__(self) -> None:
        names = tuple(self.names)
        if len(names) < 2 or len(set(names)) != len(names):
            raise ValueError(f"copula: names must be >= 2 distinct input names, got {names!r}")
        corr = np.array(self.corr, dtype=float)
        k = len(names)
        if corr.shape != (k, k) or not np.all(np.isfinite(corr)):
            raise ValueError(f"copula: corr must be a finite ({k}, {k}) matrix, got {corr.shape}")
        if not np.allclose(corr, corr.T, atol=1e-12) or not np.allclose(np.diag(corr), 1.0):
            raise ValueError("copula: corr must be symmetric with a unit diagonal")
        if np.any(np.abs(corr[~np.eye(k, dtype=bool)]) >= 1):
            raise ValueError("copula: off-diagonal correlations must lie in (-1, 1)")
        try:
            np.linalg.cholesky(corr)
        except np.linalg.LinAlgError:
            raise ValueError("copula: corr must be positive definite") from None
        corr.setflags(write=False)
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "corr", corr)

    @classmethod
    def fit(cls, data: Mapping[str, Sequence[float]]) -> GaussianCopula:
        """Correlation of a small data set, one sequence of measurements per input name.

        The Pearson correlation of the values themselves (``ddof`` cancels), which is the
        maximum-likelihood estimate for a multivariate normal, i.e. for the normal marginals
        that :func:`fitted` gives the same data. With five samples the estimate is rough
        (a correlation of 0.97 from n = 5 has a 95 % interval of about 0.6-1.0); the
        uncertainty of the correlation itself is not propagated.
        """
        names = tuple(data)
        cols = [np.asarray(data[n], dtype=float).ravel() for n in names]
        if len({c.size for c in cols}) != 1 or cols[0].size < 3:
            raise ValueError("copula.fit: every input needs the same number (>= 3) of values")
        if not all(np.all(np.isfinite(c)) and np.std(c) > 0 for c in cols):
            raise ValueError("copula.fit: values must be finite and not all equal")
        return cls(names, np.corrcoef(np.vstack(cols)))

    def matrix(self, all_names: Sequence[str]) -> np.ndarray:
        """Correlation ``(d, d)`` of the normal scores of ``all_names`` (identity elsewhere)."""
        all_names = list(all_names)
        missing = [n for n in self.names if n not in all_names]
        if missing:
            raise ValueError(f"copula: names {missing} are not inputs of the problem")
        full = np.eye(len(all_names))
        pos = [all_names.index(n) for n in self.names]
        full[np.ix_(pos, pos)] = self.corr
        return full

    def restricted(self, keep: Sequence[str]) -> GaussianCopula | None:
        """The copula of the inputs in ``keep`` (a Gaussian copula marginalises to a
        sub-matrix); None when fewer than two remain."""
        pos = [i for i, n in enumerate(self.names) if n in set(keep)]
        if len(pos) < 2:
            return None
        return GaussianCopula(tuple(self.names[i] for i in pos), self.corr[np.ix_(pos, pos)])

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable description."""
        return {"copula": "gaussian", "names": list(self.names), "corr": self.corr.tolist()}
