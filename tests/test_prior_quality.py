"""Prior quality measures against hand-computed answers."""

from __future__ import annotations

import numpy as np
import pytest

from core.prior.quality import auroc, expected_calibration_error, prior_quality, reliability


def test_auroc_hand_computed():
    # positives 0.8, 0.4; negatives 0.5, 0.1, 0.4: pairs won 1 + 1 + 1 (0.8 beats all),
    # 0.4 beats 0.1, ties 0.4 (half): (3 + 1 + 0.5) / 6
    assert auroc([0.8, 0.4, 0.5, 0.1, 0.4], [1, 1, 0, 0, 0]) == pytest.approx(4.5 / 6)
    assert auroc([1, 2, 3], [0, 0, 1]) == 1.0 and auroc([3, 2, 1], [0, 0, 1]) == 0.0
    assert np.isnan(auroc([1, 2], [1, 1]))


def test_ece_hand_computed():
    p = [0.05, 0.05, 0.95, 0.95, 0.55]
    y = [0, 1, 1, 1, 0]
    # bins: [0, .1): mean .05 freq .5 (2); [.5, .6): .55 vs 0 (1); [.9, 1]: .95 vs 1 (2)
    want = 2 / 5 * 0.45 + 1 / 5 * 0.55 + 2 / 5 * 0.05
    assert expected_calibration_error(p, y) == pytest.approx(want)
    mean_p, freq, count = reliability(p, y)
    assert count.tolist() == [2, 0, 0, 0, 0, 1, 0, 0, 0, 2] and np.isnan(freq[1])
    assert expected_calibration_error([1.0], [1]) == 0.0  # 1 falls in the last bin


def test_prior_quality_of_four_hypotheses_on_a_row():
    """A 1 x 1 x 4 grid, all hidden; truth = [1, 1, 0, 0]."""
    truth = np.array([1, 1, 0, 0], bool).reshape(1, 1, 4)
    hyps = np.array([[1, 1, 0, 0], [1, 1, 1, 0], [1, 0, 0, 0], [1, 1, 1, 0]], np.float32).reshape(
        4, 1, 1, 4
    )
    q = prior_quality(hyps, truth, np.ones((1, 1, 4), bool))
    # mean = [1, .75, .5, 0] -> shape [1, 1, 1, 0]: J = 2 / 3
    assert q["mean_shape_j"] == pytest.approx(2 / 3)
    # singles: 1, 2/3, 1/2, 2/3
    assert q["best_single_j"] == 1.0 and q["mean_single_j"] == pytest.approx(
        (1 + 2 / 3 + 0.5 + 2 / 3) / 4
    )
    assert q["disagreement"] == pytest.approx(0.5)  # voxels 1 and 2
    # variances [0, 3/16, 1/4, 0]; the only error is voxel 2, the largest variance
    assert q["auroc"] == 1.0
    # mean probabilities 1, .75, .5, 0 against 1, 1, 0, 0: bins 9, 7, 5, 0 -> (0 + .25 + .5 + 0) / 4
    assert q["ece"] == pytest.approx(0.75 / 4)
