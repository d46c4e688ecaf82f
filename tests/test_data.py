"""studies.data: the paper's numbers once; the shipped samples CSV is derived from them."""

import numpy as np
import pandas as pd
from foldq.studies import data


def test_shipped_samples_csv_is_generated_from_data():
    shipped = pd.read_csv(data.PAPER_SAMPLES_CSV, comment="#")
    pd.testing.assert_frame_equal(shipped, data.paper_samples(), check_dtype=False)


def test_theta_exp_reconstruction_matches_table2():
    # (theta_a - theta_exp) / theta_exp must give back Table 2's avg-E error (sample 2 is
    # measured, so only samples 1, 3, 4, 5 are reconstructions)
    err = np.asarray(data.THETA_A) / data.theta_exp() - 1.0
    for k in (0, 2, 3, 4):
        assert abs(err[k] - data.TABLE2_ERROR[k][1]) < 1e-12
    assert abs(data.theta_exp()[1] - sum(data.SAMPLE2_MEASURED[:2])) < 1e-9


def test_ratios_and_errors_are_consistent_with_each_other():
    # Table 2's ratios are (1 + error_min) / (1 + error_avg): a transcription check
    e = np.asarray(data.TABLE2_ERROR)
    np.testing.assert_allclose((1 + e[:, 0]) / (1 + e[:, 1]), data.RATIO_MIN, atol=6e-3)
    np.testing.assert_allclose((1 + e[:, 2]) / (1 + e[:, 1]), data.RATIO_MAX, atol=6e-3)
