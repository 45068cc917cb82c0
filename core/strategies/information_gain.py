"""``information-gain``: the line whose outcome the weighted hypotheses disagree on most.

Each hypothesis predicts every candidate line's outcome (its first voxel with
``S_i >= 0.5`` on the line, or a miss; observed voxels and their immediate
neighbours override every hypothesis, :func:`core.lines.predict_lines`). The
score is the entropy in bits of the normalised weights over the distinct
predicted outcomes, contacts within one voxel along the line counting as one
(:func:`core.lines.outcome_entropy`): the expected information the touch gives
about which hypotheses hold. A line every hypothesis predicts the same way
scores 0; when every line does, nothing is left to learn
(``Selection.informative`` is False).

Ties break by the line's expected observed variance, then the target's
variance, then the lowest flat index.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from core.belief import Belief
from core.lines import (
    NEAR_RADIUS,
    LineCache,
    check_radius,
    expected_observation,
    outcome_entropy,
)
from core.strategies.base import (
    Selection,
    Strategy,
    best_candidate,
    candidate_targets,
    make_selection,
    register,
)
from core.truth import PartialTruth


@register
class InformationGainStrategy(Strategy):
    """Largest entropy of the weights over the hypotheses' predicted line outcomes."""

    name = "information-gain"

    def __init__(self, *, radius: float = NEAR_RADIUS) -> None:
        self.radius = check_radius(radius)
        self._lines = LineCache()

    def scores(
        self,
        belief: Belief,
        truth: PartialTruth,
        p: NDArray[np.bool_],
        cand: NDArray[np.int64],
        variance: NDArray[np.float64] | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Outcome entropy (C,) in bits, expected observed variance (C,) and the lines'
        approaches (C, 3) of candidates ``cand`` on ``p`` (``variance``: the belief's, flat)."""
        pred = self._lines.predict(belief, truth, p, cand, self.radius)
        lines = pred.lines
        var = belief.variance().reshape(-1) if variance is None else variance
        return (
            outcome_entropy(pred.mass),
            expected_observation(pred.reach, lines, var, pred.known),
            lines.approaches,
        )

    def select(
        self,
        belief: Belief,
        truth: PartialTruth,
        rng: np.random.Generator,
        *,
        exclude: frozenset[int] = frozenset(),
        ground_truth: NDArray[np.bool_] | None = None,
    ) -> Selection:
        p, cand = candidate_targets(belief, exclude, truth)
        var = belief.variance().reshape(-1)
        gain, seen_var, approaches = self.scores(belief, truth, p, cand, var)
        i = best_candidate(gain, seen_var, var[cand])
        return make_selection(
            p,
            int(cand[i]),
            score=float(gain[i]),
            approach=approaches[i],
            informative=bool(gain[i] > 1e-12),
        )
