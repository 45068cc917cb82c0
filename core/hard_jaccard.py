"""Exact coordinate ascent on the hard Jaccard of a weighted projected shape.

The oracle-weights bound (:func:`core.metrics.oracle_weights`) is the hard
Jaccard ``|P n T| / |P u T|`` of the projected shape ``P = {v : c_v >= 0.5}``,
``c = w S`` (thesis 4.1), against the full ground truth ``T``. Its annealed
soft-Jaccard path (:mod:`core.oracle`) ends near, not at, a maximum of that
index: the sigmoid at the last steepness still weighs every column by how far
it lies from 0.5, the hard index only by which side. This module finishes the
job on the hard index itself.

Along one direction the combined value of every column is affine in the step
``t``, ``c_v(t) = c_v + t d_v``, so each column changes side at most once, at
``t_v = (0.5 - c_v) / d_v``. Sorting those crossings gives the hard Jaccard on
every interval between them exactly (:func:`line_search`: one sort, two
cumulative sums), and the best interval's midpoint is the best step, no
tolerance, no sampling. :func:`coordinate_ascent` takes, hypothesis after
hypothesis, the best step along that hypothesis's own direction:

* ``unnormalized`` (``0 <= w_i <= 1``): ``w_i -> w_i + t``, so ``d = S_i``,
  ``t in [-w_i, 1 - w_i]``;
* ``normalized`` (the simplex): ``w -> (1 - t) w + t e_i`` (toward the
  hypothesis, or away from it down to ``w_i = 0``), so ``d = S_i - c``,
  ``t in [-w_i / (1 - w_i), 1]``.

A step is taken only if it raises the index (recomputed from the new weights,
so rounding cannot make a step that lowers it), so the result is never below
the start, and it stops when a whole sweep finds no such step: no single
coordinate move raises the index any more. The sweep is sequential by nature
(each step changes ``c`` for the next); every step is vectorised over columns.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from core.belief import check_mode

#: a step must raise the hard Jaccard by more than this to be taken
_RISE = 1e-12


def hard_jaccard(c: NDArray[np.float64], observed: NDArray[np.bool_]) -> float:
    """Hard Jaccard of ``c >= 0.5`` against ``observed`` (both (M,); both empty -> 1.0).

    :func:`core.metrics.jaccard` of the projected shape, without its checks (it is called on
    every step); not that function itself, which imports this module."""
    on = c >= 0.5
    union = int(np.count_nonzero(observed)) + int(np.count_nonzero(on & ~observed))
    if union == 0:
        return 1.0
    return int(np.count_nonzero(on & observed)) / union


def line_search(
    c: NDArray[np.float64],
    d: NDArray[np.float64],
    observed: NDArray[np.bool_],
    lo: float,
    hi: float,
) -> tuple[float, float]:
    """The best step along ``d`` for the hard Jaccard of ``c + t d >= 0.5``.

    Args:
        c: (M,) combined values now (``t = 0``).
        d: (M,) their change per unit step.
        observed: (M,) the ground truth at those columns.
        lo: Smallest step allowed (``lo <= 0``).
        hi: Largest step allowed (``hi >= 0``).

    Returns:
        ``(jaccard, t)``: the largest hard Jaccard over ``[lo, hi]`` and a step that
        gives it, the midpoint of the first interval between crossings where it is
        reached (so no column lies on 0.5 there).
    """
    n1 = int(np.count_nonzero(observed))
    with np.errstate(divide="ignore", invalid="ignore"):
        crossing = (0.5 - c) / d  # +-inf or nan where d == 0: never inside (lo, hi)
    rising = d > 0.0
    # just above t = lo: a still column is on where c >= 0.5; a moving one where it
    # rises and has crossed by lo, or falls and crosses later
    on_lo = np.where(rising, crossing <= lo, np.where(d < 0.0, crossing > lo, c >= 0.5))
    cols = np.flatnonzero((crossing > lo) & (crossing < hi))
    crossing = crossing[cols]
    order = np.argsort(crossing)
    cols, crossing = cols[order], crossing[order]
    # each crossing turns its column on (d > 0) or off (d < 0) for every larger t
    inter0 = int(np.count_nonzero(on_lo & observed))
    false0 = int(np.count_nonzero(on_lo & ~observed))
    sign = np.where(rising[cols], 1, -1)
    hit = observed[cols]
    inter = np.concatenate(([inter0], inter0 + np.cumsum(np.where(hit, sign, 0))))
    false = np.concatenate(([false0], false0 + np.cumsum(np.where(hit, 0, sign))))
    union = n1 + false
    jac = np.where(union > 0, inter / np.maximum(union, 1), 1.0)
    edges = np.concatenate(([lo], crossing, [hi]))
    # columns crossing at the same step: only the state after the last of them is an
    # interval (in any order of the tied ones, the ones before it are not)
    jac[1:-1][crossing[1:] == crossing[:-1]] = -1.0
    k = int(np.argmax(jac))
    return float(jac[k]), float(0.5 * (edges[k] + edges[k + 1]))


def coordinate_ascent(
    w: NDArray[np.float64],
    s: NDArray[np.float64],
    observed: NDArray[np.bool_],
    mode: str,
    *,
    max_sweeps: int = 50,
) -> tuple[NDArray[np.float64], float]:
    """Raise the hard Jaccard of ``w S >= 0.5`` by exact coordinate steps (module docstring).

    Args:
        w: (N,) starting weights in the mode's feasible set.
        s: (N, M) hypothesis values at the M columns (voxels).
        observed: (M,) the truth there (bool).
        mode: ``normalized`` (the simplex) or ``unnormalized`` (``[0, 1]`` each).
        max_sweeps: At most this many sweeps over the hypotheses.

    Returns:
        The weights and their hard Jaccard, never below the start's.
    """
    mode = check_mode(mode)
    s = np.asarray(s, dtype=np.float64)
    o = np.asarray(observed, dtype=bool)
    w = np.asarray(w, dtype=np.float64).copy()
    c = w @ s
    j = hard_jaccard(c, o)
    for _ in range(int(max_sweeps)):
        moved = False
        for i in range(w.shape[0]):
            if mode == "unnormalized":
                d = s[i]
                lo, hi = -w[i], 1.0 - w[i]
            else:
                if w[i] >= 1.0:
                    continue  # a vertex: every other direction is another i's
                d = s[i] - c
                lo, hi = -w[i] / (1.0 - w[i]), 1.0
            j_step, t = line_search(c, d, o, lo, hi)
            if j_step <= j + _RISE:
                continue
            w_new = w.copy()
            if mode == "unnormalized":
                w_new[i] = min(max(w[i] + t, 0.0), 1.0)
            else:
                w_new *= 1.0 - t
                w_new[i] += t
                w_new = np.clip(w_new, 0.0, None)
                w_new /= w_new.sum()
            c_new = w_new @ s
            j_new = hard_jaccard(c_new, o)
            if j_new > j + _RISE:  # rounding could land a column on the other side
                w, c, j = w_new, c_new, j_new
                moved = True
        if not moved:
            break
    return w, j


__all__ = ["coordinate_ascent", "hard_jaccard", "line_search"]
