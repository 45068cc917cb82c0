"""Soft Jaccard, its analytic gradient, the annealed SLSQP update, the look-ahead."""

import numpy as np
import pytest

from core import (
    Belief,
    ConfigError,
    Observation,
    PartialTruth,
    soft_jaccard,
    soft_jaccard_grad,
    update_weights,
)
from core.lookahead import LookaheadProblem, lookahead_weights, project_simplex
from core.optimise import Anneal, optimise_weights


def problem(seed=0, n=12, m=60):
    rng = np.random.default_rng(seed)
    s = rng.random((n, m))
    o = (rng.random(m) < 0.4).astype(float)
    w = rng.uniform(0.05, 0.3, n)
    return w, s, o


def test_soft_jaccard_by_hand():
    # one hypothesis, two voxels: c = 1 (observed 1) and c = 0 (observed 0)
    s = np.array([[1.0, 0.0]])
    o = np.array([1.0, 0.0])
    k = 10.0
    r1, r0 = 1 / (1 + np.exp(-5.0)), 1 / (1 + np.exp(5.0))
    assert soft_jaccard([1.0], s, o, k) == pytest.approx(r1 / (1 + r0))


@pytest.mark.parametrize("k", [10.0, 80.0, 600.0])
@pytest.mark.parametrize("seed", [0, 1])
def test_gradient_matches_finite_differences(k, seed):
    w, s, o = problem(seed)
    if k > 100:  # keep c near 0.5 so the sigmoid is not saturated
        w = w / (w @ s).mean() * 0.5
    g = soft_jaccard_grad(w, s, o, k)
    eps = 1e-6
    fd = np.array(
        [
            (soft_jaccard(w + eps * e, s, o, k) - soft_jaccard(w - eps * e, s, o, k)) / (2 * eps)
            for e in np.eye(w.size)
        ]
    )
    assert np.abs(g).max() > 1e-6
    assert np.allclose(g, fd, rtol=1e-4, atol=1e-7 * max(1.0, np.abs(fd).max()))


def belief_and_truth(mode):
    rng = np.random.default_rng(3)
    h = (rng.random((10, 6, 6, 6)) < 0.5).astype(np.float32) * rng.uniform(0.6, 1.0, (10, 1, 1, 1))
    h = h.astype(np.float32)
    b = Belief(h, mode=mode)
    t = PartialTruth(b.shape)
    vox = np.argwhere(np.ones((6, 6, 6), bool))[rng.choice(216, 40, replace=False)]
    truth = h[2].reshape(-1)[np.ravel_multi_index(tuple(vox.T), (6, 6, 6))] >= 0.5
    t.add(Observation(vox[~truth], None, "miss"))
    for v in vox[truth]:
        t.add(Observation(np.zeros((0, 3)), v, "contact"))
    return b, t


def test_normalized_weights_keep_sum_one_and_bounds():
    b, t = belief_and_truth("normalized")
    new = update_weights(b, t)
    assert new.weights.sum() == pytest.approx(1.0, abs=1e-9)
    assert new.weights.min() >= 0.0 and new.weights.max() <= 1.0
    s = b.flat_hypotheses[:, t.indices].astype(float)
    # the update improves the (hard-ish) soft Jaccard over the start
    assert soft_jaccard(new.weights, s, t.values, 7500.0) > soft_jaccard(
        b.weights, s, t.values, 7500.0
    )


def test_unnormalized_weights_in_bounds_and_step_size_blend():
    b, t = belief_and_truth("unnormalized")
    full = update_weights(b, t, step_size=1.0)
    assert full.weights.min() >= 0.0 and full.weights.max() <= 1.0
    half = update_weights(b, t, step_size=0.4)
    assert np.allclose(half.weights, b.weights + 0.4 * (full.weights - b.weights))


def test_empty_truth_leaves_weights_and_bad_step_size():
    b, _ = belief_and_truth("normalized")
    t = PartialTruth(b.shape)
    assert np.array_equal(update_weights(b, t).weights, b.weights)
    # only empty voxels: no information (soft Jaccard identically 0)
    t.add(Observation(np.array([[0, 0, 0]]), None, "miss"))
    assert np.array_equal(update_weights(b, t).weights, b.weights)
    for bad in (0.0, 1.5, -0.2):
        with pytest.raises(ConfigError, match=str(bad)):
            update_weights(b, t, step_size=bad)


def test_analytic_and_finite_difference_slsqp_agree():
    w, s, o = problem(4, n=8, m=40)
    w = np.full(8, 1 / 8)
    a = optimise_weights(w, s, o, "normalized", anneal=Anneal(stages=6))
    f = optimise_weights(
        w, s, o, "normalized", anneal=Anneal(stages=6), gradient="finite-difference"
    )
    assert soft_jaccard(a, s, o, 7500.0) >= soft_jaccard(f, s, o, 7500.0) - 1e-3


def test_project_simplex():
    rng = np.random.default_rng(0)
    v = rng.normal(size=(50, 7))
    p = project_simplex(v)
    assert np.allclose(p.sum(axis=1), 1.0) and p.min() >= 0
    # optimality: the projection is closer than random simplex points
    q = rng.dirichlet(np.ones(7), size=(50, 200))
    assert np.all(
        np.linalg.norm(v - p, axis=1)[:, None] <= np.linalg.norm(v[:, None] - q, axis=2) + 1e-12
    )


@pytest.mark.parametrize("mode", ["normalized", "unnormalized"])
def test_lookahead_rows_are_independent_and_feasible(mode):
    w, s, o = problem(5, n=10, m=30)
    w = np.full(10, 0.1)
    rng = np.random.default_rng(1)
    c, L = 5, 6
    s_extra = rng.random((c, L, 10))
    o_extra = (rng.random((c, L)) < 0.5).astype(float)
    valid = rng.random((c, L)) < 0.8
    keep = rng.random((c, 30)) < 0.9
    prob = LookaheadProblem(
        s_shared=s, o_shared=o, keep=keep, s_extra=s_extra, o_extra=o_extra, valid=valid
    )
    wb = lookahead_weights(w, prob, mode, anneal=Anneal(stages=8), iters=3)
    for i in range(c):
        one = LookaheadProblem(
            s_shared=s,
            o_shared=o,
            keep=keep[i : i + 1],
            s_extra=s_extra[i : i + 1],
            o_extra=o_extra[i : i + 1],
            valid=valid[i : i + 1],
        )
        assert np.allclose(
            lookahead_weights(w, one, mode, anneal=Anneal(stages=8), iters=3)[0], wb[i], atol=1e-12
        )
    assert wb.min() >= 0 and wb.max() <= 1
    if mode == "normalized":
        assert np.allclose(wb.sum(axis=1), 1.0)
    # the look-ahead raises each scenario's soft Jaccard
    j0, _ = prob.value_and_grad(np.repeat(w[None], c, 0), 7500.0)
    j1, _ = prob.value_and_grad(wb, 7500.0)
    assert np.all(j1 >= j0 - 1e-12)
    # the batched objective equals the plain one on the merged observation
    i = 0
    cols = np.concatenate([s[:, keep[i]], s_extra[i][valid[i]].T], axis=1)
    vals = np.concatenate([o[keep[i]], o_extra[i][valid[i]]])
    j, g = prob.value_and_grad(wb[i : i + 1].repeat(c, 0), 50.0)
    assert j[i] == pytest.approx(soft_jaccard(wb[i], cols, vals, 50.0))
    assert np.allclose(g[i], soft_jaccard_grad(wb[i], cols, vals, 50.0))
