"""How good a prior is before any touch: accuracy, diversity and calibration of N hypotheses.

All on one view's grid; "hidden" voxels are those the view did not observe
(``DepthView.view_unknown``), the only ones where hypotheses can differ.

* **mean-shape J**: Jaccard of the mean hypothesis thresholded at 0.5 with the truth
  (the belief a run starts from, uniform weights);
* **best single J** / **mean single J**: of each hypothesis thresholded at 0.5;
* **disagreement**: the share of hidden voxels where the thresholded hypotheses are
  not unanimous;
* **AUROC**: how well the per-voxel variance of the hypotheses ranks the mean
  shape's errors on hidden voxels (:func:`auroc`; 0.5 is chance);
* **ECE**: expected calibration error of the mean probability on hidden voxels
  (:func:`expected_calibration_error`, 10 equal bins).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import stats

from core.metrics import jaccard

BINS = 10


def auroc(scores: ArrayLike, labels: ArrayLike) -> float:
    """Area under the ROC curve of ``scores`` for the positive ``labels`` (ties count
    half: the Mann-Whitney U statistic over n_pos * n_neg); NaN without both classes."""
    s = np.asarray(scores, dtype=np.float64).reshape(-1)
    y = np.asarray(labels, dtype=bool).reshape(-1)
    n_pos = int(y.sum())
    n_neg = y.size - n_pos
    if n_pos == 0 or n_neg == 0:
        return float("nan")
    ranks = stats.rankdata(s)  # average ranks for ties
    u = float(ranks[y].sum()) - n_pos * (n_pos + 1) / 2.0
    return u / (n_pos * n_neg)


def reliability(
    probabilities: ArrayLike, outcomes: ArrayLike, bins: int = BINS
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
    """Per equal-width bin of [0, 1]: mean predicted probability, observed frequency and
    count (NaN for empty bins). The last bin includes 1."""
    p = np.asarray(probabilities, dtype=np.float64).reshape(-1)
    y = np.asarray(outcomes, dtype=np.float64).reshape(-1)
    idx = np.minimum((p * bins).astype(np.int64), bins - 1)
    count = np.bincount(idx, minlength=bins)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_p = np.bincount(idx, weights=p, minlength=bins) / count
        freq = np.bincount(idx, weights=y, minlength=bins) / count
    return mean_p, freq, count


def expected_calibration_error(
    probabilities: ArrayLike, outcomes: ArrayLike, bins: int = BINS
) -> float:
    """sum over bins of (count / total) * |mean probability - observed frequency|."""
    mean_p, freq, count = reliability(probabilities, outcomes, bins)
    total = int(count.sum())
    if total == 0:
        return float("nan")
    used = count > 0
    return float(np.sum(count[used] / total * np.abs(mean_p[used] - freq[used])))


def prior_quality(hypotheses: ArrayLike, truth: ArrayLike, hidden: ArrayLike) -> dict[str, float]:
    """The module's measures of (N, R, R, R) hypotheses against the (R, R, R) truth."""
    h = np.asarray(hypotheses, dtype=np.float32)
    n = h.shape[0]
    t = np.asarray(truth, dtype=bool).reshape(-1)
    m = np.asarray(hidden, dtype=bool).reshape(-1)
    flat = h.reshape(n, -1)
    mean = flat.mean(axis=0)
    shape = mean >= 0.5
    binary = flat >= 0.5
    singles = np.array([jaccard(b, t) for b in binary])  # N Jaccards: one pass each, N <= 1000
    votes = binary[:, m].sum(axis=0)
    disagree = float(np.mean((votes > 0) & (votes < n))) if m.any() else float("nan")
    var = flat[:, m].var(axis=0)
    return {
        "mean_shape_j": jaccard(shape, t),
        "best_single_j": float(singles.max()),
        "mean_single_j": float(singles.mean()),
        "disagreement": disagree,
        "auroc": auroc(var, shape[m] != t[m]),
        "ece": expected_calibration_error(mean[m], t[m]),
        "hidden_voxels": int(m.sum()),
    }
