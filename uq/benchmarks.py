"""Reference problems with analytic sensitivity indices, for verifying the estimators.

Each benchmark is a module-level (hence picklable) model function taking keyword inputs, a
:class:`~uq.problem.Problem` factory and the exact first-order (``S1``) and total (``ST``)
Sobol' indices.

Ishigami function
    ``f = sin(x1) + a sin(x2)**2 + b x3**4 sin(x1)``, ``x_i ~ U(-pi, pi)``
    (Ishigami & Homma 1990, "An importance quantification technique in uncertainty analysis
    for computer models", Proc. ISUMA '90, 398-403). With
    ``V1 = (1 + b pi**4 / 5)**2 / 2``, ``V2 = a**2 / 8``, ``V13 = 8 b**2 pi**8 / 225`` and
    ``V = V1 + V2 + V13``: ``S1 = (V1, V2, 0) / V``, ``ST = (V1 + V13, V2, V13) / V``
    (derivation in Saltelli et al. 2008, *Global Sensitivity Analysis: The Primer*, Wiley,
    sec. 4.9; also Sobol' & Levitan 1999). For a=7, b=0.1: S1 = [0.3139, 0.4424, 0],
    ST = [0.5576, 0.4424, 0.2437].

Sobol' G function
    ``g = prod_i (|4 x_i - 2| + a_i) / (1 + a_i)``, ``x_i ~ U(0, 1)``
    (Saltelli & Sobol' 1995, "About the use of rank transformation in sensitivity analysis of
    model output", Reliab. Eng. Syst. Saf. 50, 225-239). Each factor has mean 1 and partial
    variance ``V_i = 1 / (3 (1 + a_i)**2)``; ``V = prod(1 + V_i) - 1``,
    ``S1_i = V_i / V``, ``ST_i = V_i prod_{j != i}(1 + V_j) / V``.

Also a polynomial model (exactly representable by a low-order polynomial chaos) and a
linear model with known mean and variance, for the Monte Carlo and PCE checks.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .problem import Input, Problem, normal, uniform

__all__ = [
    "Benchmark",
    "ishigami",
    "ishigami_problem",
    "ishigami_indices",
    "ISHIGAMI",
    "sobol_g",
    "sobol_g_problem",
    "sobol_g_indices",
    "SOBOL_G_A",
    "sobol_g_benchmark",
    "polynomial",
    "polynomial_problem",
    "linear",
    "linear_problem",
    "LINEAR_MEAN",
    "LINEAR_SD",
    "ishigami_array",
    "sobol_g_array",
    "borehole_problem",
    "borehole_array",
    "BOREHOLE_BOUNDS",
]


@dataclass(frozen=True)
class Benchmark:
    """A model with its problem and exact Sobol' indices (and mean/variance of the output)."""

    name: str
    problem: Problem
    S1: np.ndarray
    ST: np.ndarray
    mean: float
    variance: float


# --- Ishigami ------------------------------------------------------------------------


def ishigami(x1: float, x2: float, x3: float, a: float = 7.0, b: float = 0.1) -> float:
    """Ishigami function ``sin(x1) + a sin(x2)**2 + b x3**4 sin(x1)``."""
    return math.sin(x1) + a * math.sin(x2) ** 2 + b * x3**4 * math.sin(x1)


def ishigami_problem(a: float = 7.0, b: float = 0.1) -> Problem:
    """Three inputs uniform on [-pi, pi]; ``a`` and ``b`` as fixed parameters."""
    return Problem(
        inputs=[Input(f"x{i}", uniform(-math.pi, math.pi)) for i in (1, 2, 3)],
        fixed={"a": a, "b": b},
    )


def ishigami_indices(a: float = 7.0, b: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """Exact ``(S1, ST)`` of the Ishigami function (see the module docstring)."""
    pi = math.pi
    v1 = 0.5 * (1.0 + b * pi**4 / 5.0) ** 2
    v2 = a**2 / 8.0
    v13 = 8.0 * b**2 * pi**8 / 225.0
    v = v1 + v2 + v13
    return np.array([v1, v2, 0.0]) / v, np.array([v1 + v13, v2, v13]) / v


def _ishigami_benchmark(a: float = 7.0, b: float = 0.1) -> Benchmark:
    s1, st = ishigami_indices(a, b)
    pi = math.pi
    var = a**2 / 8 + b * pi**4 / 5 + b**2 * pi**8 / 18 + 0.5
    return Benchmark("ishigami", ishigami_problem(a, b), s1, st, a / 2.0, var)


ISHIGAMI = _ishigami_benchmark()
"""The Ishigami benchmark with a=7, b=0.1."""


# --- Sobol' G ------------------------------------------------------------------------

SOBOL_G_A = (0.0, 1.0, 4.5, 9.0, 99.0, 99.0)
"""Default coefficients: two important, two moderate and two negligible inputs."""


def sobol_g(a: Sequence[float] = SOBOL_G_A, **x: float) -> float:
    """Sobol' G function of inputs ``x1..xd`` with coefficients ``a`` (len d)."""
    xs = [x[f"x{i + 1}"] for i in range(len(a))]
    out = 1.0
    for xi, ai in zip(xs, a, strict=True):
        out *= (abs(4.0 * xi - 2.0) + ai) / (1.0 + ai)
    return out


def _check_a(a: Sequence[float]) -> np.ndarray:
    arr = np.asarray(a, dtype=float).ravel()
    if arr.size < 1 or not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ValueError(f"a must be a non-empty sequence of finite numbers >= 0, got {a!r}")
    return arr


def sobol_g_problem(a: Sequence[float] = SOBOL_G_A) -> Problem:
    """``len(a)`` inputs uniform on [0, 1]; ``a`` fixed (as a list)."""
    a = _check_a(a).tolist()
    return Problem(
        inputs=[Input(f"x{i + 1}", uniform(0.0, 1.0)) for i in range(len(a))],
        fixed={"a": [float(ai) for ai in a]},
    )


def sobol_g_indices(a: Sequence[float] = SOBOL_G_A) -> tuple[np.ndarray, np.ndarray]:
    """Exact ``(S1, ST)`` of the Sobol' G function."""
    vi = 1.0 / (3.0 * (1.0 + _check_a(a)) ** 2)
    v = np.prod(1.0 + vi) - 1.0
    st = np.array([vi[i] * np.prod(np.delete(1.0 + vi, i)) for i in range(vi.size)]) / v
    return vi / v, st


def sobol_g_benchmark(a: Sequence[float] = SOBOL_G_A) -> Benchmark:
    """The Sobol' G benchmark for coefficients ``a`` (mean 1)."""
    s1, st = sobol_g_indices(a)
    vi = 1.0 / (3.0 * (1.0 + _check_a(a)) ** 2)
    return Benchmark("sobol_g", sobol_g_problem(a), s1, st, 1.0, float(np.prod(1 + vi) - 1))


# --- polynomial and linear models ------------------------------------------------------


def polynomial(x1: float, x2: float, x3: float) -> float:
    """A degree-3 polynomial with an interaction: ``1 + 2 x1 - x2**2 + 0.5 x1 x3**2``."""
    return 1.0 + 2.0 * x1 - x2**2 + 0.5 * x1 * x3**2


def polynomial_problem() -> Problem:
    """Inputs of :func:`polynomial`: a uniform, a normal and a uniform input."""
    return Problem(
        inputs=[
            Input("x1", uniform(-1.0, 2.0)),
            Input("x2", normal(0.5, 0.3)),
            Input("x3", uniform(0.0, 1.0)),
        ]
    )


LINEAR_MEAN = 3.5
LINEAR_SD = math.sqrt(4.0 * 1.0 + 9.0 / 12.0)


def linear(x1: float, x2: float) -> float:
    """``1 + 2 x1 + 3 x2``; with :func:`linear_problem` mean 3.5 and sd ``sqrt(4 + 9/12)``."""
    return 1.0 + 2.0 * x1 + 3.0 * x2


def linear_problem() -> Problem:
    """``x1 ~ N(0.5, 1)``, ``x2 ~ U(0, 1)``."""
    return Problem(inputs=[Input("x1", normal(0.5, 1.0)), Input("x2", uniform(0.0, 1.0))])


# --- vectorised forms (for benchmarks and tests that evaluate whole designs at once) -----


def ishigami_array(x: np.ndarray, a: float = 7.0, b: float = 0.1) -> np.ndarray:
    """Ishigami function on an array ``x`` of shape (n, 3); returns shape (n,)."""
    x = np.asarray(x, dtype=float)
    return np.sin(x[:, 0]) + a * np.sin(x[:, 1]) ** 2 + b * x[:, 2] ** 4 * np.sin(x[:, 0])


def sobol_g_array(x: np.ndarray, a: Sequence[float] = SOBOL_G_A) -> np.ndarray:
    """Sobol' G function on an array ``x`` of shape (n, len(a)); returns shape (n,)."""
    a = _check_a(a)
    x = np.asarray(x, dtype=float)
    if x.ndim != 2 or x.shape[1] != a.size:
        raise ValueError(f"x must have shape (n, {a.size}), got {x.shape}")
    return np.prod((np.abs(4.0 * x - 2.0) + a) / (1.0 + a), axis=1)


# --- test functions without closed-form indices (reference indices computed numerically) --

BOREHOLE_BOUNDS = (
    ("rw", 0.05, 0.15), ("r", 100.0, 50_000.0), ("Tu", 63_070.0, 115_600.0),
    ("Hu", 990.0, 1110.0), ("Tl", 63.1, 116.0), ("Hl", 700.0, 820.0), ("L", 1120.0, 1680.0),
    ("Kw", 9855.0, 12_045.0),
)
"""Borehole inputs with the uniform ranges of Morris, Mitchell & Ylvisaker (1993),
"Bayesian design and analysis of computer experiments", Technometrics 35, 243-255."""


def borehole_problem() -> Problem:
    """Eight uniform inputs of the borehole water-flow function (:data:`BOREHOLE_BOUNDS`)."""
    return Problem(inputs=[Input(n, uniform(lo, hi)) for n, lo, hi in BOREHOLE_BOUNDS])


def borehole_array(x: np.ndarray) -> np.ndarray:
    """Borehole flow rate (m^3/yr, Harper & Gupta 1983) on an array (n, 8); shape (n,)."""
    rw, r, tu, hu, tl, hl, length, kw = np.asarray(x, dtype=float).T
    lr = np.log(r / rw)
    return 2 * np.pi * tu * (hu - hl) / (lr * (1 + 2 * length * tu / (lr * rw**2 * kw) + tu / tl))
