"""Problem specification: distributions, validation, unit-cube mappings, exports."""

import json
import math
from dataclasses import replace

import numpy as np
import pytest
from foldq.uq import (
    Input,
    Problem,
    fitted,
    lognormal,
    normal,
    truncnormal,
    uniform,
)
from foldq.uq.problem import KDE, Normal, TruncNormal
from scipy import stats


def _problem():
    return Problem(
        inputs=[
            Input("E_gel", "truncnormal", mean=22.0, sd=11.0, low=0.0, units="kPa"),
            Input("h", uniform(0.4, 0.6)),
            Input("t", fitted([0.50, 0.52, 0.47, 0.51, 0.49])),
            Input("k", lognormal(2.0, 0.5)),
            Input("s", normal(1.0, 0.1)),
        ],
        fixed={"n_steps": 20, "mesh": "coarse"},
    )


# --- validation ------------------------------------------------------------------------

BAD_SPECS = [
    (lambda: Input("x", "gamma", shape=2.0), "dist"),
    (lambda: Input("x", "normal", mean=0.0, sd=0.0), "sd"),
    (lambda: Input("x", "normal", mean=0.0, sd=-1.0), "sd"),
    (lambda: Input("x", "normal", mean=0.0), "normal"),
    (lambda: Input("x", "normal", mean=float("nan"), sd=1.0), "mean"),
    (lambda: Input("x", "truncnormal", mean=22.0, sd=11.0, low=30.0, high=40.0), "mean"),
    (lambda: Input("x", "truncnormal", mean=22.0, sd=11.0, low=5.0, high=5.0), "low"),
    (lambda: Input("x", "truncnormal", mean=22.0, sd=-1.0, low=0.0), "sd"),
    (lambda: Input("x", "uniform", low=1.0, high=0.0), "low"),
    (lambda: Input("x", "lognormal", mean=-1.0, sd=1.0), "mean"),
    (lambda: Input("x", "lognormal", mean=1.0, sd=0.0), "sd"),
    (lambda: Input("x", "fitted", values=[1.0]), "values"),
    (lambda: Input("x", "fitted", values=[1.0, 1.0, 1.0]), "values"),
    (lambda: Input("x", "fitted", values=[1.0, 2.0], method="spline"), "method"),
    (lambda: Input("not an identifier", normal(0, 1)), "name"),
    (lambda: Input("x", normal(0, 1), sd=2.0), "params"),
    (lambda: Problem(inputs=[]), "inputs"),
    (lambda: Problem(inputs=[Input("x", normal(0, 1)), Input("x", uniform(0, 1))]), "duplicate"),
    (lambda: Problem(inputs=[Input("x", normal(0, 1))], fixed={"x": 1.0}), "fixed"),
    (lambda: Problem(inputs=["x"]), "inputs"),
]


@pytest.mark.parametrize(("make", "field"), BAD_SPECS)
def test_bad_spec_raises_valueerror_naming_field(make, field):
    with pytest.raises(ValueError, match=field):
        make()


def test_problem_basic_properties():
    p = _problem()
    assert p.names == ("E_gel", "h", "t", "k", "s")
    assert p.dimension == 5
    assert p.index("t") == 2
    with pytest.raises(ValueError, match="unknown input"):
        p.index("nope")
    json.dumps(p.to_dict())
    df = p.to_frame()
    assert list(df.index) == list(p.names)


def test_ppf_cdf_roundtrip_and_range():
    p = _problem()
    u = np.random.default_rng(0).random((200, p.dimension))
    x = p.ppf(u)
    assert np.all(x[:, 0] >= 0.0)  # truncated positive
    assert np.all((x[:, 1] >= 0.4) & (x[:, 1] <= 0.6))
    assert np.all(x[:, 3] > 0)
    np.testing.assert_allclose(p.cdf(x), u, atol=1e-9)
    with pytest.raises(ValueError, match="unit hypercube"):
        p.ppf(np.full((1, 5), 1.5))
    with pytest.raises(ValueError, match="shape"):
        p.ppf(np.zeros((3, 2)))
    # endpoints stay finite
    assert np.all(np.isfinite(p.ppf(np.zeros((1, 5)))))
    assert np.all(np.isfinite(p.ppf(np.ones((1, 5)))))


def test_germ_maps_are_inverse_and_affine_for_normal_uniform():
    p = _problem()
    u = np.random.default_rng(1).random((50, p.dimension))
    z = p.germ_ppf(u)
    x = p.ppf(u)
    np.testing.assert_allclose(p.from_germ(z), x, rtol=1e-9)
    np.testing.assert_allclose(p.to_germ(x), z, atol=1e-6)
    # exact affine maps
    h = p.inputs[1].dist
    np.testing.assert_allclose(h.from_germ(np.array([-1.0, 0.0, 1.0])), [0.4, 0.5, 0.6])
    np.testing.assert_allclose(p.inputs[4].dist.from_germ(np.array([-1.0, 2.0])), [0.9, 1.2])


def test_lognormal_is_parametrised_by_its_own_mean_and_sd():
    d = lognormal(2.0, 0.5)
    assert d.moments() == pytest.approx((2.0, 0.5))
    assert d.sigma == pytest.approx(math.sqrt(math.log(1 + 0.25 / 4)))


def test_truncnormal_uses_parent_parameters():
    d = truncnormal(22.0, 11.0, low=0.0)
    ref = stats.truncnorm(-2.0, np.inf, loc=22.0, scale=11.0)
    assert d.moments() == pytest.approx((ref.mean(), ref.std()))
    assert d.mean == 22.0 and d.sd == 11.0  # parent parameters
    np.testing.assert_allclose(d.ppf(np.array([0.1, 0.5, 0.9])), ref.ppf([0.1, 0.5, 0.9]))


def test_fitted_normal_and_kde():
    vals = [0.50, 0.52, 0.47, 0.51, 0.49]
    d = fitted(vals)
    assert isinstance(d, Normal)
    assert d.mean == pytest.approx(np.mean(vals))
    assert d.sd == pytest.approx(np.std(vals, ddof=1))
    assert isinstance(fitted(vals, low=0.0), TruncNormal)
    assert replace(d, sd=0.1).sd == 0.1  # value semantics
    with pytest.raises(ValueError, match="sd"):
        replace(d, sd=-0.1)
    k = fitted(vals, method="kde")
    assert isinstance(k, KDE)
    assert k.bandwidth == pytest.approx(np.std(vals, ddof=1) * 5 ** (-0.2))
    u = np.array([0.05, 0.5, 0.95])
    np.testing.assert_allclose(k.cdf(k.ppf(u)), u, atol=1e-6)
    np.testing.assert_allclose(k.to_chaospy().inv(u), k.ppf(u), rtol=1e-5)  # same law
    assert float(k.to_chaospy().mom(1)) == pytest.approx(k.moments()[0])


def test_to_chaospy_matches_moments():
    p = _problem()
    joint = p.to_chaospy()
    means = joint.mom(np.eye(p.dimension, dtype=int))
    expected = [inp.dist.moments()[0] for inp in p.inputs]
    np.testing.assert_allclose(means, expected, rtol=1e-3)


def test_to_salib_is_unit_cube():
    sp = _problem().to_salib()
    assert sp["num_vars"] == 5
    assert sp["names"] == ["E_gel", "h", "t", "k", "s"]
    assert sp["bounds"] == [[0.0, 1.0]] * 5


def test_with_fixed_removes_input():
    p = _problem().with_fixed(h=0.5)
    assert "h" not in p.names and p.fixed["h"] == 0.5
