"""model.fold_angles / solve_batch: a design in one process with warm starts."""

from __future__ import annotations

import numpy as np
import pytest
from foldq import model

NAMES = ("h_gel", "h_pdms")
# the target, samples 2 and 4 of the paper and two rows between them
DESIGN = np.array([[0.6, 0.4], [0.779, 0.473], [0.586, 0.369], [0.65, 0.42], [0.7, 0.45]])


@pytest.fixture(scope="module")
def cold():
    return model.solve_batch(DESIGN, NAMES, warm=False)


@pytest.fixture(scope="module")
def warm():
    return model.solve_batch(DESIGN, NAMES)


def test_cold_batch_is_fold_angle_bit_for_bit(cold):
    ref = [model.fold_angle(h_gel=h1, h_pdms=h2) for h1, h2 in DESIGN]
    assert cold.angle_deg.tolist() == ref
    assert np.all(cold.start == -1) and cold.ok.all()


def test_warm_batch_agrees_to_newton_tolerance_and_is_order_free(warm, cold):
    assert warm.ok.all()
    np.testing.assert_allclose(warm.angle_deg, cold.angle_deg, rtol=0, atol=1e-6)
    assert (warm.start >= 0).sum() == len(DESIGN) - 1  # all but the first row warm-started
    perm = np.array([3, 0, 4, 2, 1])
    again = model.fold_angles(DESIGN[perm], NAMES)
    assert again.tolist() == warm.angle_deg[perm].tolist()  # bit-identical
    assert warm.iterations.sum() < cold.iterations.sum()


def test_failed_rows_are_nan_with_reason():
    # the thin overlap cap creases and fails (see model.geometry); the thick one converges
    x = np.array([[0.923, 0.492], [0.45, 0.4]])
    res = model.solve_batch(x, NAMES, fixed={"variant": "overlap", "panel": "fixed"})
    assert np.isfinite(res.angle_deg[0]) and np.isnan(res.angle_deg[1])
    assert res.reason[0] == "" and "did not converge" in res.reason[1]
    assert res.load_fraction[0] == 1.0 and 0.0 <= res.load_fraction[1] < 1.0
    frame = res.to_frame()
    assert list(frame.columns[:3]) == ["h_gel", "h_pdms", "angle_deg"] and len(frame) == 2


def test_duplicate_rows_give_identical_angles():
    a = model.fold_angles(np.array([[0.7, 0.45], [0.6, 0.4], [0.7, 0.45]]), NAMES)
    assert a[0] == a[2]


@pytest.mark.parametrize(
    "samples, names, fixed, match",
    [
        ([[0.6, 0.4], [1e-300, 0.4]], NAMES, None, "row 1: h_gel"),
        ([[0.6, 0.4], [0.6, float("nan")]], NAMES, None, "row 1: h_pdms"),
        ([[0.6, 0.4]], ("h_gel", "variant"), None, "numeric fold parameters"),
        ([[0.6, 0.4]], ("h_gel", "h_gle"), None, "numeric fold parameters"),
        ([[0.6, 0.4, 1.0]], NAMES, None, r"shape \(n, 2\)"),
        ([[0.6, 0.4]], NAMES, {"h_gel": 0.5}, "repeat"),
        ([[0.6, 0.4]], NAMES, {"refine": 1.5}, "row 0: refine"),
    ],
)
def test_bad_designs_raise_before_any_solve(samples, names, fixed, match):
    with pytest.raises(ValueError, match=match):
        model.solve_batch(np.array(samples), names, fixed)


def test_empty_design():
    res = model.solve_batch(np.zeros((0, 2)), NAMES)
    assert res.angle_deg.shape == (0,) and res.to_frame().empty


def test_invalid_rows_as_nan_and_the_vectorised_callable():
    import pickle

    x = np.array([[0.6, 0.4], [0.6, 1e-300], [-1.0, 0.4]])
    res = model.solve_batch(x, NAMES, invalid="nan")
    assert res.angle_deg[0] == model.fold_angle(h_gel=0.6, h_pdms=0.4)  # the only valid row
    assert np.isnan(res.angle_deg[1:]).all()
    assert res.reason[1].startswith("invalid input: h_pdms") and "h_gel" in res.reason[2]
    fn = pickle.loads(pickle.dumps(model.FoldAngles(NAMES)))
    y, reasons = fn(x, E_gel=22.0)
    assert y[0] == res.angle_deg[0] and reasons[0] is None and "h_pdms" in reasons[1]
    with pytest.raises(ValueError, match="invalid"):
        model.solve_batch(x, NAMES, invalid="skip")
