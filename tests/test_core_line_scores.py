"""The pruned line scores against scoring every line; the reach bound against the exact
reach; the cropped near-evidence transform against the whole-grid one."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import soft_spheres
from scipy import ndimage

from core import Belief, IdealProbe, Observation, Outcome, PartialTruth, make_strategy
from core.line_scores import line_scores, reach_bound, score_bounds, weighted_occupancy
from core.lines import (
    LineCache,
    expected_observation,
    line_masses,
    near_truth,
    packed_full,
    reach_probability,
)
from core.optimise import update_belief
from core.strategies import candidate_targets


def touched(mode: str, touches: int, seed: int = 1) -> tuple[Belief, PartialTruth]:
    """Soft spheres with random weights after ``touches`` variance-line touches."""
    h, gt = soft_spheres()
    w = np.random.default_rng(seed).dirichlet(np.ones(h.shape[0]))
    b = Belief(h, weights=w if mode == "normalized" else w * 3 / w.max() / 4, mode=mode)
    truth = PartialTruth(b.shape)
    probe = IdealProbe(gt)
    strategy = make_strategy("variance")
    rng = np.random.default_rng(0)
    for _ in range(touches):
        sel = strategy.select(b, truth, rng)
        truth.add(probe.touch(sel.target, sel.approach))
        b = update_belief(b, truth).belief
    return b, truth


@pytest.mark.parametrize("mode", ["normalized", "unnormalized"])
@pytest.mark.parametrize("touches", [0, 2, 5])
@pytest.mark.parametrize("aggregate", ["sum", "max"])
@pytest.mark.parametrize("first", [1, 4, 64])
def test_pruned_scores_equal_every_line_scored_where_they_can_win(mode, touches, aggregate, first):
    b, truth = touched(mode, touches)
    p, cand = candidate_targets(b, frozenset(), truth)
    pred = LineCache().predict(b, truth, p, cand)
    for u in (b.variance().reshape(-1), b.entropy().reshape(-1)):
        full = expected_observation(pred.reach, pred.lines, u, pred.known, aggregate)
        got = line_scores(b, pred.lines, u, pred.known, aggregate, first=first)
        if first < 64 and aggregate == "sum":
            assert 0 < np.isfinite(got).sum() < len(got)  # some lines were left out
        scored = np.isfinite(got)
        np.testing.assert_array_equal(got[scored], full[scored])  # the same arithmetic
        assert got.max() == full.max()
        # every line left out is below the best; every line that ties the best is scored
        assert np.all(full[~scored] < full.max())
        assert np.all(scored[full >= full.max() - 1e-12 * max(1.0, full.max())])


def test_reach_bound_is_above_the_exact_reach():
    b, truth = touched("normalized", 3)
    p, cand = candidate_targets(b, frozenset(), truth)
    pred = LineCache().predict(b, truth, p, cand)
    bound = reach_bound(weighted_occupancy(b, pred.known), pred.lines)
    assert np.all(pred.reach <= bound + 1e-12)
    u = np.where(pred.known >= 0, 0.0, b.variance().reshape(-1))
    exact = expected_observation(pred.reach, pred.lines, u, pred.known)
    assert np.all(score_bounds(weighted_occupancy(b, pred.known), pred.lines, u) >= exact)


def test_reach_bound_by_hand():
    # one row of 8 voxels: hypothesis 0 occupied from z = 2, 1 from z = 3, 2 nowhere
    h = np.zeros((3, 1, 1, 8), np.float32)
    h[0, 0, 0, 2:] = 1.0
    h[1, 0, 0, 3:] = 1.0
    b = Belief(h, weights=[0.5, 0.3, 0.2])
    from core.lines import candidate_lines

    lines = candidate_lines(
        np.ones((1, 1, 8), bool), np.array([7]), approaches=np.array([[0.0, 0.0, 1.0]])
    )
    occ = weighted_occupancy(b)
    np.testing.assert_allclose(occ, [0, 0, 0.5, 0.8, 0.8, 0.8, 0.8, 0.8], atol=1e-4)
    # 1 - the largest occupancy before each position: exact here (nested hypotheses)
    np.testing.assert_allclose(
        reach_bound(occ, lines)[0], [1, 1, 1, 0.5, 0.2, 0.2, 0.2, 0.2], atol=1e-4
    )
    exact = reach_probability(line_masses(b, lines))
    np.testing.assert_allclose(exact[0], [1, 1, 1, 0.5, 0.2, 0.2, 0.2, 0.2])
    # a known-free voxel at z = 2: hypothesis 0 is no contact there
    known = np.full(8, -1, np.int8)
    known[2] = 0
    assert weighted_occupancy(b, known)[2] == 0.0
    assert weighted_occupancy(b, known)[3] == pytest.approx(0.8, abs=1e-4)


def test_the_strategy_chooses_as_if_every_line_were_scored():
    b, truth = touched("normalized", 4)
    strategy = make_strategy("variance")
    sel = strategy.select(b, truth, np.random.default_rng(0))
    p, cand = candidate_targets(b, frozenset(), truth)
    lines = LineCache().lines(p, cand, stop=packed_full(b))
    pred = LineCache().predict(b, truth, p, cand)
    full = expected_observation(pred.reach, lines, b.variance().reshape(-1), pred.known)
    assert sel.score == full.max()
    assert sel.target.tolist() in pred.lines.targets[full == full.max()].tolist()


def whole_grid_near_truth(truth: PartialTruth, radius: float) -> np.ndarray:
    """The near evidence by one transform of the whole grid (the reference)."""
    state = truth.state
    out = state.copy()
    unseen = (state < 0).reshape(truth.shape)
    dist, idx = ndimage.distance_transform_edt(unseen, return_indices=True)
    near = unseen & (dist <= radius + 1e-9)
    nearest = np.ravel_multi_index(tuple(i[near] for i in idx), truth.shape)
    out[np.flatnonzero(near.reshape(-1))] = state[nearest]
    return out


def test_cropped_near_truth_equals_the_whole_grid_transform():
    rng = np.random.default_rng(0)
    for trial in range(60):
        shape = (24, 24, 24) if trial % 2 else (11, 17, 23)
        truth = PartialTruth(shape)
        for _ in range(int(rng.integers(1, 6))):
            a = rng.integers(0, np.array(shape), size=3)
            d = rng.normal(size=3)
            d /= np.linalg.norm(d)
            pts = np.round(a + np.arange(int(rng.integers(2, 20)))[:, None] * d)
            pts = np.unique(np.clip(pts, 0, np.array(shape) - 1).astype(np.int64), axis=0)
            truth.add(Observation(pts[:-1], pts[-1], Outcome.CONTACT))
        for radius in (0.0, 1.0, 2.5, 3.7):
            np.testing.assert_array_equal(
                near_truth(truth, radius), whole_grid_near_truth(truth, radius)
            )


@pytest.mark.parametrize("n", [1, 7, 8, 13, 100])
def test_occupancy_tables_by_their_definitions(n):
    """The packed bits, the all-occupied voxels and the weighted-occupancy columns, built
    from the hypothesis-major table, against their direct definitions on (V, N)."""
    from core.line_scores import _occupancy_columns
    from core.lines import occupancy_table, packed_occupancy

    rng = np.random.default_rng(n)
    h = rng.random((n, 6, 5, 4)).astype(np.float32)
    h[:, 0] = 1.0  # a slab every hypothesis fills
    h[:, 1] = 0.0  # one none fills
    h[:, 2, 0, 0] = 0.5  # exactly at the threshold: occupied
    b = Belief(h)
    vn = (h.reshape(n, -1) >= 0.5).T
    assert np.array_equal(occupancy_table(b), vn)
    assert np.array_equal(packed_occupancy(b), np.packbits(vn, axis=1, bitorder="little"))
    assert np.array_equal(packed_full(b), vn.all(axis=1))
    varying, full, table = _occupancy_columns(b)
    count = vn.sum(axis=1)
    assert np.array_equal(varying, np.flatnonzero((count > 0) & (count < n)))
    assert np.array_equal(full, np.flatnonzero(count == n))
    assert table.dtype == np.float32 and table.flags.c_contiguous
    assert np.array_equal(table, vn[varying].T.astype(np.float32))
    bits = packed_occupancy(b)  # hypothesis i's bit, read back
    i = rng.integers(n)
    assert np.array_equal((bits[:, i // 8] >> (i % 8)) & 1, vn[:, i].astype(np.uint8))
