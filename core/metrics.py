"""Evaluation: Jaccard index and the upper bounds the hypotheses allow (thesis 5.6)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from core.belief import Belief, check_mode
from core.errors import ConfigError, GridError, WeightError
from core.hard_jaccard import coordinate_ascent
from core.optimise import DEFAULT_ANNEAL, Anneal, optimise_weights
from core.oracle import EXACT, FAST, anneal_starts
from core.probe import validate_ground_truth


def jaccard(a: ArrayLike, b: ArrayLike) -> float:
    """Jaccard index ``|A n B| / |A u B|`` of two bool voxel arrays (both empty -> 1.0)."""
    x = np.asarray(a, dtype=bool)
    y = np.asarray(b, dtype=bool)
    if x.shape != y.shape:
        raise GridError(
            f"Jaccard of arrays with shapes {x.shape} and {y.shape}, expected equal shapes"
        )
    union = int(np.count_nonzero(x | y))
    if union == 0:
        return 1.0
    return int(np.count_nonzero(x & y)) / union


def _check_pair(belief: Belief, ground_truth: ArrayLike) -> NDArray[np.bool_]:
    g = validate_ground_truth(ground_truth)
    if g.shape != belief.shape:
        raise GridError(
            f"ground truth has shape {g.shape}, expected the belief's grid {belief.shape}"
        )
    return g


def best_single(belief: Belief, ground_truth: ArrayLike) -> tuple[int, float]:
    """The best single hypothesis (thresholded at 0.5): ``(index, jaccard)``."""
    g = _check_pair(belief, ground_truth).reshape(-1)
    s = belief.flat_hypotheses >= 0.5  # (N, V)
    inter = s[:, g].sum(axis=1)
    union = s.sum(axis=1) + g.sum() - inter
    j = np.where(union > 0, inter / np.maximum(union, 1), 1.0)
    i = int(np.argmax(j))
    return i, float(j[i])


#: starting points of the oracle-weights bound (the belief's weights, best single, random)
ORACLE_STARTS = 3


def oracle_weights(
    belief: Belief,
    ground_truth: ArrayLike,
    *,
    mode: str | None = None,
    anneal: Anneal = DEFAULT_ANNEAL,
    starts: int = ORACLE_STARTS,
    seed: int = 0,
    solver: str = "fast",
    polish: bool = True,
    normalized_weights: ArrayLike | None = None,
    from_simplex: bool = True,
) -> tuple[NDArray[np.float64], float]:
    """Weights optimised against the full ground truth (every voxel observed).

    The same annealed soft-Jaccard SLSQP as :func:`core.optimise.update_weights`
    (schedule ``anneal``), in ``mode`` (default: the belief's), from ``starts``
    starting points (the belief's weights, then the best single hypothesis's
    one-hot weights, then random weights of the mode drawn with ``seed``); the
    best hard Jaccard wins. The objective is not concave, so one start can end
    on a poor vertex. The best single hypothesis (a valid weighting on its own)
    is a candidate too, so the bound is never below :func:`best_single`.
    Voxels where every hypothesis is 0 and the ground truth is empty enter
    as a constant of the objective (exactly), not as columns. Returns the
    weights and the hard Jaccard of their projected shape.

    ``solver="fast"`` (default) runs the starts with :func:`core.oracle.anneal_starts`
    and its :data:`core.oracle.FAST` economies (the same stages and SLSQP, each solve
    evaluated at the columns near the boundary, close starts merged: a slightly
    different path); ``"exact"`` with its exact economies only
    (:data:`core.oracle.EXACT`: the same SLSQP calls over the free weights and the
    unsaturated columns); ``"reference"`` with :func:`core.optimise.optimise_weights`,
    one start after another.

    ``polish`` (default): every start's annealed weights are then raised by exact
    coordinate steps on the hard Jaccard itself (:func:`core.hard_jaccard.coordinate_ascent`),
    which the annealed soft index only approximates; never lower, and on some
    objects several hundredths higher (``bench/bench_study.py``).

    In the unnormalised mode the simplex lies inside the box, so the normalised
    oracle's weights are a box weighting with the same Jaccard: they are a candidate
    too (then the box's coordinate steps), and the unnormalised bound is never below
    the normalised one (the box's annealed path alone ended below it on 90 of the main
    study's 234 (scan, seed) pairs, by up to 0.061). ``normalized_weights`` gives them (N,) when
    they are known (the normalised oracle of the same hypotheses and truth, e.g. from a
    cache); without them they are computed here with the same settings.
    ``from_simplex=False``: the box's own annealed starts only (what the bound was before;
    ``bench/bench_study.py`` compares those paths).
    """
    w, j, _ = _oracle(belief, ground_truth, mode=mode, anneal=anneal, starts=starts, seed=seed,
                      solver=solver, polish=polish,
                      normalized_weights=normalized_weights,
                      from_simplex=from_simplex)  # fmt: skip
    return w, j


def _simplex_weights(w: ArrayLike, n: int) -> NDArray[np.float64]:
    """``w`` as normalised weights of ``n`` hypotheses, else a one-line WeightError."""
    x = np.asarray(w, dtype=np.float64).reshape(-1)
    if x.size != n or not np.all(np.isfinite(x)) or np.any(x < 0) or abs(x.sum() - 1.0) > 1e-6:
        raise WeightError(
            f"normalized_weights must be {n} finite weights >= 0 summing to 1, got shape "
            f"{np.shape(w)} (sum {float(np.nansum(x)):.6g})"
        )
    return x


def _oracle(
    belief: Belief,
    ground_truth: ArrayLike,
    *,
    mode: str | None = None,
    anneal: Anneal = DEFAULT_ANNEAL,
    starts: int = ORACLE_STARTS,
    seed: int = 0,
    solver: str = "fast",
    polish: bool = True,
    normalized_weights: ArrayLike | None = None,
    from_simplex: bool = True,
) -> tuple[NDArray[np.float64], float, float]:
    """:func:`oracle_weights`'s weights and hard Jaccard, and the best hard Jaccard of the
    annealed weights before the coordinate steps (in the unnormalised mode, of the box's
    own starts: the normalised oracle's weights are not annealed in the box)."""
    g = _check_pair(belief, ground_truth).reshape(-1)
    mode = check_mode(mode or belief.mode)
    w_simplex = None
    if mode == "unnormalized" and from_simplex:
        if normalized_weights is None:
            w_simplex, _, _ = _oracle(
                belief, ground_truth, mode="normalized", anneal=anneal, starts=starts,
                seed=seed, solver=solver, polish=polish,
            )  # fmt: skip
        else:
            w_simplex = _simplex_weights(normalized_weights, belief.n)
    flat = belief.flat_hypotheses
    trivial = (flat.max(axis=0) == 0.0) & ~g
    cols = np.flatnonzero(~trivial)
    s_obs = flat[:, cols].astype(np.float64)
    best, j_best = best_single(belief, ground_truth)
    one_hot = np.zeros(belief.n)
    one_hot[best] = 1.0
    rng = np.random.default_rng(seed)
    w_belief = belief.weights if mode == belief.mode else np.full(belief.n, 1.0 / belief.n)
    candidates = [w_belief, one_hot]
    while len(candidates) < int(starts):
        candidates.append(
            rng.dirichlet(np.ones(belief.n)) if mode == "normalized" else rng.random(belief.n)
        )
    w, j = one_hot, j_best
    candidates = candidates[: max(int(starts), 1)]
    observed = g[cols].astype(np.float64)
    if solver in ("fast", "exact"):
        finals = anneal_starts(
            candidates, s_obs, observed, mode, anneal=anneal, empty_const=int(trivial.sum()),
            economies=FAST if solver == "fast" else EXACT,
        )  # fmt: skip
    elif solver == "reference":
        finals = [
            optimise_weights(
                w0, s_obs, observed, mode, anneal=anneal, empty_const=int(trivial.sum())
            )
            for w0 in candidates
        ]
    else:
        raise ConfigError(
            f"oracle solver {solver!r} is unknown, expected 'fast', 'exact' or 'reference'"
        )
    # starts that merged end on the same weights: each distinct end once, then (a box
    # weighting too) the normalised oracle's weights, which are not an annealed end
    ends: list[NDArray[np.float64]] = []
    for w_k in finals:
        if not any(np.array_equal(w_k, seen) for seen in ends):
            ends.append(w_k)
    j_annealed = j
    for k, w_k in enumerate(ends + ([] if w_simplex is None else [w_simplex])):
        j_k = jaccard((w_k @ flat) >= 0.5, g)
        if k < len(ends):
            j_annealed = max(j_annealed, j_k)
        if polish:
            # its Jaccard on the columns is the grid's: the left-out voxels stay empty
            w_k, j_k = coordinate_ascent(w_k, s_obs, observed.astype(bool), mode)
        if j_k > j:
            w, j = w_k, j_k
    return w, float(j), float(j_annealed)


def upper_bounds(
    belief: Belief, ground_truth: ArrayLike, *, normalized_weights: ArrayLike | None = None
) -> dict[str, float]:
    """``{"best_single": J, "oracle_weights": J, "oracle_annealed": J, "oracle_starts": k}``
    for this belief and ground truth (``oracle_annealed``: the oracle's annealed weights
    before its coordinate steps on the hard Jaccard; ``oracle_starts``: how many starting
    points the oracle annealed). ``normalized_weights``: see :func:`oracle_weights`."""
    return upper_bounds_and_weights(belief, ground_truth, normalized_weights=normalized_weights)[0]


def upper_bounds_and_weights(
    belief: Belief, ground_truth: ArrayLike, *, normalized_weights: ArrayLike | None = None
) -> tuple[dict[str, float], NDArray[np.float64]]:
    """:func:`upper_bounds` and the oracle's weights (N,) (in the normalised mode, what
    the unnormalised bound of the same hypotheses and truth takes as ``normalized_weights``)."""
    w, j, j_annealed = _oracle(belief, ground_truth, normalized_weights=normalized_weights)
    bounds = {
        "best_single": best_single(belief, ground_truth)[1],
        "oracle_weights": j,
        "oracle_annealed": j_annealed,
        "oracle_starts": float(ORACLE_STARTS),
    }
    return bounds, w
