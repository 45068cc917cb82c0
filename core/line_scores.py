"""The line scores of ``variance`` and ``entropy``, computed only where a line can win.

:func:`core.lines.expected_observation` scores every candidate line from its outcome
masses (:func:`core.lines.line_masses`), the costly part of a choice: a gather of the
hypotheses' packed occupancy along every line. Most lines cannot be the best, and a cheap
bound says which:

* ``occupancy(v) = sum_i p_i [S_i(v) >= 0.5]`` (1 at observed-occupied, 0 at
  observed-free voxels) is weight mass that makes contact at ``v`` at the latest, so the
  probability that a touch reaches position ``k`` of a line is at most
  ``1 - max_{j < k} occupancy(v_j)`` (:func:`reach_bound`);
* with it in place of ``reach``, ``sum_k`` (or ``max_k``) of ``bound_k u_k`` is an upper
  bound on the line's score (:func:`score_bounds`).

:func:`line_scores` evaluates exactly, with the very arithmetic of the full computation,
the lines in order of their bound until no bound left can reach the best score found;
every other line gets ``-inf``. The argmax, its ties and its value are those of scoring
every line (tested against it).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from core.belief import Belief
from core.lines import (
    AGGREGATES,
    Lines,
    expected_observation,
    line_masses,
    occupancy,
    packed_full,
    reach_probability,
)

#: lines evaluated exactly in the first round (the largest bounds)
FIRST = 64
#: relative slack on the bound (float rounding of the bound against the exact score)
SLACK = 1e-9
#: groups of lines of similar length in which the bounds are computed
BOUND_GROUPS = 4
#: taken off the float32 weighted occupancy, so that rounding never tightens the bound
UNDER = 1e-5


def weighted_occupancy(
    belief: Belief, known: NDArray[np.int8] | None = None
) -> NDArray[np.float64]:
    """Flat (V,) ``sum_i p_i [S_i(v) >= 0.5]`` (normalised weights ``p``) less
    :data:`UNDER` (it is summed in float32: the bound must not fall short by rounding);
    with ``known`` (flat int8, -1 unknown), 1 at known-occupied and 0 at known-free voxels."""
    varying, full, table = belief.cached("occupancy_columns_f32", _occupancy_columns)
    occ = np.full(belief.size, -UNDER)
    occ[full] = 1.0 - UNDER  # every hypothesis: the whole (normalised) mass
    occ[varying] = (belief.p.astype(np.float32) @ table).astype(np.float64) - UNDER
    if known is not None:
        occ = np.where(known >= 0, (known == 1).astype(np.float64), occ)
    return occ


def _occupancy_columns(
    belief: Belief,
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float32]]:
    """The voxels where some but not all hypotheses are occupied, those where all are, and
    the (N, V') float32 occupancy at the first (the weighted occupancy elsewhere is 0 or 1),
    from the shared :func:`core.lines.occupancy`."""
    occ = occupancy(belief)  # (N, V)
    full = packed_full(belief)
    varying = np.flatnonzero(occ.any(axis=0) & ~full)
    return varying, np.flatnonzero(full), np.take(occ, varying, axis=1).astype(np.float32)


def _one_minus_max_before(o: NDArray[np.float64]) -> NDArray[np.float64]:
    """(C, K) ``1 - max_{j < k} o[:, j]`` (1 at ``k = 0``)."""
    before = np.zeros(o.shape)
    if o.shape[1] > 1:
        before[:, 1:] = np.maximum.accumulate(o[:, :-1], axis=1)
    return 1.0 - before


def reach_bound(occupancy: NDArray[np.float64], lines: Lines) -> NDArray[np.float64]:
    """(C, K) ``1 - max_{j < k} occupancy(v_j)``: an upper bound on
    :func:`core.lines.reach_probability` of the lines' outcome masses."""
    return _one_minus_max_before(np.where(lines.valid, occupancy[lines.flats], 0.0))


def score_bounds(
    occupancy: NDArray[np.float64],
    lines: Lines,
    uncertainty: NDArray[np.float64],
    aggregate: str = "sum",
) -> NDArray[np.float64]:
    """(C,) upper bounds on :func:`core.lines.expected_observation` (``uncertainty`` flat,
    already zero on known voxels): ``sum_k`` (or ``max_k``) of :func:`reach_bound` times
    the uncertainty. Computed in :data:`BOUND_GROUPS` groups of lines of similar length,
    each only as wide as its longest line (a bound only orders and prunes lines, so the
    rounding of its sum may differ from the full width's)."""
    c, k = lines.flats.shape
    out = np.zeros(c)
    if k == 0 or c == 0:
        return out
    for part in np.array_split(np.argsort(lines.counts, kind="stable"), BOUND_GROUPS):
        width = int(lines.counts[part].max()) if part.size else 0
        if width == 0:
            continue
        flats = lines.flats[part, :width]
        # past a line's end the running max reads padding: those terms are masked
        bound = _one_minus_max_before(occupancy[flats])
        terms = np.where(lines.valid[part, :width], bound * uncertainty[flats], 0.0)
        out[part] = terms.sum(axis=1) if aggregate == "sum" else terms.max(axis=1)
    return out


def _rows(lines: Lines, rows: NDArray[np.int64]) -> Lines:
    """Lines ``rows`` at the full width (not trimmed: the same arithmetic per line)."""
    return Lines(
        lines.targets[rows],
        lines.approaches[rows],
        lines.flats[rows],
        lines.valid[rows],
        lines.counts[rows],
    )


def _exact(
    belief: Belief,
    lines: Lines,
    rows: NDArray[np.int64],
    uncertainty: NDArray[np.float64],
    known: NDArray[np.int8],
    aggregate: str,
) -> NDArray[np.float64]:
    sub = _rows(lines, rows)
    reach = reach_probability(line_masses(belief, sub, known))
    return expected_observation(reach, sub, uncertainty, known, aggregate)


def line_scores(
    belief: Belief,
    lines: Lines,
    uncertainty: NDArray[np.float64],
    known: NDArray[np.int8],
    aggregate: str = "sum",
    *,
    first: int = FIRST,
) -> NDArray[np.float64]:
    """(C,) :func:`core.lines.expected_observation` of the lines (``reach`` from
    :func:`core.lines.line_masses` with ``known``, flat (V,) int8) where a line can be the
    best, ``-inf`` where its bound (:func:`score_bounds`) is below the best score found
    among the ``first`` lines of largest bound.

    ``uncertainty`` is flat (V,) and is zeroed on known voxels here, as
    :func:`core.lines.expected_observation` does.
    """
    if aggregate not in AGGREGATES:
        raise ValueError(f"aggregate {aggregate!r} is unknown, expected one of {AGGREGATES}")
    c = len(lines)
    out = np.full(c, -np.inf)
    if c == 0:
        return out
    u = np.where(known >= 0, 0.0, np.asarray(uncertainty, dtype=np.float64).reshape(-1))
    bound = score_bounds(weighted_occupancy(belief, known), lines, u, aggregate)
    order = np.argsort(-bound, kind="stable")
    done = np.zeros(c, dtype=bool)
    top = np.sort(order[: max(int(first), 1)])
    out[top] = _exact(belief, lines, top, u, known, aggregate)
    done[top] = True
    best = float(out[top].max())
    rest = np.flatnonzero(~done & (bound >= best - SLACK * max(1.0, abs(best))))
    if rest.size:
        out[rest] = _exact(belief, lines, rest, u, known, aggregate)
    return out
