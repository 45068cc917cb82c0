"""The local strategies: the candidate with the largest per-voxel uncertainty.

* ``variance``: argmax of the weighted variance (eq. 9) over the candidates;
* ``entropy``: argmax of the binned entropy (eqs. 11-12).

Ties break by lowest flat index (the first maximum).
"""

from __future__ import annotations

import abc

import numpy as np
from numpy.typing import NDArray

from core.belief import Belief
from core.strategies.base import Selection, Strategy, candidate_targets, make_selection, register
from core.truth import PartialTruth


class MetricStrategy(Strategy):
    """Argmax of a per-voxel metric of the belief over the candidates."""

    @abc.abstractmethod
    def metric(self, belief: Belief) -> NDArray[np.float64]:
        """The per-voxel metric (R, R, R)."""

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
        i = int(np.argmax(m))  # first maximum = lowest flat index
        return make_selection(p, int(cand[i]), score=float(m[i]))


@register
class VarianceStrategy(MetricStrategy):
    """Argmax of the weighted variance over the candidates."""

    name = "variance"

    def metric(self, belief: Belief) -> NDArray[np.float64]:
        return belief.variance()


@register
class EntropyStrategy(MetricStrategy):
    """Argmax of the binned entropy over the candidates."""

    name = "entropy"

    def metric(self, belief: Belief) -> NDArray[np.float64]:
        return belief.entropy()
