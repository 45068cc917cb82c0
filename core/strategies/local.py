"""The local strategies: the candidate with the largest per-voxel uncertainty.

* ``variance``: the weighted variance (eq. 9);
* ``entropy``: the binned entropy (eqs. 11-12).

Two ways to score a candidate (``score``):

* ``"line"`` (:mod:`core.lines`): the uncertainty its touch line is expected to
  observe, ``sum_k reach_k u_k`` over the line's voxels (``aggregate="max"``:
  the largest term), ``reach_k`` the weighted hypotheses' probability that the
  touch gets to voxel ``k``, known voxels (observed, or next to an observation)
  counting zero and a line ending at an observed-occupied voxel;
* ``"target"``: the thesis's rule, the uncertainty at the target voxel alone.

Ties break by the target's own value, then the other measure of uncertainty
(variance: the entropy; entropy: the variance), then by lowest flat index.
When the largest score is 0, nothing is left to learn by this criterion
(``Selection.informative`` is False).
"""

from __future__ import annotations

import abc

import numpy as np
from numpy.typing import NDArray

from core.belief import BINS, Belief
from core.errors import ConfigError
from core.lines import (
    AGGREGATES,
    NEAR_RADIUS,
    LineCache,
    check_radius,
    expected_observation,
)
from core.strategies.base import (
    Selection,
    Strategy,
    best_candidate,
    candidate_targets,
    check_score,
    make_selection,
    register,
)
from core.truth import PartialTruth


class MetricStrategy(Strategy):
    """Argmax over the candidates of a per-voxel metric of the belief, at the target
    (``score="target"``) or expected along the touch line (``score="line"``)."""

    run_options = frozenset({"score"})

    def __init__(
        self,
        *,
        score: str = "line",
        aggregate: str = "sum",
        radius: float = NEAR_RADIUS,
    ) -> None:
        self.score = check_score(score)
        if aggregate not in AGGREGATES:
            raise ConfigError(f"aggregate {aggregate!r} is unknown, expected one of {AGGREGATES}")
        self.aggregate = aggregate
        self.radius = check_radius(radius)
        self._lines = LineCache()

    @abc.abstractmethod
    def metric(self, belief: Belief) -> NDArray[np.float64]:
        """The per-voxel metric (R, R, R)."""

    @abc.abstractmethod
    def tie_break(self, belief: Belief) -> NDArray[np.float64]:
        """The per-voxel metric that breaks ties of :meth:`metric` (R, R, R)."""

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
        metric = self.metric(belief).reshape(-1)
        m = metric[cand]
        tie = self.tie_break(belief).reshape(-1)[cand]
        if self.score == "target":
            i = best_candidate(m, tie)
            return make_selection(p, int(cand[i]), score=float(m[i]), informative=bool(m[i] > 0))
        pred = self._lines.predict(belief, truth, p, cand, self.radius)
        lines = pred.lines
        s = expected_observation(pred.reach, lines, metric, pred.known, self.aggregate)
        i = best_candidate(s, m, tie)
        return make_selection(
            p,
            int(cand[i]),
            score=float(s[i]),
            approach=lines.approaches[i],
            informative=bool(s[i] > 0),
        )


@register
class VarianceStrategy(MetricStrategy):
    """Argmax of the weighted variance over the candidates."""

    name = "variance"

    def metric(self, belief: Belief) -> NDArray[np.float64]:
        return belief.variance()

    def tie_break(self, belief: Belief) -> NDArray[np.float64]:
        return belief.entropy()


@register
class EntropyStrategy(MetricStrategy):
    """Argmax of the binned entropy (``bins`` equal bins, default 3) over the candidates."""

    name = "entropy"
    run_options = frozenset({"bins", "score"})

    def __init__(
        self,
        *,
        bins: int = BINS,
        score: str = "line",
        aggregate: str = "sum",
        radius: float = NEAR_RADIUS,
    ) -> None:
        super().__init__(score=score, aggregate=aggregate, radius=radius)
        if int(bins) < 2:
            raise ConfigError(f"--bins must be an integer >= 2, got {bins!r}")
        self.bins = int(bins)

    def metric(self, belief: Belief) -> NDArray[np.float64]:
        return belief.entropy(self.bins)

    def tie_break(self, belief: Belief) -> NDArray[np.float64]:
        return belief.variance()
