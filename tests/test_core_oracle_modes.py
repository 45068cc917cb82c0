"""The unnormalised oracle bound starts from the normalised oracle's weights too: the simplex
lies inside the box, so the box's bound can never be below the simplex's."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import soft_blobs

from core.belief import Belief
from core.errors import WeightError
from core.experiments.run import UPPER_BOUNDS_CACHE, cached_upper_bounds
from core.hard_jaccard import coordinate_ascent
from core.metrics import ORACLE_STARTS, best_single, jaccard, oracle_weights, upper_bounds
from core.oracle import anneal_starts


def _box_alone(h: np.ndarray, gt: np.ndarray) -> float:
    """The box bound from the box's own annealed starts and their steps only (the bound
    before the normalised oracle's weights were a candidate)."""
    b = Belief(h, mode="unnormalized")
    flat, g = b.flat_hypotheses, gt.reshape(-1)
    trivial = (flat.max(axis=0) == 0.0) & ~g
    s, o = flat[:, ~trivial].astype(np.float64), g[~trivial]
    best, j = best_single(b, gt)
    one_hot = np.eye(b.n)[best]
    starts = [b.weights, one_hot, np.random.default_rng(0).random(b.n)][:ORACLE_STARTS]
    finals = anneal_starts(
        starts, s, o.astype(float), "unnormalized", empty_const=int(trivial.sum())
    )
    return max([j] + [coordinate_ascent(w, s, o, "unnormalized")[1] for w in finals])


def test_the_box_bound_is_never_below_the_simplex_bound_where_its_own_path_was():
    # found by search: the box's own annealed path from its three starts ends 0.006 below
    # the normalised oracle, which is a box weighting too
    h, gt = soft_blobs(12)
    w_n, j_n = oracle_weights(Belief(h), gt)
    assert _box_alone(h, gt) < j_n - 1e-3
    w_u, j_u = oracle_weights(Belief(h, mode="unnormalized"), gt)
    assert j_u >= j_n
    assert np.all((w_u >= 0) & (w_u <= 1))
    assert j_u == pytest.approx(
        jaccard((w_u @ Belief(h).flat_hypotheses).reshape(gt.shape) >= 0.5, gt)
    )


@pytest.mark.parametrize("seed", [0, 3, 7])
def test_unnormalised_bound_at_least_normalised_and_the_box_alone(seed):
    h, gt = soft_blobs(seed, n=10)
    j_n = oracle_weights(Belief(h), gt)[1]
    ub = upper_bounds(Belief(h, mode="unnormalized"), gt)
    assert ub["oracle_weights"] >= max(j_n, _box_alone(h, gt))
    assert ub["oracle_weights"] >= ub["oracle_annealed"] >= ub["best_single"]


def test_given_normalised_weights_are_the_ones_computed_inside():
    h, gt = soft_blobs(12)
    w_n, _ = oracle_weights(Belief(h), gt)
    b = Belief(h, mode="unnormalized")
    w_inside, j_inside = oracle_weights(b, gt)
    w_given, j_given = oracle_weights(b, gt, normalized_weights=w_n)
    assert j_given == j_inside and np.array_equal(w_given, w_inside)
    # the normalised mode ignores them: nothing inside the simplex comes from the box
    assert oracle_weights(Belief(h), gt, normalized_weights=np.full(8, 0.125))[1] == pytest.approx(
        oracle_weights(Belief(h), gt)[1]
    )


@pytest.mark.parametrize(
    "bad",
    [np.full(7, 1 / 7), np.full(8, 0.5), np.r_[np.full(7, 1 / 6), -1 / 6], np.full(8, np.nan)],
)
def test_bad_normalised_weights_are_a_one_line_error(bad):
    h, gt = soft_blobs(12)
    with pytest.raises(
        WeightError, match=r"normalized_weights must be 8 finite weights >= 0 summing to 1"
    ) as err:
        oracle_weights(Belief(h, mode="unnormalized"), gt, normalized_weights=bad)
    assert "\n" not in str(err.value)


def test_the_cached_box_bound_takes_the_cached_normalised_weights(cache_path):
    h, gt = soft_blobs(12)
    unnorm = cached_upper_bounds(Belief(h, mode="unnormalized"), gt)
    direct = upper_bounds(Belief(h, mode="unnormalized"), gt)
    assert {k: unnorm[k] for k in direct} == pytest.approx(direct, abs=0)
    # the normalised entry was written on the way, with its weights, and is served as it is
    folder = UPPER_BOUNDS_CACHE.path("x").parent
    entries = [json.loads(p.read_text()) for p in folder.glob("*.json")]
    w_n, j_n = oracle_weights(Belief(h), gt)
    match = [e for e in entries if e["oracle_weights"] == j_n and len(e["weights"]) == 8]
    assert match and np.array_equal(np.asarray(match[0]["weights"]), w_n)
    norm = cached_upper_bounds(Belief(h), gt)
    assert norm["oracle_weights"] == j_n and norm["seconds"] == match[0]["seconds"]
    assert unnorm["oracle_weights"] >= j_n
