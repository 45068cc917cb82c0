"""The local strategies: the candidate with the largest per-voxel uncertainty.

* ``variance``: the weighted variance (eq. 9);
* ``entropy``: the binned entropy (eqs. 11-12).

Two ways to score a candidate (``score``):

* ``"line"`` (:mod:`core.lines`): the uncertainty its touch line is expected to
  observe, ``sum_k reach_k u_k`` over the line's voxels (``aggregate="max"``:
  the largest term), ``reach_k`` the weighted hypotheses' probability that the
  touch gets to voxel ``k``, known voxels (observed, or next to an observation)
  counting zero and a line ending at an observed-occupied voxel; computed
  exactly only for the lines whose bound can beat the best
  (:func:`core.line_scores.line_scores`);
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
from core.line_scores import line_scores
from core.lines import (
    AGGREGATES,
    NEAR_RADIUS,
    LineCache,
    check_radius,
    near_truth,
    packed_full,
)
from core.strategies.base import (
    Selection,
    Strategy,
    best_candidate,
    candidate_targets,
    check_score,
    make_selection,
    register,
    tied,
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

        def last_tie_break(alive: NDArray[np.int64]) -> int:
            # the other measure decides only among candidates still tied (rarely computed)
            if alive.size == 1:
                return int(alive[0])
            return int(alive[best_candidate(self.tie_break(belief).reshape(-1)[cand[alive]])])

        if self.score == "target":
            i = last_tie_break(tied(m))
            return make_selection(p, int(cand[i]), score=float(m[i]), informative=bool(m[i] > 0))
        lines = self._lines.lines(p, cand, stop=packed_full(belief))
        s = line_scores(belief, lines, metric, near_truth(truth, self.radius), self.aggregate)
        i = last_tie_break(tied(s, m))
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
