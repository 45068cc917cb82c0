"""The exploration loop end to end with the ideal probe, and the metrics."""

import json

import numpy as np
import pytest
from conftest import soft_blobs, voxel_centres

from core import (
    Belief,
    ConfigError,
    GridError,
    GroundTruthError,
    IdealProbe,
    Observation,
    Outcome,
    Probe,
    best_single,
    explore,
    jaccard,
    make_strategy,
    oracle_weights,
    upper_bounds,
)
from core.observation import ProbeWrapper
from core.optimise import Anneal

R = 16


def box(lo, hi):
    g = voxel_centres(R)
    return np.all((g >= lo) & (g < hi), axis=-1)


def truth_among_distractors(n=16, seed=3):
    """Ground truth = a box; one hypothesis equals it, the others are shifted /
    resized boxes and spheres. Returns (hypotheses, ground truth, true index)."""
    rng = np.random.default_rng(seed)
    lo, hi = np.array([4, 5, 3]), np.array([12, 11, 10])
    gt = box(lo, hi)
    hyps = [gt.astype(np.float32)]
    for i in range(n - 1):
        if i % 3:
            h = box(lo + rng.integers(-2, 3, 3), hi + rng.integers(-2, 3, 3))
        else:
            h = np.linalg.norm(
                voxel_centres(R) - (8 + rng.normal(0, 1, 3)), axis=-1
            ) <= rng.uniform(3, 5)
        hyps.append(h.astype(np.float32))
    perm = rng.permutation(n)
    return np.array(hyps)[perm], gt, int(np.argmax(perm == 0))


@pytest.mark.parametrize("mode", ["normalized", "unnormalized"])
def test_entropy_touches_find_the_true_hypothesis(mode):
    # the thesis update concentrates the weights on the hypothesis that explains the touches
    h, gt, true_i = truth_among_distractors()
    b = Belief(h, mode=mode)
    ex = explore(
        b, gt, IdealProbe(gt), make_strategy("entropy"), touches=10, seed=0, update="thesis"
    )
    assert len(ex.records) == 10 and len(ex.jaccard) == 11 and len(ex.global_entropy) == 11
    assert ex.jaccard[0] < 0.9
    assert ex.jaccard[-1] > ex.jaccard[0] + 0.15
    w = ex.belief.weights
    assert w[true_i] == pytest.approx(w.max())
    if mode == "normalized":
        assert w[true_i] > 0.5 and ex.jaccard[-1] == pytest.approx(1.0)
    else:  # independent weights: the true one goes to 1, a few others may stay on
        assert w[true_i] > 0.9 and np.sum(w > 0.5) <= 3
    assert ex.global_entropy[-1] < ex.global_entropy[0]


@pytest.mark.parametrize("mode", ["normalized", "unnormalized"])
def test_least_change_touches_raise_the_jaccard_and_favour_the_true_hypothesis(mode):
    # the least-change update moves the weights only as far as each touch requires: the
    # true hypothesis ends with the largest weight and the shape improves, but the
    # weights need not collapse onto it
    h, gt, true_i = truth_among_distractors()
    b = Belief(h, mode=mode)
    ex = explore(
        b, gt, IdealProbe(gt), make_strategy("entropy"), touches=10, seed=0,
        update="least-change",
    )  # fmt: skip
    assert ex.jaccard[-1] > ex.jaccard[0] + 0.15
    w = ex.belief.weights
    assert w[true_i] == pytest.approx(w.max())
    assert sum(ex.outcomes.values()) == 10


def test_records_fields_and_determinism():
    h, gt, _ = truth_among_distractors(n=10)
    b = Belief(h)
    seen = []
    runs = [
        explore(
            b,
            gt,
            IdealProbe(gt),
            make_strategy("random"),
            touches=4,
            seed=11,
            on_touch=lambda r, e: seen.append(r.touch),
        )
        for _ in range(2)
    ]
    assert seen == [1, 2, 3, 4, 1, 2, 3, 4]
    skip = {"select_s", "probe_s", "update_s", "observation", "extras"}
    for r1, r2 in zip(runs[0].records, runs[1].records, strict=True):
        d1, d2 = r1.to_dict(), r2.to_dict()
        same = [k for k in d1 if k not in skip]
        assert json.dumps([d1[k] for k in same]) == json.dumps([d2[k] for k in same])
    r = runs[0].records[0]
    assert r.touch == 1 and r.strategy == "random" and r.probe == "ideal" and r.outcome == "contact"
    assert (
        len(r.target) == 3
        and len(r.approach) == 3
        and len(r.start) == 3
        and len(r.contact_voxel) == 3
    )
    assert r.n_path_voxels == r.observation.n_path_voxels and r.retries == 0 and r.conflicts == 0
    assert r.select_s >= 0 and r.probe_s >= 0 and r.update_s >= 0
    assert np.array_equal(runs[0].belief.weights, runs[1].belief.weights)
    # a different seed gives a different random run
    other = explore(b, gt, IdealProbe(gt), make_strategy("random"), touches=4, seed=12)
    assert [x.target for x in other.records] != [x.target for x in runs[0].records]


class UnreachableFirst(Probe):
    """A probe that refuses its first two touches (as a physical arm might)."""

    name = "flaky"

    def __init__(self, gt):
        self.inner = IdealProbe(gt)
        self.calls = 0

    def touch(self, target, approach, start):
        self.calls += 1
        if self.calls <= 2:
            return Observation(np.zeros((0, 3)), None, "unreachable")
        return self.inner.touch(target, approach, start)


def test_unreachable_targets_are_excluded_and_retried():
    h, gt, _ = truth_among_distractors(n=8)
    b = Belief(h)
    ex = explore(b, gt, UnreachableFirst(gt), make_strategy("entropy"), touches=2, seed=0)
    assert ex.records[0].retries == 2 and ex.records[0].outcome == "contact"
    first = explore(b, gt, IdealProbe(gt), make_strategy("entropy"), touches=1, seed=0)
    assert ex.records[0].target != first.records[0].target  # the refused targets were excluded
    # with no retries left the unreachable outcome is recorded and the run goes on
    ex2 = explore(
        b, gt, UnreachableFirst(gt), make_strategy("entropy"), touches=3, seed=0, max_retries=0
    )
    assert [r.outcome for r in ex2.records] == ["unreachable", "unreachable", "contact"]
    assert ex2.outcomes == {"unreachable": 2, "contact": 1}
    assert ex2.records[0].update_s == 0.0 and ex2.jaccard[1] == ex2.jaccard[0]


class NeighbourContact(Probe):
    """A probe whose contact lands beside the target, as a 5 mm fingertip may: the
    target itself never enters the partial truth."""

    name = "offset"

    def __init__(self, gt):
        self.inner = IdealProbe(gt)

    def touch(self, target, approach, start):
        obs = self.inner.touch(target, approach, start)
        if obs.contact_voxel is not None:
            obs.contact_voxel = obs.contact_voxel + np.array([0, 0, 1])
        return obs


def test_targets_of_earlier_touches_are_not_chosen_again():
    h, gt, _ = truth_among_distractors(n=8)
    b = Belief(h)
    # unreachable with no retries: the refused targets must not come back next touch
    ex = explore(
        b, gt, UnreachableFirst(gt), make_strategy("entropy"), touches=3, seed=0, max_retries=0
    )
    targets = [tuple(r.target) for r in ex.records]
    assert len(set(targets)) == 3, targets
    # contact beside the target: the strategy still moves on
    ex = explore(b, gt, NeighbourContact(gt), make_strategy("variance"), touches=5, seed=0)
    targets = [tuple(r.target) for r in ex.records]
    assert len(set(targets)) == 5, targets


def test_a_run_longer_than_the_surface_it_can_touch_goes_on_with_touched_targets():
    # a 2-voxel cube: random lines find at most its 8 voxels as new targets; the 9th touch
    # stopped the run with "no line ... hit the ground truth" and lost every touch before it
    gt = np.zeros((6, 6, 6), bool)
    gt[2:4, 2:4, 2:4] = True
    b = Belief(np.array([gt, np.roll(gt, 1, axis=0)], dtype=np.float32))
    ex = explore(b, gt, IdealProbe(gt), make_strategy("random"), touches=20, seed=0)
    assert len(ex.records) == 20
    targets = {tuple(r.target) for r in ex.records}
    assert len(targets) <= 8 and all(gt[t] for t in targets)


class NoApproachFromBelow(Probe):
    """An ideal probe with a physical probe's pre-check: no approach pointing up (+z),
    as a pre-approach point under the table would need."""

    name = "table"

    def __init__(self, gt):
        self.inner = IdealProbe(gt)
        self.touched = []

    def feasible(self, targets, approaches):
        return np.asarray(approaches)[:, 2] <= 0.2

    def touch(self, target, approach, start):
        self.touched.append(np.asarray(approach))
        return self.inner.touch(target, approach, start)


def test_probe_pre_check_rules_out_candidates_before_selection():
    h, gt, _ = truth_among_distractors(n=8)
    b = Belief(h)
    probe = NoApproachFromBelow(gt)
    ex = explore(b, gt, probe, make_strategy("variance"), touches=6, seed=0)
    assert all(a[2] <= 0.2 for a in probe.touched)
    assert all(r.extras["infeasible_candidates"] > 0 for r in ex.records)
    # without the pre-check the same strategy does approach from below
    plain = explore(b, gt, IdealProbe(gt), make_strategy("variance"), touches=6, seed=0)
    assert any(r.approach[2] > 0.2 for r in plain.records)
    assert plain.records[0].extras.get("infeasible_candidates", 0) == 0  # nothing ruled out


class Passing(ProbeWrapper):
    """A wrapper that changes nothing."""

    def touch(self, target, approach, start):
        return self.probe.touch(target, approach, start)


class Counting(IdealProbe):
    """The ideal probe (no table: every line feasible), counting its pre-check's calls;
    ``claims``: what it says of ``rules_out_lines`` (None: the ideal probe's own answer)."""

    def __init__(self, gt, claims=None):
        super().__init__(gt)
        self.asked = 0
        self.claims = claims

    def feasible(self, targets, approaches):
        self.asked += 1
        return super().feasible(targets, approaches)

    @property
    def rules_out_lines(self) -> bool:
        return super().rules_out_lines if self.claims is None else self.claims


def test_a_probe_that_rules_out_nothing_is_not_asked_and_changes_nothing():
    h, gt, _ = truth_among_distractors(n=8)
    b = Belief(h)
    assert not IdealProbe(gt).rules_out_lines and NoApproachFromBelow(gt).rules_out_lines
    assert Passing(NoApproachFromBelow(gt)).rules_out_lines  # a wrapper forwards it
    assert not Passing(IdealProbe(gt)).rules_out_lines
    asked = Counting(gt, claims=True)  # asked every touch, accepts every line
    a = explore(b, gt, asked, make_strategy("variance"), touches=4, seed=0, update="tempered")
    plain = explore(b, gt, IdealProbe(gt), make_strategy("variance"), touches=4, seed=0,
                    update="tempered")  # fmt: skip
    counting = Counting(gt)  # an ideal probe without the table: never asked
    explore(b, gt, counting, make_strategy("variance"), touches=2, seed=0)
    assert counting.asked == 0
    assert asked.asked == 4  # the pre-check path ran every touch ...
    for x, y in zip(a.records, plain.records, strict=True):  # ... and chose the same lines
        assert (x.target, x.approach, x.contact_voxel) == (y.target, y.approach, y.contact_voxel)
        assert x.extras["infeasible_candidates"] == y.extras["infeasible_candidates"] == 0
    assert np.array_equal(a.belief.weights, plain.belief.weights)


def test_explore_bad_inputs():
    h, gt, _ = truth_among_distractors(n=4)
    b = Belief(h)
    with pytest.raises(GridError, match=r"\(8, 8, 8\).*\(16, 16, 16\)"):
        explore(b, np.ones((8, 8, 8), bool), IdealProbe(gt), make_strategy("entropy"), touches=1)
    with pytest.raises(GroundTruthError, match="empty"):
        explore(b, np.zeros_like(gt), IdealProbe(gt), make_strategy("entropy"), touches=1)


def test_jaccard_by_hand():
    a = np.zeros((2, 2, 2), bool)
    b = np.zeros((2, 2, 2), bool)
    assert jaccard(a, b) == 1.0
    a[0, 0, :] = True  # 2 voxels
    b[0, :, 0] = True  # 2 voxels, 1 shared
    assert jaccard(a, b) == pytest.approx(1 / 3)
    with pytest.raises(GridError, match=r"\(2, 2, 2\) and \(2, 2\)"):
        jaccard(a, np.zeros((2, 2), bool))


def test_upper_bounds():
    h, gt, true_i = truth_among_distractors(n=10)
    b = Belief(h)
    i, j = best_single(b, gt)
    assert i == true_i and j == 1.0
    w, jo = oracle_weights(b, gt)
    assert jo == pytest.approx(1.0) and w.sum() == pytest.approx(1.0)
    # without the true hypothesis: the oracle weights do at least as well as the best single
    others = np.delete(h, true_i, axis=0)
    b2 = Belief(others, mode="unnormalized")
    ub = upper_bounds(b2, gt)
    assert set(ub) == {"best_single", "oracle_weights", "oracle_annealed", "oracle_starts"}
    assert ub["oracle_weights"] >= ub["oracle_annealed"] >= ub["best_single"]
    assert ub["oracle_starts"] == 3
    assert ub["best_single"] < 1.0
    assert ub["oracle_weights"] >= ub["best_single"]
    # more starts can only help: the best of several includes the single start
    one = oracle_weights(b2, gt, starts=1)[1]
    assert oracle_weights(b2, gt, starts=4)[1] >= one


@pytest.mark.parametrize("mode", ["normalized", "unnormalized"])
def test_oracle_is_never_below_the_best_single_hypothesis(mode):
    # random soft blobs: the annealed optimiser from uniform weights alone can end on a
    # worse vertex than the best hypothesis; the bound must not
    h, gt = soft_blobs(5)
    b = Belief(h, mode=mode)
    _, jb = best_single(b, gt)
    w, jo = oracle_weights(b, gt)
    assert jo >= jb
    assert jo == pytest.approx(jaccard((w @ b.flat_hypotheses).reshape(gt.shape) >= 0.5, gt))


def test_oracle_falls_back_to_the_best_single_hypothesis():
    # a crippled optimiser (one stage at a nearly flat sigmoid) stays near uniform
    # weights, whose mean shape is worse than the true hypothesis among the distractors
    h, gt, true_i = truth_among_distractors(n=10)
    b = Belief(h)
    assert jaccard(b.projected(), gt) < 1.0
    w, jo = oracle_weights(b, gt, anneal=Anneal(stages=1, k_start=1e-3, k_end=1e-3))
    assert jo == 1.0
    np.testing.assert_array_equal(w, np.eye(10)[true_i])
    with pytest.raises(GridError):
        best_single(b, np.ones((8, 8, 8), bool))


def test_nothing_left_to_learn_falls_back_to_random_lines_or_stops():
    # every hypothesis is the ground truth: no variance anywhere, nothing to learn
    gt = box(np.array([5, 5, 5]), np.array([11, 11, 11]))
    h = np.repeat(gt[None].astype(np.float32), 4, axis=0)
    b = Belief(h)
    ex = explore(b, gt, IdealProbe(gt), make_strategy("variance"), touches=3, seed=0)
    assert ex.nothing_to_learn == 3 and ex.stopped_before is None
    assert [r.chosen_by for r in ex.records] == ["random"] * 3
    assert all(r.strategy == "variance" for r in ex.records)
    stopped = explore(
        b, gt, IdealProbe(gt), make_strategy("variance"), touches=3, seed=0, exhausted="stop"
    )
    assert stopped.records == [] and stopped.stopped_before == 1 and len(stopped.jaccard) == 1
    with pytest.raises(ConfigError, match="exhausted"):
        explore(b, gt, IdealProbe(gt), make_strategy("variance"), touches=1, exhausted="never")


class UnreachableOnce(IdealProbe):
    """Unreachable on its first call, then the ideal probe."""

    def __init__(self, gt):
        super().__init__(gt)
        self.failed = False

    def touch(self, target, approach, start=None):
        if not self.failed:
            self.failed = True
            return Observation(np.zeros((0, 3), np.int64), None, Outcome.UNREACHABLE)
        return super().touch(target, approach, start)


def test_retries_do_not_shift_the_random_lines_of_later_touches():
    h, gt, _ = truth_among_distractors(n=8)
    runs = [
        explore(Belief(h), gt, probe, make_strategy("random"), touches=4, seed=3)
        for probe in (IdealProbe(gt), UnreachableOnce(gt))
    ]
    assert runs[1].records[0].retries == 1
    lines = [[(r.target, r.approach) for r in ex.records[1:]] for ex in runs]
    assert lines[0] == lines[1]  # touches 2-4 drew the same lines despite the retry
