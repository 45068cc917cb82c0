"""Statistics of a study: confidence intervals and paired comparisons.

* :func:`t_interval`: the mean and its 95% Student-t confidence interval over
  independent units (here: runs, one per object x seed). Runs of one object
  with different seeds share the object, so the interval over runs is
  somewhat narrower than one over objects would be; the report says so.
* :func:`paired`: two sets of results keyed by the same units (object, seed),
  compared on the units both have: the mean difference with its 95% t
  interval and the Wilcoxon signed-rank p-value (two-sided, scipy; 1 when
  every difference is 0).
* :func:`paired_by_cluster`: the same with each cluster of units (an object's
  seeds) as one value, its mean difference: the interval and p-value a
  reviewer asks for when the seeds of one object are not independent draws.
* :func:`holm`: Holm's step-down adjustment of a family of p-values, so a table
  of many comparisons can be read at one family-wise error rate.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Mapping, Sequence
from dataclasses import dataclass
from typing import TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import stats

LEVEL = 0.95
K = TypeVar("K", bound=Hashable)


@dataclass(frozen=True)
class Interval:
    """A mean with its confidence interval (NaN bounds with fewer than two values)."""

    mean: float
    low: float
    high: float
    n: int

    def text(self, digits: int = 3) -> str:
        """``+0.123 [+0.050, +0.196]``."""
        if not np.isfinite(self.low):
            return f"{self.mean:+.{digits}f}"
        return f"{self.mean:+.{digits}f} [{self.low:+.{digits}f}, {self.high:+.{digits}f}]"


def t_interval(values: ArrayLike, level: float = LEVEL) -> Interval:
    """Mean and ``level`` Student-t interval of independent values."""
    x = np.asarray(values, dtype=np.float64).reshape(-1)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return Interval(float("nan"), float("nan"), float("nan"), 0)
    m = float(x.mean())
    if x.size < 2:
        return Interval(m, float("nan"), float("nan"), int(x.size))
    half = float(stats.t.ppf(0.5 + level / 2, x.size - 1) * x.std(ddof=1) / np.sqrt(x.size))
    return Interval(m, m - half, m + half, int(x.size))


@dataclass(frozen=True)
class Paired:
    """``a - b`` on the units both have: the difference's interval and Wilcoxon p."""

    difference: Interval
    p_value: float


def paired(a: Mapping[K, float], b: Mapping[K, float]) -> Paired | None:
    """Paired comparison of ``a`` and ``b`` (``None`` without a common unit): each unit its
    own cluster of :func:`paired_by_cluster` (the mean of one difference is that difference)."""
    return paired_by_cluster(a, b, lambda key: key)


def paired_by_cluster(
    a: Mapping[K, float], b: Mapping[K, float], cluster: Callable[[K], Hashable]
) -> Paired | None:
    """:func:`paired` over clusters: the units both have are grouped by ``cluster(unit)``
    (e.g. ``lambda key: key[0]``, the object of an (object, seed) key), each cluster's
    mean difference is one value, and the t interval and Wilcoxon p are over those
    (``difference.n``: the clusters). ``None`` without a common unit."""
    common = [k for k in a if k in b and np.isfinite(a[k]) and np.isfinite(b[k])]
    if not common:
        return None
    sums: dict[Hashable, list[float]] = {}
    for k in common:
        sums.setdefault(cluster(k), []).append(a[k] - b[k])
    d = np.array([np.mean(v) for v in sums.values()], dtype=np.float64)
    p = float(stats.wilcoxon(d).pvalue) if np.any(d != 0) and d.size > 1 else 1.0
    return Paired(t_interval(d), p)


def holm(p_values: Sequence[float]) -> NDArray[np.float64]:
    """Holm-Bonferroni adjusted p-values (m,) of a family of ``m`` tests, in their order.

    The i-th smallest p-value is multiplied by ``m - i + 1`` (i from 1), each adjusted
    value is at least the one before it in that order, and none exceeds 1: rejecting
    every test whose adjusted p-value is at most ``alpha`` keeps the chance of any false
    rejection in the family at most ``alpha``, whatever the tests' dependence (Holm 1979).
    NaN p-values are left NaN and do not count in ``m``.
    """
    p = np.asarray(p_values, dtype=np.float64).reshape(-1)
    out = np.full(p.shape, np.nan)
    ok = np.flatnonzero(np.isfinite(p))
    if ok.size == 0:
        return out
    order = ok[np.argsort(p[ok], kind="stable")]
    m = order.size
    scaled = p[order] * (m - np.arange(m))
    out[order] = np.minimum(np.maximum.accumulate(scaled), 1.0)
    return out
