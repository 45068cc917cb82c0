"""The local strategies: the candidate with the largest per-voxel uncertainty.

* ``variance``: argmax of the weighted variance (eq. 9) over the candidates;
* ``entropy``: argmax of the binned entropy (eqs. 11-12).

Ties break by the other measure of uncertainty (variance: the entropy;
entropy: the variance), then by lowest flat index. When the largest value is
0, nothing is left to learn by this criterion (``Selection.informative`` is
False).
"""

from __future__ import annotations

import abc

import numpy as np
from numpy.typing import NDArray

from core.belief import BINS, Belief
from core.errors import ConfigError
from core.strategies.base import (
    Selection,
    Strategy,
    best_candidate,
    candidate_targets,
    make_selection,
    register,
)
from core.truth import PartialTruth


class MetricStrategy(Strategy):
    """Argmax of a per-voxel metric of the belief over the candidates."""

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
        m = self.metric(belief).reshape(-1)[cand]
        i = best_candidate(m, self.tie_break(belief).reshape(-1)[cand])
        return make_selection(p, int(cand[i]), score=float(m[i]), informative=bool(m[i] > 0))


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
    run_options = frozenset({"bins"})

    def __init__(self, *, bins: int = BINS) -> None:
        if int(bins) < 2:
            raise ConfigError(f"--bins must be an integer >= 2, got {bins!r}")
        self.bins = int(bins)

    def metric(self, belief: Belief) -> NDArray[np.float64]:
        return belief.entropy(self.bins)

    def tie_break(self, belief: Belief) -> NDArray[np.float64]:
        return belief.variance()
