"""The look-ahead strategies with ``score="line"``: the outcomes the weighted hypotheses predict.

For the ``shortlist`` candidate lines of largest information gain
(:func:`core.lines.outcome_entropy`), every outcome the hypotheses predict
(:func:`core.lines.outcome_groups`: a contact position, contacts within one voxel merged
for ``global-entropy``, or the miss) is simulated as a real touch (the voxels before the
contact free, the contact occupied) followed by the strategy's own update; the score is
the expected ``H_all`` over those outcomes, weighted by the weight mass predicting each.
Nothing is left to learn only when no two hypotheses predict different outcomes on any line
(an expected ``H_all`` above today's still teaches: it says which hypotheses hold).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from core.belief import Belief
from core.lines import (
    LinePrediction,
    expected_observation,
    outcome_entropy,
    outcome_groups,
)
from core.strategies.base import Selection, best_candidate, make_selection
from core.strategies.scenarios import Scenarios
from core.truth import PartialTruth

if TYPE_CHECKING:
    from core.strategies.global_entropy import GlobalEntropyStrategy


def line_scenarios(
    pred: LinePrediction, rows: NDArray[np.int64], *, merge: bool = True
) -> tuple[NDArray[np.int64], NDArray[np.float64], Scenarios]:
    """Every outcome the hypotheses predict on lines ``rows``: ``(owner (S,) index into
    rows, probability (S,), scenarios)``; a contact at position ``k`` observes the line's
    voxels before ``k`` free and ``k`` occupied, a miss every voxel free."""
    lines = pred.lines
    row, start, mass = outcome_groups(pred.mass[rows], merge=merge)
    k = lines.width
    pos = np.arange(k)[None, :]
    line = rows[row]
    counts = lines.counts[line]
    miss = start >= k
    valid = np.where(miss[:, None], pos < counts[:, None], pos <= start[:, None])
    vals = (pos == start[:, None]).astype(float)
    return row, mass, Scenarios.of(lines.flats[line], vals, valid)


def select_line(
    strategy: GlobalEntropyStrategy,
    belief: Belief,
    truth: PartialTruth,
    p: NDArray[np.bool_],
    cand: NDArray[np.int64],
) -> Selection:
    """The line with the lowest expected ``H_all`` over the outcomes the weighted
    hypotheses predict, among ``strategy.shortlist`` lines of largest information gain."""
    pred = strategy._lines.predict(belief, truth, p, cand, strategy.radius)
    lines = pred.lines
    gain = outcome_entropy(pred.mass)
    var = belief.variance().reshape(-1)
    seen = expected_observation(pred.reach, lines, var, pred.known)
    order = np.lexsort((-seen, -gain))[: strategy.shortlist]
    order = order[gain[order] > 1e-12]
    h_now = belief.global_entropy()
    if order.size == 0:  # no line on which two hypotheses disagree
        i = best_candidate(gain, seen, var[cand])
        return make_selection(
            p, int(cand[i]), score=h_now, approach=lines.approaches[i], informative=False
        )
    owner, prob, scenarios = line_scenarios(
        pred, order.astype(np.int64), merge=strategy.MERGE_OUTCOMES
    )
    h = strategy._global_entropy(belief, truth, scenarios)
    num = np.bincount(owner, weights=prob * h, minlength=order.size)
    den = np.bincount(owner, weights=prob, minlength=order.size)
    expected = num / np.where(den > 0, den, 1.0)
    j = best_candidate(-expected, gain[order], seen[order])
    i = int(order[j])
    # something is left to learn while two hypotheses predict different outcomes on a line,
    # even where no outcome is expected to lower H_all (a least-change move towards a
    # minority of the hypotheses can raise it)
    return make_selection(
        p, int(cand[i]), score=float(expected[j]), approach=lines.approaches[i], informative=True
    )
