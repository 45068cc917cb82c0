"""The least-change weight update: known answers, a reference QP, and its guarantees on runs."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize

from core import Belief, IdealProbe, PartialTruth, explore, make_strategy, update_weights
from core.least_change import LeastChangeStatus, least_change_weights, partial_jaccard


def test_partial_jaccard_by_hand():
    # projected [1, 1, 0, 0] vs observed [1, 0, 1, 0]: |P n O| = 1, |P u O| = 3
    assert partial_jaccard([0.9, 0.6, 0.2, 0.1], [1, 0, 1, 0]) == pytest.approx(1 / 3)
    assert partial_jaccard([0.1, 0.2], [0, 0]) == 1.0  # nothing occupied, nothing projected


@pytest.mark.parametrize("mode", ["normalized", "unnormalized"])
def test_weights_that_already_explain_everything_do_not_move(mode):
    s = np.array([[1.0, 1.0, 0.0], [0.0, 0.2, 0.0], [0.0, 0.0, 1.0]])  # 3 voxels x 3 hyps
    w0 = np.array([0.5, 0.3, 0.2])
    res = least_change_weights(s, [1.0, 0.0, 0.0], w0, mode=mode)
    assert res.status == LeastChangeStatus.UNCHANGED
    np.testing.assert_array_equal(res.weights, w0)


def test_two_hypotheses_hand_solved():
    # one voxel observed occupied; S = (1, 0): c = w1 must reach 0.5 + m; least change from
    # (0.3, 0.7) on the simplex moves along (1, -1): w = (0.52, 0.48)
    res = least_change_weights([[1.0, 0.0]], [1.0], [0.3, 0.7], mode="normalized", margin=0.02)
    np.testing.assert_allclose(res.weights, [0.52, 0.48], atol=1e-6)
    # unnormalised: only w1 has to move, to 0.52; w2 stays
    res = least_change_weights([[1.0, 0.0]], [1.0], [0.3, 0.7], mode="unnormalized", margin=0.02)
    np.testing.assert_allclose(res.weights, [0.52, 0.7], atol=1e-6)


@pytest.mark.parametrize("mode", ["normalized", "unnormalized"])
def test_matches_a_reference_qp(mode):
    rng = np.random.default_rng(4)
    n, m = 8, 12
    s = rng.random((m, n))
    truth_w = rng.dirichlet(np.ones(n)) if mode == "normalized" else rng.random(n) * 0.3
    observed = (s @ truth_w >= 0.5).astype(float)
    w0 = np.full(n, 1 / n)
    res = least_change_weights(s, observed, w0, mode=mode, margin=0.01)
    if res.status != LeastChangeStatus.EXPLAINED:
        pytest.skip("random case not feasible")
    sign = np.where(observed >= 0.5, 1.0, -1.0)
    cons = [{"type": "ineq", "fun": lambda w: sign * (s @ w - 0.5) - 0.01}]
    if mode == "normalized":
        cons.append({"type": "eq", "fun": lambda w: w.sum() - 1.0})
    ref = minimize(
        lambda w: np.sum((w - w0) ** 2), w0, method="SLSQP", bounds=[(0, 1)] * n,
        constraints=cons, options={"ftol": 1e-12, "maxiter": 500},
    )  # fmt: skip
    np.testing.assert_allclose(res.weights, ref.x, atol=1e-5)


def n_explained(c_obs, observed):
    return int(np.count_nonzero((np.asarray(c_obs) >= 0.5) == (np.asarray(observed) >= 0.5)))


def test_contradictions_never_explain_fewer_observed_voxels():
    rng = np.random.default_rng(0)
    for trial in range(10):
        s = (rng.random((60, 20)) < 0.5) * 0.9 + 0.05
        observed = (rng.random(60) < 0.5).astype(float)
        w0 = rng.dirichlet(np.ones(20))
        for mode in ("normalized", "unnormalized"):
            res = least_change_weights(s, observed, w0, mode=mode)
            assert res.explained_after >= res.explained_before, (trial, mode)
            assert res.explained_before == n_explained(s @ w0, observed)
            assert res.explained_after == n_explained(s @ res.weights, observed)
            if res.status != LeastChangeStatus.KEPT:
                assert res.explained_after > res.explained_before
            assert partial_jaccard(s @ res.weights, observed) == pytest.approx(res.jaccard_after)
            if mode == "normalized":
                assert res.weights.sum() == pytest.approx(1.0)
            assert res.weights.min() >= 0 and res.weights.max() <= 1


@pytest.mark.parametrize("mode", ["normalized", "unnormalized"])
def test_a_correctable_contradiction_is_corrected_beside_an_unexplainable_contact(mode):
    # 4 hypotheses on 6 voxels along a line: voxels 0-3 path (observed free), 4 the contact
    # (observed occupied) that no hypothesis has, 5 unobserved. Hypotheses 0-2 fill voxels 2-3
    # (a bulge the path showed empty), hypothesis 3 does not. The hard partial-truth Jaccard
    # is 0 for every weight vector (no weights put c >= 0.5 on the contact voxel), so a guard
    # on it kept the uniform weights; counting explained voxels moves weight to hypothesis 3.
    s = np.zeros((5, 4))
    s[2:4, :3] = 1.0  # voxels 2, 3 filled by hypotheses 0, 1, 2
    observed = np.array([0.0, 0.0, 0.0, 0.0, 1.0])
    w0 = np.full(4, 0.25)
    res = least_change_weights(s, observed, w0, mode=mode)
    assert res.jaccard_before == 0.0 and res.jaccard_after == 0.0
    assert res.explained_before == 2 and res.explained_after == 4  # voxels 0, 1; then 0-3
    assert res.status == LeastChangeStatus.RELAXED
    c = s @ res.weights
    assert c[2] <= 0.5 - 0.02 + 1e-9 and c[3] <= 0.5 - 0.02 + 1e-9
    # hand-solved least change: normalised, c(2) = 3 w_b <= 0.48 with w_b the common weight of
    # hypotheses 0-2 (symmetric), w_3 = 1 - 3 w_b: w_b = 0.16, w_3 = 0.52; unnormalised, only
    # the three bulging weights move, to 0.16 each, and w_3 stays 0.25
    expected = [0.16, 0.16, 0.16, 0.52] if mode == "normalized" else [0.16, 0.16, 0.16, 0.25]
    np.testing.assert_allclose(res.weights, expected, atol=1e-6)


@pytest.mark.parametrize("mode", ["normalized", "unnormalized"])
@pytest.mark.parametrize("step", [1.0, 0.6])
def test_on_real_runs_no_update_explains_fewer_voxels_or_moves_without_evidence(
    mode, step, shared_objects
):
    # outside-made objects (two YCB scans) and three bundled ones, ideal probe, least-change
    from core import load_mesh, load_object, prepare

    objects = [
        load_mesh(shared_objects / "025_mug.obj"),
        load_mesh(shared_objects / "011_banana.obj"),
        load_object("can"),
        load_object("horseshoe"),
        load_object("mug"),
    ]
    for obj in objects:
        prep = prepare(obj, resolution=20, n=20, seed=0)
        belief = Belief(prep.hypotheses, mode=mode)
        seen = []

        def check(record, ex, seen=seen):
            seen.append(ex.belief.weights.copy())

        ex = explore(
            belief, prep.ground_truth, IdealProbe(prep.ground_truth), make_strategy("variance"),
            touches=5, seed=0, step_size=step, update="least-change", on_touch=check,
        )  # fmt: skip
        # replay the updates: each one from the weights before, on the truth after
        truth = PartialTruth(belief.shape)
        weights = belief.weights
        for record, w_after in zip(ex.records, seen, strict=True):
            truth.add(record.observation)
            s_obs = belief.flat_hypotheses[:, truth.indices].astype(np.float64).T
            e_before = n_explained(s_obs @ weights, truth.values)
            e_after = n_explained(s_obs @ w_after, truth.values)
            if step == 1.0:
                assert e_after >= e_before, (obj.name, record.touch)
            explained = ((s_obs @ weights) >= 0.5) == (truth.values >= 0.5)
            if explained.all():
                np.testing.assert_array_equal(w_after, weights)
            weights = w_after


def test_update_weights_least_change_keeps_an_explaining_belief():
    h = np.zeros((3, 4, 4, 4), np.float32)
    h[0, :2] = 1.0
    h[1, :3] = 1.0
    h[2, :1] = 1.0
    b = Belief(h, mode="normalized")
    truth = PartialTruth(b.shape)
    from core import Observation, Outcome

    truth.add(Observation(np.array([[3, 0, 0]]), np.array([0, 0, 0]), Outcome.CONTACT))
    assert b.combined()[0, 0, 0] >= 0.5 and b.combined()[3, 0, 0] < 0.5
    new = update_weights(b, truth, method="least-change")
    np.testing.assert_array_equal(new.weights, b.weights)
