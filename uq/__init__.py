"""foldq.uq: a generic uncertainty-quantification engine.

It knows nothing about hinges: every estimator takes a model as any callable
``f(**params) -> float`` (or a 1-D array of outputs), and the work is split into

* **problem** (:class:`Problem`, :class:`Input`, :mod:`uq.distributions`, copulas),
* **sample** (designs in :mod:`uq.sampling`),
* **evaluate** (:func:`evaluate`: executors and the run store, the only place a model is called),
* **analyse** (:func:`summarize`, :func:`analyze_sobol`, :func:`fit_pce`: never call the model;
  :func:`shapley_effects`, :func:`grouped_sobol` for dependent inputs, on a surrogate),

with one-call drivers :func:`monte_carlo`, :func:`sobol`, :func:`pce` and :func:`band`.
Reference problems with analytic answers are in :mod:`uq.benchmarks`.

Randomness: every stochastic function of the public API takes ``seed`` (an int, a
``numpy.random.Generator`` or None) and turns it into a generator once with
``np.random.default_rng(seed)``; nothing touches the global numpy generator. ``seed`` and not
``rng`` because the sequential Saltelli driver needs a reproducible *integer* to continue its
scrambled sequences, and one name for one thing keeps the API plain (no ``rng=`` alias is
accepted; the statistical helpers of ``uq.discrepancy.stattests`` take a Generator ``rng``).

Dependent inputs: ``Problem(inputs, copula=GaussianCopula.fit(data))``; Sobol' indices and PCE
refuse such a problem; fit the PCE on ``problem.independent()`` and pass its ``predict`` to
:func:`shapley_effects` or :func:`grouped_sobol` with the dependent problem.

Examples
--------
>>> from foldq import uq
>>> from foldq.uq.benchmarks import ISHIGAMI, ishigami
>>> design = uq.saltelli_design(ISHIGAMI.problem, 256, seed=1, replicates=16)  # sample
>>> ev = uq.evaluate(ishigami, design, executor="serial", progress=False)      # evaluate
>>> res = uq.analyze_sobol(ISHIGAMI.problem, ev, replicates=16)               # analyse
>>> bool(abs(res.S1[1] - ISHIGAMI.S1[1]) <= res.S1_ci[1])
True
>>> store = uq.MemoryStore()
>>> seq = uq.sobol(ishigami, ISHIGAMI.problem, n_start=256, tol=0.3, seed=1, store=store,
...                executor="serial", progress=False)
>>> seq.stopped_by, seq.n_evals, store.stats().n_total
('tolerance', 2560, 2560)
"""

from .bands import BandResult, band
from .batch import Batch
from .evaluate import Evaluation, code_hash, default_model_id, evaluate
from .montecarlo import MonteCarloResult, monte_carlo, summarize
from .pce import PCEResult, fit_pce, pce
from .problem import (
    KDE,
    Distribution,
    GaussianCopula,
    Input,
    LogNormal,
    Normal,
    Problem,
    ScipyMarginal,
    TruncNormal,
    Uniform,
    fitted,
    lognormal,
    normal,
    truncnormal,
    uniform,
)
from .sampling import (
    Design,
    chaospy_design,
    lhs_design,
    make_design,
    random_design,
    saltelli_design,
    sobol_design,
)
from .shapley import GroupedSobolResult, ShapleyResult, grouped_sobol, shapley_effects
from .sobol import SobolResult, analyze_sobol, sobol
from .sobol_control import SobolControl
from .stagewarnings import HeldWarnings, hold_warnings, summarised_warnings
from .store import (
    MemoryStore,
    Record,
    RunStore,
    SQLiteStore,
    StoreError,
    StoreStats,
    StoreUnavailable,
)

__all__ = [
    "BandResult",
    "band",
    "Batch",
    "Evaluation",
    "default_model_id",
    "code_hash",
    "evaluate",
    "MonteCarloResult",
    "monte_carlo",
    "summarize",
    "PCEResult",
    "fit_pce",
    "pce",
    "KDE",
    "Distribution",
    "GaussianCopula",
    "ScipyMarginal",
    "ShapleyResult",
    "GroupedSobolResult",
    "shapley_effects",
    "grouped_sobol",
    "Input",
    "LogNormal",
    "Normal",
    "Problem",
    "TruncNormal",
    "Uniform",
    "fitted",
    "lognormal",
    "normal",
    "truncnormal",
    "uniform",
    "Design",
    "chaospy_design",
    "lhs_design",
    "make_design",
    "random_design",
    "saltelli_design",
    "sobol_design",
    "SobolResult",
    "SobolControl",
    "analyze_sobol",
    "sobol",
    "HeldWarnings",
    "hold_warnings",
    "summarised_warnings",
    "MemoryStore",
    "Record",
    "RunStore",
    "SQLiteStore",
    "StoreStats",
    "StoreError",
    "StoreUnavailable",
]
