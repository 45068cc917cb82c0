"""The oracle bound's solver (core.oracle) against the straightforward annealed SLSQP."""

from __future__ import annotations

import numpy as np
import pytest

from core.belief import Belief
from core.metrics import jaccard, oracle_weights
from core.optimise import DEFAULT_ANNEAL, Anneal, optimise_weights
from core.oracle import EXACT, anneal_starts


def soft_blobs(seed: int, n: int = 12, r: int = 14) -> tuple[np.ndarray, np.ndarray]:
    """``n`` soft spheres (N, r, r, r) and a ground-truth sphere near their middle."""
    rng = np.random.default_rng(seed)
    ax = np.arange(r) + 0.5
    x, y, z = np.meshgrid(ax, ax, ax, indexing="ij")
    c = rng.uniform(r / 3, 2 * r / 3, size=(n, 3))
    rad = rng.uniform(2, r / 3, size=n)
    d = np.sqrt(sum((g - c[:, i, None, None, None]) ** 2 for i, g in enumerate((x, y, z))))
    h = (1.0 / (1.0 + np.exp(2.0 * (d - rad[:, None, None, None])))).astype(np.float32)
    gt = np.sqrt((x - r / 2) ** 2 + (y - r / 2) ** 2 + (z - r / 2 - 1) ** 2) < r / 4
    return h, gt


def columns(b: Belief, gt: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    flat = b.flat_hypotheses
    g = gt.reshape(-1)
    trivial = (flat.max(axis=0) == 0.0) & ~g
    cols = np.flatnonzero(~trivial)
    return flat[:, cols].astype(np.float64), g[cols].astype(np.float64), int(trivial.sum())


@pytest.mark.parametrize("mode", ["normalized", "unnormalized"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_each_start_ends_where_the_reference_solver_ends(mode, seed):
    h, gt = soft_blobs(seed)
    b = Belief(h, mode=mode)
    s, o, empty = columns(b, gt)
    rng = np.random.default_rng(seed)
    starts = [b.weights, rng.dirichlet(np.ones(b.n)) if mode == "normalized" else rng.random(b.n)]
    fast = anneal_starts(starts, s, o, mode, empty_const=empty, economies=EXACT)
    for w0, w in zip(starts, fast, strict=True):
        ref = optimise_weights(w0, s, o, mode, empty_const=empty)
        np.testing.assert_allclose(w, ref, atol=1e-6)
        shape = (w @ b.flat_hypotheses).reshape(gt.shape) >= 0.5
        assert jaccard(shape, gt) == jaccard((ref @ b.flat_hypotheses).reshape(gt.shape) >= 0.5, gt)


def test_saturated_columns_are_exact_constants():
    # at a steepness where most columns are clipped, one stage from the same weights is the
    # reference's stage to rounding: the dropped columns changed nothing
    h, gt = soft_blobs(3)
    b = Belief(h)
    s, o, empty = columns(b, gt)
    w0 = optimise_weights(b.weights, s, o, "normalized", empty_const=empty,
                          anneal=Anneal(stages=20, k_start=10, k_end=2000))  # fmt: skip
    steep = Anneal(stages=1, k_start=5000, k_end=5000)
    ref = optimise_weights(w0, s, o, "normalized", empty_const=empty, anneal=steep)
    (fast,) = anneal_starts([w0], s, o, "normalized", empty_const=empty, anneal=steep,
                            economies=EXACT)  # fmt: skip
    np.testing.assert_allclose(fast, ref, atol=1e-9)


def test_starts_that_meet_share_one_path():
    h, gt = soft_blobs(4)
    b = Belief(h)
    s, o, empty = columns(b, gt)
    same = [b.weights, b.weights.copy()]
    calls = []
    import core.oracle as oracle

    real = oracle._stage

    def counting(w, *a, **k):
        calls.append(1)
        return real(w, *a, **k)

    oracle._stage = counting
    try:
        a, c = anneal_starts(same, s, o, "normalized", empty_const=empty, economies=EXACT)
    finally:
        oracle._stage = real
    np.testing.assert_array_equal(a, c)
    # two starts, 40 stages: both run the first stage, then only one path goes on
    assert len(calls) == DEFAULT_ANNEAL.stages + 1


def test_a_one_hot_start_at_a_normalized_vertex_stays():
    # its weight 1 is at the bound and every other weight must be 0: nothing can move
    h, gt = soft_blobs(5)
    b = Belief(h)
    s, o, empty = columns(b, gt)
    start = np.eye(b.n)[2]
    (w,) = anneal_starts([start], s, o, "normalized", empty_const=empty, economies=EXACT)
    np.testing.assert_array_equal(w, start)
    ref = optimise_weights(start, s, o, "normalized", empty_const=empty)
    np.testing.assert_allclose(w, ref, atol=1e-9)


@pytest.mark.parametrize("mode", ["normalized", "unnormalized"])
def test_the_bound_is_the_reference_bound(mode):
    h, gt = soft_blobs(6, n=16)
    b = Belief(h, mode=mode)
    wf, jf = oracle_weights(b, gt, solver="exact")
    wr, jr = oracle_weights(b, gt, solver="reference")
    assert jf == pytest.approx(jr, abs=1e-12)
    np.testing.assert_allclose(wf, wr, atol=1e-5)


def test_an_unknown_solver_is_a_config_error():
    from core.errors import ConfigError

    h, gt = soft_blobs(0)
    with pytest.raises(ConfigError, match="oracle solver 'fastest' is unknown"):
        oracle_weights(Belief(h), gt, solver="fastest")


@pytest.mark.parametrize("mode", ["normalized", "unnormalized"])
def test_a_stage_near_the_boundary_ends_where_the_exact_stage_ends(mode):
    # near_margin 0: a solve sees only the columns inside the unclipped band at its start;
    # columns that enter the band are added and the solve repeated, so the stage ends on the
    # full objective's value (to 1e-7), and at least one stage here needed the repeat
    import core.oracle as oracle
    from core.optimise import value_and_grad

    resolved = 0
    real = oracle._slsqp
    calls: list[int] = []

    def counting(*a, **k):
        calls.append(1)
        return real(*a, **k)

    oracle._slsqp = counting
    try:
        for seed in range(4):
            h, gt = soft_blobs(seed)
            b = Belief(h, mode=mode)
            s, o, empty = columns(b, gt)
            w0 = optimise_weights(b.weights, s, o, mode, empty_const=empty,
                                  anneal=Anneal(stages=6, k_start=10, k_end=200))  # fmt: skip
            cols = oracle._Columns(s, o, empty)
            for k in (300.0, 2000.0):
                calls.clear()
                near = oracle.Economies(merge_tol=0.0, near_margin=0.0)
                w_near = oracle._stage(w0, cols, k, mode, 100, near)
                n_near = len(calls)
                calls.clear()
                w_exact = oracle._stage(w0, cols, k, mode, 100, oracle.EXACT)
                resolved += n_near > len(calls)
                v_near = value_and_grad(w_near, s, o, k, empty_const=empty)[0]
                v_exact = value_and_grad(w_exact, s, o, k, empty_const=empty)[0]
                assert v_near == pytest.approx(v_exact, abs=1e-7)
    finally:
        oracle._slsqp = real
    assert resolved >= 1


@pytest.mark.parametrize("mode", ["normalized", "unnormalized"])
@pytest.mark.parametrize("seed", [0, 1, 2, 7])
def test_the_fast_bound_is_the_reference_bound_within_1e_3(mode, seed):
    h, gt = soft_blobs(seed, n=16)
    b = Belief(h, mode=mode)
    _, jf = oracle_weights(b, gt)
    _, jr = oracle_weights(b, gt, solver="reference")
    assert jf == pytest.approx(jr, abs=1e-3)


def test_close_starts_share_one_path_exact_ones_do_not():
    # two starts 1e-9 apart: the fast economies merge them after the first stage, the exact
    # ones only when their weights are identical
    import core.oracle as oracle

    h, gt = soft_blobs(4)
    b = Belief(h)
    s, o, empty = columns(b, gt)
    w1 = b.weights.copy()
    w1[0] += 1e-9
    w1[1] -= 1e-9
    for economies, stages in ((oracle.FAST, DEFAULT_ANNEAL.stages + 1),
                              (oracle.EXACT, 2 * DEFAULT_ANNEAL.stages)):  # fmt: skip
        calls = []
        real = oracle._stage

        def counting(w, *a, real=real, calls=calls, **k):
            calls.append(1)
            return real(w, *a, **k)

        oracle._stage = counting
        try:
            anneal_starts([b.weights, w1], s, o, "normalized", empty_const=empty,
                          economies=economies)  # fmt: skip
        finally:
            oracle._stage = real
        assert len(calls) == stages
