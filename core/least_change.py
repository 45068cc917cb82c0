"""The least-change weight update: move the weights only as far as the evidence requires.

The thesis's objective, the hard Jaccard of the projected shape on the
observed voxels (eq. 17), is maximised by many weight vectors and does not
say which to take. The least-change update takes, among weights in the
mode's feasible set that explain the observations, the ones closest to the
old weights (Euclidean):

    minimise    ||w - w_old||^2
    subject to  c(v) = S_v . w >= 0.5 + m      for observed-occupied v
                c(v) = S_v . w <= 0.5 - m      for observed-free v
                0 <= w_i <= 1                  (both modes)
                sum_i w_i = 1                  (normalized mode)

with a small margin m, solved by daqp (a dual active-set QP solver). Where
the old weights already explain every observation (``c(v) >= 0.5`` exactly
on the observed-occupied voxels), nothing moves. Where no weights explain
every observation (the hypotheses contradict one another or the evidence),
the observed voxels no weights can explain even alone are dropped first; if
the rest still cannot all hold, an elastic QP (a penalty per unit of each
row's violation, by constraint generation) finds the rows that can be kept
together, and the least change that keeps
them is taken; it replaces the old weights only if it explains more observed
voxels (on the right side of 0.5) than they do, so the update never explains
fewer. The guard counts observed-free voxels too: the hard partial-truth
Jaccard (eq. 17) is blind to them, so a guard on it would keep weights that a
touch showed wrong on its free path whenever its contact voxel is one that no
hypothesis has.

``S_v`` is the (N,) vector of hypothesis values at voxel v; ``o(v)`` the
observed value (1 occupied, 0 free).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum

import daqp
import numpy as np
from numpy.typing import ArrayLike, NDArray

from core.choices import WeightMode
from core.errors import WeightError

#: default margin m of the explained rows (combined-shape units, c in [0, 1])
MARGIN = 0.02
#: elastic problem: cost per unit of a row's violation, and the slacks' small curvature
PENALTY = 100.0
SLACK_CURVATURE = 1e-3
#: daqp exit flag of an optimal solution
_OPTIMAL = 1
#: daqp sense code of an equality row
_EQUALITY = 5


class LeastChangeStatus(StrEnum):
    """How a least-change update ended."""

    UNCHANGED = "unchanged"  # the old weights already explained every observation
    EXPLAINED = "explained"  # the new weights explain every observation
    RELAXED = "relaxed"  # no weights explain all: the rows that can be kept together are
    KEPT = "kept"  # no weights found that explain more observed voxels: the old ones stay


@dataclass(frozen=True)
class LeastChange:
    """Result of :func:`least_change_weights`.

    Attributes:
        weights: (N,) new weights, in the mode's feasible set.
        status: How the update ended.
        unexplained: Observed voxels the new weights do not explain.
        jaccard_before: Hard partial-truth Jaccard of the old weights.
        jaccard_after: Hard partial-truth Jaccard of the new weights (it can fall
            when more free voxels are explained).
        explained_before: Observed voxels the old weights explain.
        explained_after: Observed voxels the new weights explain (> before unless
            the old weights stay).
    """

    weights: NDArray[np.float64]
    status: LeastChangeStatus
    unexplained: int
    jaccard_before: float
    jaccard_after: float
    explained_before: int = 0
    explained_after: int = 0


def explained(c_obs: NDArray[np.float64], observed: NDArray[np.float64]) -> NDArray[np.bool_]:
    """(M,) bool: does the projected shape ``c >= 0.5`` agree with each observation?"""
    return (c_obs >= 0.5) == (observed >= 0.5)


def partial_jaccard(c_obs: ArrayLike, observed: ArrayLike) -> float:
    """Hard Jaccard of the projected shape ``c >= 0.5`` on the observed voxels (eq. 17).

    ``sum P o / sum (P + o - P o)`` over the observed voxels; 1 when both are
    empty there (nothing observed occupied and nothing projected).
    """
    p = np.asarray(c_obs, dtype=np.float64) >= 0.5
    o = np.asarray(observed, dtype=np.float64) >= 0.5
    union = np.count_nonzero(p | o)
    return 1.0 if union == 0 else float(np.count_nonzero(p & o) / union)


def _signed_rows(
    s_obs: NDArray[np.float64], observed: NDArray[np.float64], margin: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Rows ``a . w <= b`` of the explained-constraints, one per observed voxel."""
    occupied = observed >= 0.5
    a = np.where(occupied[:, None], -s_obs, s_obs)
    b = np.where(occupied, -(0.5 + margin), 0.5 - margin)
    return a, b


def _unique_rows(
    a: NDArray[np.float64], b: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The rows with duplicates removed (in their first order): a QP solver's active set
    must not hold the same row twice."""
    if a.shape[0] < 2:
        return a, b
    rows = np.ascontiguousarray(np.column_stack([a, b]))
    keys = rows.view(np.dtype((np.void, rows.dtype.itemsize * rows.shape[1]))).reshape(-1)
    _, first = np.unique(keys, return_index=True)
    index = np.sort(first)
    return a[index], b[index]


def _possible_alone(
    a: NDArray[np.float64], b: NDArray[np.float64], mode: WeightMode
) -> NDArray[np.bool_]:
    """(M,) bool: can some weights of the mode's feasible set satisfy each row on its own?

    The smallest ``a . w`` over the box is ``sum min(a_i, 0)``; over the simplex it is
    ``min_i a_i``. A row that fails alone is dropped before anything else: no
    weights explain that voxel.
    """
    low = a.min(axis=1) if mode == WeightMode.NORMALIZED else np.minimum(a, 0.0).sum(axis=1)
    return low <= b + 1e-12


def _solve(
    w_old: NDArray[np.float64],
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    mode: WeightMode,
) -> NDArray[np.float64] | None:
    """The least-change QP on rows ``a w <= b``: the new weights, or ``None`` if infeasible."""
    n, m = w_old.size, a.shape[0]
    rows, upper, lower = a, b, np.full(m, -1e30)
    sense = np.zeros(n + m, dtype=np.int32)
    if mode == WeightMode.NORMALIZED:
        rows = np.vstack([a, np.ones((1, n))])
        upper, lower = np.append(b, 1.0), np.append(lower, 1.0)
        sense = np.append(sense, np.int32(_EQUALITY))
    x, _, flag, _ = daqp.solve(
        np.eye(n),
        -w_old,
        np.ascontiguousarray(rows),
        np.concatenate([np.ones(n), upper]),
        np.concatenate([np.zeros(n), lower]),
        sense,
    )
    if flag != _OPTIMAL:
        return None
    w = np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0)
    return w / w.sum() if mode == WeightMode.NORMALIZED else w


def _generated(
    solve: Callable[[NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64] | None],
    w_old: NDArray[np.float64],
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    *,
    tol: float = 1e-7,
    rounds: int = 50,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]] | None:
    """Constraint generation: ``solve`` on a growing subset of the rows ``a w <= b``.

    Start from the rows the old weights violate, solve, add every row the
    solution violates, repeat. For a convex problem whose rows outside the
    subset are all satisfied, the subset's optimum is the whole problem's: the
    same optimum from a handful of rows instead of one per observed voxel.
    Returns ``(w, active rows)``, or ``None`` when ``solve`` fails (for the QP: a
    subset of the rows is infeasible, so is the whole) or after ``rounds`` rounds.
    """
    active = a @ w_old > b + tol
    for _ in range(rounds):
        w = solve(*_unique_rows(a[active], b[active]))
        if w is None:
            return None
        violated = a @ w > b + tol
        if not (violated & ~active).any():
            return w, active
        active |= violated
    return None


def _solve_generated(
    w_old: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64], mode: WeightMode
) -> NDArray[np.float64] | None:
    """:func:`_solve` by constraint generation (:func:`_generated`); the full QP after
    too many rounds."""
    found = _generated(lambda sa, sb: _solve(w_old, sa, sb, mode), w_old, a, b)
    if found is not None:
        return found[0]
    return _solve(w_old, *_unique_rows(a, b), mode)


def _keepable_rows(
    w_old: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64], mode: WeightMode
) -> NDArray[np.bool_] | None:
    """Rows that can hold together, from the elastic problem (:func:`_elastic`).

    Rows the elastic optimum satisfies are kept (an L1 relaxation of "drop the
    fewest rows"), solved by constraint generation (:func:`_generated`; rows
    outside the final subset are satisfied, so they need no slack). ``None`` if
    daqp fails.
    """

    def elastic_w(sa: NDArray[np.float64], sb: NDArray[np.float64]) -> NDArray[np.float64] | None:
        res = _elastic(w_old, sa, sb, mode)
        return None if res is None else res[0]

    found = _generated(elastic_w, w_old, a, b)
    if found is None:
        return None
    w, _ = found
    return a @ w <= b + 1e-7  # active rows the optimum satisfies, and all the others


def _elastic(
    w_old: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64], mode: WeightMode
) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
    """The elastic problem on rows ``a w <= b``: ``(w, slack)``, or ``None`` if daqp fails.

    ``min PENALTY sum s + ||w - w_old||^2 / 2 + SLACK_CURVATURE ||s||^2 / 2`` subject to
    ``a w - s <= b``, ``s >= 0`` and the mode's constraints: a row is given up only
    where keeping it would cost more than ``PENALTY`` per unit of violation.
    """
    m, n = a.shape
    h = np.concatenate([np.ones(n), np.full(m, SLACK_CURVATURE)])
    f = np.concatenate([-w_old, np.full(m, PENALTY)])
    rows = np.hstack([a, -np.eye(m)])
    upper = [np.ones(n), np.full(m, 1e30), b]
    lower = [np.zeros(n), np.zeros(m), np.full(m, -1e30)]
    sense = np.zeros(n + m + m, dtype=np.int32)
    if mode == WeightMode.NORMALIZED:
        rows = np.vstack([rows, np.concatenate([np.ones(n), np.zeros(m)])[None]])
        upper.append(np.ones(1))
        lower.append(np.ones(1))
        sense = np.append(sense, np.int32(_EQUALITY))
    x, _, flag, _ = daqp.solve(
        np.diag(h), f, np.ascontiguousarray(rows), np.concatenate(upper), np.concatenate(lower),
        sense,
    )  # fmt: skip
    if flag != _OPTIMAL:
        return None
    x = np.asarray(x, dtype=np.float64)
    return x[:n], x[n:]


def least_change_weights(
    s_obs: ArrayLike,
    observed: ArrayLike,
    w_old: ArrayLike,
    *,
    mode: WeightMode | str,
    margin: float = MARGIN,
) -> LeastChange:
    """The weights closest to ``w_old`` that explain the observations (see module docstring).

    Args:
        s_obs: (M, N) hypothesis values at the M observed voxels.
        observed: (M,) observed values, 1 occupied and 0 free.
        w_old: (N,) current weights (in the mode's feasible set).
        mode: ``"normalized"`` (sum 1) or ``"unnormalized"`` (box only).
        margin: m, how far inside the threshold 0.5 an explained row must be.

    Returns:
        The new weights and how they were found; they never explain fewer
        observed voxels than the old weights.
    """
    s = np.asarray(s_obs, dtype=np.float64)
    o = np.asarray(observed, dtype=np.float64).reshape(-1)
    w0 = np.asarray(w_old, dtype=np.float64).reshape(-1)
    if s.ndim != 2 or s.shape != (o.size, w0.size):
        raise WeightError(
            f"s_obs must be (M, N) = ({o.size}, {w0.size}) for {o.size} observations and "
            f"{w0.size} weights, got {s.shape}"
        )
    if not 0.0 <= float(margin) < 0.5:
        raise WeightError(f"margin must be in [0, 0.5), got {margin}")
    mode = WeightMode(mode)
    c0 = s @ w0
    j0 = partial_jaccard(c0, o)
    e0 = int(np.count_nonzero(explained(c0, o)))
    if o.size == 0 or e0 == o.size:
        return LeastChange(w0.copy(), LeastChangeStatus.UNCHANGED, 0, j0, j0, e0, e0)
    a, b = _signed_rows(s, o, float(margin))
    w = _solve_generated(w0, a, b, mode)
    status = LeastChangeStatus.EXPLAINED
    if w is None:
        status = LeastChangeStatus.RELAXED
        alone = _possible_alone(a, b, mode)
        a, b = a[alone], b[alone]
        w = _solve_generated(w0, a, b, mode)
        if w is None:
            keep = _keepable_rows(w0, a, b, mode)
            if keep is not None:
                w = _solve_generated(w0, a[keep], b[keep], mode)
    if w is not None:
        e1 = int(np.count_nonzero(explained(s @ w, o)))
        if e1 > e0:
            return LeastChange(w, status, o.size - e1, j0, partial_jaccard(s @ w, o), e0, e1)
    return LeastChange(w0.copy(), LeastChangeStatus.KEPT, o.size - e0, j0, j0, e0, e0)


def tempered_weights(
    w_old: ArrayLike,
    s_new: ArrayLike,
    observed_new: ArrayLike,
    evidence_step: float,
    mode: WeightMode | str,
) -> NDArray[np.float64]:
    """``w_i exp(-beta e_i)`` (normalised in normalised mode): a tempered likelihood step on
    a touch's new evidence, the start of the least change with ``--evidence-step beta``.

    ``e_i`` is the share of the M newly observed voxels where hypothesis ``i``
    (``S_i >= 0.5``, ``s_new`` (N, M)) disagrees with the observation (``observed_new``
    (M,), true = occupied). A hypothesis wrong on all of them keeps ``exp(-beta)`` of its
    weight, one right on all keeps all of it (before normalising).
    """
    w = np.asarray(w_old, dtype=np.float64).reshape(-1)
    s = np.asarray(s_new)
    o = np.asarray(observed_new, dtype=bool).reshape(-1)
    if s.shape != (w.size, o.size):
        raise WeightError(f"s_new must be (N, M) = ({w.size}, {o.size}), got {s.shape}")
    if not np.isfinite(evidence_step) or evidence_step < 0:
        raise WeightError(f"evidence step must be a finite number >= 0, got {evidence_step!r}")
    if o.size == 0 or evidence_step == 0:
        return w.copy()
    t = w * np.exp(-float(evidence_step) * ((s >= 0.5) != o[None, :]).mean(axis=1))
    if WeightMode(mode) == WeightMode.NORMALIZED:
        t = t / t.sum() if t.sum() > 0 else w.copy()
    return np.asarray(t, dtype=np.float64)
