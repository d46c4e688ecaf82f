"""Shared fixtures of the test suite (generic: no test-specific state)."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture
def rng():
    """A seeded generator, fresh for each test."""
    return np.random.default_rng(20221115)


def random_deformation(rng, npts: int = 5, amplitude: float = 0.3, plane: bool = False):
    """Random deformation gradients near the identity, shape (3, 3, npts).

    With ``plane=True`` the plane-strain structure ``F[:2, 2] = F[2, :2] = 0`` is kept and
    ``F[2, 2]`` is a random out-of-plane stretch.
    """
    F = np.eye(3)[:, :, None] + amplitude * rng.uniform(-1.0, 1.0, (3, 3, npts))
    if plane:
        F[:2, 2] = 0.0
        F[2, :2] = 0.0
    return F


@pytest.fixture
def random_F():
    """The :func:`random_deformation` factory."""
    return random_deformation


def tiny_uq_fold_toml(out: str = "out") -> str:
    """A uq_fold study config small enough for CLI tests (a few dozen FE solves).

    Saltelli N = 4: uq.sobol's randomised QMC needs 2 replicates x a power of 2 per stage;
    seed 8: none of its 49 points is a non-converging solve (seed 7 drew one at
    h_gel = 0.315 mm, leaving a replicate with too few Saltelli blocks). The PCE has its own
    11 runs (``pce_on_mc = false``): 4 Monte Carlo runs are too few to fit it on.
    """
    return f"""
[study]
kind = "uq_fold"
seed = 8
executor = "serial"
store = "runs.sqlite"
out = "{out}"
progress = false

[design]
n_mc = 4
saltelli_n = 4
saltelli_max_n = 4
saltelli_tol = 1.0
pce_on_mc = false
pce_runs = 11
pce_max_order = 1
band_values = [0.6]
band_n = 2
"""
