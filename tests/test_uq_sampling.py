"""Designs: contract over all rules, reproducibility, Saltelli continuation."""

import json

import numpy as np
import pytest
from foldq.uq import (
    Input,
    Problem,
    chaospy_design,
    lhs_design,
    make_design,
    normal,
    random_design,
    saltelli_design,
    sobol_design,
    truncnormal,
    uniform,
)

PROBLEM = Problem(
    inputs=[
        Input("a", normal(1.0, 0.2)),
        Input("b", uniform(-1.0, 1.0)),
        Input("c", truncnormal(22.0, 11.0, low=0.0)),
    ],
    fixed={"m": 3},
)

DESIGNS = {
    "random": lambda n, s: random_design(PROBLEM, n, seed=s),
    "sobol": lambda n, s: sobol_design(PROBLEM, n, seed=s),
    "lhs": lambda n, s: lhs_design(PROBLEM, n, seed=s),
    "chaospy:random": lambda n, s: chaospy_design(PROBLEM, n, "random", seed=s),
    "chaospy:latin_hypercube": lambda n, s: chaospy_design(PROBLEM, n, "latin_hypercube", seed=s),
    "chaospy:halton": lambda n, s: chaospy_design(PROBLEM, n, "halton", seed=s),
    "chaospy:sobol": lambda n, s: chaospy_design(PROBLEM, n, "sobol", seed=s),
}


@pytest.mark.parametrize("name", sorted(DESIGNS))
def test_design_contract(name):
    d = DESIGNS[name](64, 7)
    assert d.unit.shape == (64, 3) and d.values.shape == (64, 3)
    assert len(d) == 64 and d.names == PROBLEM.names
    assert np.all((d.unit >= 0) & (d.unit <= 1))
    np.testing.assert_array_equal(d.values, PROBLEM.ppf(d.unit))
    rows = d.as_dicts()
    assert rows[0]["m"] == 3 and set(rows[0]) == {"a", "b", "c", "m"}
    # same seed, same numbers
    np.testing.assert_array_equal(DESIGNS[name](64, 7).values, d.values)
    assert d.to_frame().shape == (64, 3)
    json.dumps(d.to_dict())
    # roughly uniform marginals on the unit cube
    assert np.all(np.abs(d.unit.mean(axis=0) - 0.5) < 0.1)


@pytest.mark.parametrize("name", ["random", "sobol", "lhs", "chaospy:random"])
def test_random_designs_depend_on_seed(name):
    assert not np.array_equal(DESIGNS[name](16, 1).values, DESIGNS[name](16, 2).values)


def test_lhs_is_stratified():
    d = lhs_design(PROBLEM, 20, seed=3)
    for j in range(3):
        assert sorted(np.floor(d.unit[:, j] * 20).astype(int)) == list(range(20))


def test_design_is_read_only():
    d = random_design(PROBLEM, 4, seed=0)
    with pytest.raises(ValueError):
        d.values[0, 0] = 1.0


def test_saltelli_structure_and_continuation():
    n, dim = 16, PROBLEM.dimension
    small = saltelli_design(PROBLEM, n, seed=11)
    assert len(small) == n * (dim + 2)
    blocks = small.unit.reshape(n, dim + 2, dim)
    a, b = blocks[:, 0], blocks[:, -1]
    for j in range(dim):  # AB_j = A with column j from B
        ab = blocks[:, 1 + j]
        np.testing.assert_array_equal(ab[:, j], b[:, j])
        np.testing.assert_array_equal(np.delete(ab, j, 1), np.delete(a, j, 1))
    ext = saltelli_design(PROBLEM, n, seed=11, skip=n)
    big = saltelli_design(PROBLEM, 2 * n, seed=11)
    np.testing.assert_array_equal(small.concat(ext).values, big.values)
    np.testing.assert_array_equal(big.values[: len(small)], small.values)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [({"n_base": 12}, "n_base"), ({"n_base": 16, "skip": 3}, "skip"), ({"n_base": 0}, "n_base"),
     ({"n_base": 16, "seed": None}, "seed"), ({"n_base": 16, "seed": -1}, "seed")],
)
def test_saltelli_validation(kwargs, field):
    with pytest.raises(ValueError, match=field):
        saltelli_design(PROBLEM, **{"seed": 1, **kwargs})


def test_make_design_dispatch_and_errors():
    assert make_design(PROBLEM, 8, "lhs", seed=1).method == "lhs"
    assert make_design(PROBLEM, 8, "chaospy:hammersley").method == "chaospy:hammersley"
    with pytest.raises(ValueError, match="design"):
        make_design(PROBLEM, 8, "grid")
    with pytest.raises(ValueError, match="rule"):
        chaospy_design(PROBLEM, 8, "no_such_rule")
    with pytest.raises(ValueError, match="n must"):
        random_design(PROBLEM, 0)
