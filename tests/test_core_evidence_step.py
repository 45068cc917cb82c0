"""The evidence step (``--evidence-step``): the tempered start of the least change, by hand;
zero is today's least change exactly; the update's guarantees hold."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from conftest import soft_spheres

from core import Belief, IdealProbe, Observation, Outcome, PartialTruth, explore, make_strategy
from core.errors import WeightError
from core.least_change import explained, tempered_weights
from core.optimise import update_belief


def test_tempered_weights_by_hand():
    # four hypotheses on three new voxels (occupied, free, free): hypothesis 0 right on all,
    # 1 wrong on one, 2 wrong on all, 3 right on all
    s_new = np.array([[1, 0, 0], [1, 1, 0], [0, 1, 1], [1, 0, 0]], float)
    observed = np.array([True, False, False])
    raw = 0.25 * np.exp(-2.0 * np.array([0.0, 1 / 3, 1.0, 0.0]))
    np.testing.assert_allclose(
        tempered_weights([0.25] * 4, s_new, observed, 2.0, "normalized"), raw / raw.sum()
    )
    np.testing.assert_allclose(
        tempered_weights([0.25] * 4, s_new, observed, 2.0, "unnormalized"), raw
    )
    np.testing.assert_array_equal(
        tempered_weights([0.25] * 4, s_new, observed, 0.0, "normalized"), [0.25] * 4
    )
    with pytest.raises(WeightError):
        tempered_weights([0.25] * 4, s_new, observed, -1.0, "normalized")
    with pytest.raises(WeightError):
        tempered_weights([0.25] * 3, s_new, observed, 1.0, "normalized")


def row_belief() -> Belief:
    """Three hypotheses on a 1 x 1 x 8 row: 0 occupied from z = 2, 1 from z = 3, 2 from z = 5."""
    h = np.zeros((3, 1, 1, 8), np.float32)
    h[0, 0, 0, 2:] = 1.0
    h[1, 0, 0, 3:] = 1.0
    h[2, 0, 0, 5:] = 1.0
    return Belief(h, weights=[0.4, 0.4, 0.2])


def test_a_confirming_touch_moves_weight_off_the_hypotheses_it_contradicts():
    # a touch along +z finds z = 0, 1 free and contact at z = 2: the combined shape (0.4 at
    # z = 2) is wrong there, hypotheses 1 and 2 are wrong on the contact voxel
    b = row_belief()
    truth = PartialTruth(b.shape)
    truth.add(Observation(np.array([[0, 0, 0], [0, 0, 1]]), np.array([0, 0, 2]), Outcome.CONTACT))
    new = np.flatnonzero(truth.state >= 0)
    plain = update_belief(b, truth)
    stepped = update_belief(b, truth, method="tempered", evidence_step=3.0, new_voxels=new)
    # least change from the old weights: w_0 up to 0.5 + margin 0.02, the others down alike
    np.testing.assert_allclose(plain.belief.weights, [0.52, 0.34, 0.14], atol=1e-9)
    # the tempered start (errors 0, 1/3, 1/3 on the three new voxels) explains the contact
    # already, so it is the result
    start = np.array([0.4, 0.4 * np.exp(-1.0), 0.2 * np.exp(-1.0)])
    start /= start.sum()
    w = stepped.belief.weights
    np.testing.assert_allclose(w, start)
    assert stepped.status == "explained" and plain.status == "explained"
    # a second, confirming touch: the plain update has nothing to do, the step moves weight
    # off hypothesis 2, which predicted free space where the contact was
    truth2 = truth.copy()
    truth2.add(Observation(np.zeros((0, 3), np.int64), np.array([0, 0, 3]), Outcome.CONTACT))
    fresh = np.flatnonzero((truth2.state >= 0) & ~(truth.state >= 0))
    assert update_belief(plain.belief, truth2).status == "unchanged"
    again = update_belief(
        stepped.belief, truth2, method="tempered", evidence_step=3.0, new_voxels=fresh
    )
    w2 = again.belief.weights
    expect = w * np.exp(-3.0 * np.array([0.0, 0.0, 1.0]))
    np.testing.assert_allclose(w2, expect / expect.sum())


@pytest.mark.parametrize("mode", ["normalized", "unnormalized"])
def test_zero_is_the_least_change_and_the_guarantees_hold(mode):
    h, gt = soft_spheres()
    w = np.random.default_rng(1).dirichlet(np.ones(h.shape[0]))
    b = Belief(h, weights=w if mode == "normalized" else w * 3 / w.max() / 4, mode=mode)
    probe = IdealProbe(gt)
    plain = explore(b, gt, probe, make_strategy("variance"), touches=5, seed=3)
    zero = explore(
        b, gt, probe, make_strategy("variance"), touches=5, seed=3, update="tempered",
        evidence_step=0.0,
    )  # fmt: skip
    for a, c in zip(plain.weights_history, zero.weights_history, strict=True):
        np.testing.assert_array_equal(a, c)
    stepped = explore(b, gt, probe, make_strategy("variance"), touches=5, seed=3, update="tempered")
    # never explains fewer observed voxels than the weights before it, at every touch
    truth = PartialTruth(b.shape)
    for rec, w_before, w_after in zip(
        stepped.records, stepped.weights_history[:-1], stepped.weights_history[1:], strict=True
    ):
        truth.add(rec.observation)
        s = b.flat_hypotheses[:, truth.indices].astype(np.float64)
        assert (
            explained(w_after @ s, truth.values).sum()
            >= explained(w_before @ s, truth.values).sum()
        )
    assert any(
        not np.array_equal(a, c)
        for a, c in zip(plain.weights_history, stepped.weights_history, strict=True)
    )
    # no evidence, no change
    empty = PartialTruth(b.shape)
    assert (
        update_belief(b, empty, evidence_step=1.0, new_voxels=[]).belief.weights.tolist()
        == b.weights.tolist()
    )


def test_the_evidence_step_needs_the_tempered_update():
    out = subprocess.run(
        [sys.executable, "-m", "core.cli", "run", "--object", "cup", "--update", "thesis",
         "--evidence-step", "2", "--out", "/nonexistent/never"],
        capture_output=True, text=True,
    )  # fmt: skip
    assert out.returncode == 2
    assert out.stderr.strip().splitlines() == [
        "tactile-glances run: error: --evidence-step 2 needs --update tempered"
    ]


def test_runs_with_an_evidence_step_are_their_own_group():
    from core.experiments.labels import base_strategy, evidence_step_of, score_of, strategy_label

    plain = strategy_label({"strategy": "variance", "score": "line", "update": "tempered"})
    stepped = strategy_label(
        {"strategy": "variance", "score": "line", "update": "tempered", "evidence_step": 2.0}
    )
    assert plain == "variance [line]"  # the update is a group key of its own
    assert stepped == "variance [line] {evidence-step 2}"
    assert base_strategy(stepped) == "variance" and score_of(stepped) == "line"
    assert evidence_step_of(stepped) == 2.0 and evidence_step_of(plain) == 1.0


def test_the_report_pairs_tempered_with_least_change():
    from dataclasses import dataclass

    from core.experiments.comparisons import paired_markdown

    @dataclass
    class G:
        probe: str
        weights: str
        step_size: float
        strategy: str
        update: str
        gains: dict

    keys = [("mug", s) for s in range(6)]
    lc = G("ideal", "normalized", 1.0, "variance [line]", "least-change", dict.fromkeys(keys, 0.1))
    tm = G("ideal", "normalized", 1.0, "variance [line]", "tempered",
           {k: 0.1 + 0.01 * (i + 1) for i, k in enumerate(keys)})  # fmt: skip
    lines = paired_markdown([lc, tm])
    row = [x for x in lines if x.startswith("| tempered - least-change")]
    assert len(row) == 1 and "| 6 | +0.035" in row[0]


def test_kept_means_the_old_weights_stay():
    # z = 0..3 free, contact at z = 4: z = 3 and z = 4 cannot both be explained (hypotheses 0
    # and 1 fill both), so 4 of the 5 voxels is the most; the old weights explain 4, and so
    # does the tempered start (errors 2/5, 1/5, 1/5), which no weights improve on: it is
    # taken as it is, the weights move, and the status says so (it once said "kept")
    b = row_belief()
    truth = PartialTruth(b.shape)
    path = np.array([[0, 0, 0], [0, 0, 1], [0, 0, 2], [0, 0, 3]])
    truth.add(Observation(path, np.array([0, 0, 4]), Outcome.CONTACT))
    new = np.flatnonzero(truth.state >= 0)
    u = update_belief(b, truth, method="tempered", evidence_step=1.0, new_voxels=new)
    start = np.array([0.4 * np.exp(-0.4), 0.4 * np.exp(-0.2), 0.2 * np.exp(-0.2)])
    np.testing.assert_allclose(u.belief.weights, start / start.sum())
    assert u.status == "relaxed"
    s = b.flat_hypotheses[:, truth.indices].astype(np.float64)
    assert explained(u.belief.weights @ s, truth.values).sum() == 4
    # along a tempered run, "kept" touches move no weight, and every other status is honest
    h, gt = soft_spheres()
    b = Belief(h, weights=np.random.default_rng(2).dirichlet(np.ones(h.shape[0])))
    ex = explore(
        b, gt, IdealProbe(gt), make_strategy("variance"), touches=8, seed=1, update="tempered"
    )
    for rec, w0, w1 in zip(
        ex.records, ex.weights_history[:-1], ex.weights_history[1:], strict=True
    ):
        assert (rec.update_status in ("kept", "unchanged")) == np.array_equal(w0, w1)
