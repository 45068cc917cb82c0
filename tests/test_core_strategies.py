"""Target strategies: known argmaxes, the random contact guarantee, and the
global-entropy fast paths against brute-force per-candidate references."""

import numpy as np
import pytest
from conftest import soft_spheres

from core import (
    STRATEGIES,
    Belief,
    ConfigError,
    IdealProbe,
    Observation,
    PartialTruth,
    make_strategy,
)
from core.errors import NoCandidateError
from core.geometry import approach_vector, surface_voxels
from core.lookahead import LookaheadProblem, lookahead_weights
from core.optimise import Anneal
from core.strategies import ExpectedGlobalEntropyStrategy, GlobalEntropyStrategy, candidate_targets


def small_belief(mode="normalized", r=12, n=10, seed=0):
    """Soft spheres of different radii/centres on an r^3 grid, and a ground truth."""
    h, gt = soft_spheres(r, n, seed)
    return Belief(h, mode=mode), gt


def test_registry_and_unknown_name():
    assert STRATEGIES == (
        "random",
        "variance",
        "entropy",
        "global-entropy",
        "expected-global-entropy",
        "information-gain",
    )
    for name in STRATEGIES:
        assert make_strategy(name).name == name
    with pytest.raises(ConfigError, match="'closest'.*random, variance, entropy"):
        make_strategy("closest")
    with pytest.raises(ConfigError, match="does not take"):
        make_strategy("entropy", foo=1)


def hand_built_belief():
    """Four hypotheses on a 6^3 grid, all 1 on the cube [1, 5)^3 (so P is that cube)
    except at four voxels, where (hand-computed, p = 1/4 each):

    * A (4, 3, 2), surface: values (1, 1, 0, 0): variance 0.25, entropy 1 bit;
    * B (3, 1, 3), surface: (1, 1, 1, 0.5): variance 0.046875, entropy 0.8113 bits;
    * C (1, 3, 3), surface: (1, 1, 1, 0.8): variance 0.0075, entropy 0 (one bin);
    * D (2, 2, 2), inside the cube (not a candidate): (1, 1, 0, 0), as A, and a
      lower flat index, so it would win the tie if interior voxels counted.

    Every other voxel has variance and entropy 0.
    """
    h = np.zeros((4, 6, 6, 6), np.float32)
    h[:, 1:5, 1:5, 1:5] = 1.0
    for voxel, values in (
        ((4, 3, 2), (1, 1, 0, 0)),
        ((3, 1, 3), (1, 1, 1, 0.5)),
        ((1, 3, 3), (1, 1, 1, 0.8)),
        ((2, 2, 2), (1, 1, 0, 0)),
    ):
        h[(slice(None), *voxel)] = values
    return Belief(h)


@pytest.mark.parametrize(
    "name, best, score, second, second_score",
    [
        ("variance", (4, 3, 2), 0.25, (3, 1, 3), 0.046875),
        ("entropy", (4, 3, 2), 1.0, (3, 1, 3), -(0.75 * np.log2(0.75) + 0.25 * np.log2(0.25))),
    ],
)
def test_local_strategies_pick_argmax_and_respect_exclude(name, best, score, second, second_score):
    b = hand_built_belief()
    p = b.projected()
    assert p.sum() == 64 and not surface_voxels(p)[2, 2, 2]
    sel = make_strategy(name, score="target").select(
        b, PartialTruth(b.shape), np.random.default_rng(0)
    )
    assert tuple(sel.target) == best  # not the interior D, though it ties and comes first
    assert sel.score == pytest.approx(score, rel=1e-6)
    assert np.allclose(sel.approach, approach_vector(p, sel.target))
    flat = int(np.ravel_multi_index(best, b.shape))
    sel2 = make_strategy(name, score="target").select(
        b, PartialTruth(b.shape), np.random.default_rng(0), exclude=frozenset({flat})
    )
    assert tuple(sel2.target) == second
    assert sel2.score == pytest.approx(second_score, rel=1e-6)
    # with A and B excluded: variance prefers C; entropy ties at 0 everywhere, so the tie
    # goes to the larger variance (C again, not the lowest flat index (1, 1, 1)) and the
    # strategy says it has nothing left to learn
    two = frozenset({flat, int(np.ravel_multi_index(second, b.shape))})
    sel3 = make_strategy(name, score="target").select(
        b, PartialTruth(b.shape), np.random.default_rng(0), exclude=two
    )
    assert tuple(sel3.target) == (1, 3, 3)
    assert sel3.informative == (name == "variance")


def test_random_strategy_contact_guarantee_and_seed():
    b, gt = small_belief()
    s = make_strategy("random")
    probe = IdealProbe(gt)
    a = [
        s.select(b, PartialTruth(b.shape), np.random.default_rng(7), ground_truth=gt)
        for _ in range(2)
    ]
    assert np.array_equal(a[0].target, a[1].target) and np.allclose(a[0].approach, a[1].approach)
    rng = np.random.default_rng(1)
    for _ in range(30):
        sel = s.select(b, PartialTruth(b.shape), rng, ground_truth=gt)
        assert gt[tuple(sel.target)]
        assert probe.touch(sel.target, sel.approach, sel.start).outcome == "contact"
    with pytest.raises(ConfigError, match="ground_truth"):
        s.select(b, PartialTruth(b.shape), rng)


def observed_truth(b, gt):
    """A partial truth from two real touches plus a voxel that contradicts P."""
    t = PartialTruth(b.shape)
    probe = IdealProbe(gt)
    t.add(probe.touch(np.array([6, 6, 9]), np.array([0.0, 0.0, -1.0]), None))
    t.add(probe.touch(np.array([2, 6, 6]), np.array([1.0, 0.0, 0.0]), None))
    p = b.projected()
    inside = np.argwhere(surface_voxels(p))[0]
    t.add(Observation(inside[None], None, "miss"))  # P says 1, observed 0
    return t


def brute_force_global_entropy(b, truth, iters, first_iters, anneal):
    """Per candidate: cast on P, copy the truth, add, run the look-ahead update
    on that truth alone, H_all. The same semantics as the fast path, one at a time."""
    p, cand = candidate_targets(b)
    probe = IdealProbe(p)
    out = []
    for f in cand:
        t = np.array(np.unravel_index(f, b.shape))
        obs = probe.touch(t, approach_vector(p, t), None)
        t2 = truth.copy()
        t2.add(obs)
        s = b.flat_hypotheses[:, t2.indices].astype(float)
        prob = LookaheadProblem(
            s_shared=s,
            o_shared=t2.values,
            keep=np.ones((1, len(t2)), bool),
            s_extra=np.zeros((1, 1, b.n)),
            o_extra=np.zeros((1, 1)),
            valid=np.zeros((1, 1), bool),
        )
        w = lookahead_weights(
            b.weights, prob, b.mode, anneal=anneal, iters=iters, first_iters=first_iters
        )[0]
        out.append(b.with_weights(w).global_entropy())
    return cand, np.array(out)


@pytest.mark.parametrize("mode", ["normalized", "unnormalized"])
def test_global_entropy_fast_path_equals_brute_force(mode):
    b, gt = small_belief(mode)
    truth = observed_truth(b, gt)
    opts = dict(iters=3, first_iters=10, anneal=Anneal(stages=12))
    fast = GlobalEntropyStrategy(score="target", refine=0, **opts)  # the batched semantics alone
    p, cand = candidate_targets(b)
    h_fast = fast.scores(b, truth, p, cand)
    cand_ref, h_ref = brute_force_global_entropy(b, truth, **opts)
    assert np.array_equal(cand, cand_ref) and cand.size > 50
    assert np.allclose(h_fast, h_ref, rtol=1e-5, atol=1e-3)
    assert np.ptp(h_ref) > 1.0  # the candidates really differ
    sel = fast.select(b, truth, np.random.default_rng(0))
    best = np.flatnonzero(h_ref <= h_ref.min() + 1e-3)  # ties up to float32 entropy round-off
    assert np.ravel_multi_index(tuple(sel.target), b.shape) in cand[best]
    # the plain per-candidate loop of the strategy itself agrees too
    loop = GlobalEntropyStrategy(score="target", lookahead="loop", **opts).scores(
        b, truth, p, cand[:15]
    )
    assert np.allclose(loop, h_fast[:15], rtol=1e-5, atol=1e-3)


def test_expected_global_entropy_fast_equals_loop_and_probabilities():
    b, gt = small_belief()
    truth = observed_truth(b, gt)
    opts = dict(iters=2, first_iters=5, anneal=Anneal(stages=6))
    p, cand = candidate_targets(b)
    sub = cand[::9]
    s = ExpectedGlobalEntropyStrategy(score="target", min_probability=0.0, **opts)
    owner, prob, scenarios = s.outcomes(b, p, sub)
    assert len(scenarios) == owner.size
    # first-contact probabilities c_k prod_{j<k}(1 - c_j) and the miss sum to 1 per line
    assert np.allclose(np.bincount(owner, weights=prob, minlength=sub.size), 1.0)
    fast = ExpectedGlobalEntropyStrategy(score="target", **opts).scores(b, truth, p, sub)
    loop = ExpectedGlobalEntropyStrategy(score="target", lookahead="loop", **opts).scores(
        b, truth, p, sub
    )
    assert np.allclose(fast, loop, rtol=1e-5, atol=1e-3)
    sel = ExpectedGlobalEntropyStrategy(score="target", **opts).select(
        b, truth, np.random.default_rng(0)
    )
    assert surface_voxels(p)[tuple(sel.target)]


def two_slabs():
    """Two binary hypotheses on a 6^3 grid: S1 the slab [1, 5) x [1, 5) x [1, 3), S2
    the same plus the layer z = 3 on top. At p = (1/2, 1/2) the 16 voxels of that
    layer have entropy 1 bit and all others 0: H_all = 16. P = S1 u S2 = S2."""
    h = np.zeros((2, 6, 6, 6), np.float32)
    h[:, 1:5, 1:5, 1:3] = 1.0
    h[1, 1:5, 1:5, 3] = 1.0
    return Belief(h)


def test_global_entropy_thesis_loop_knows_the_answer():
    # A simulated touch on P whose contact lands in the top layer (S2 only) is
    # explained by S2 alone: the SLSQP update goes to w = (0, 1), H_all = 0. A
    # contact anywhere else (both hypotheses 1 there, both 0 on the path) leaves
    # the soft Jaccard constant in normalized mode: w stays (1/2, 1/2), H_all = 16.
    b = two_slabs()
    assert b.global_entropy() == pytest.approx(16.0)
    truth = PartialTruth(b.shape)
    p, cand = candidate_targets(b)
    assert np.array_equal(p, b.flat_hypotheses[1].reshape(b.shape) > 0)
    thesis = GlobalEntropyStrategy(score="target", lookahead="slsqp", anneal=Anneal(stages=20))
    h = thesis.scores(b, truth, p, cand)
    _, _, scenarios = thesis.simulate(p, cand)
    contact_z = []
    for row in range(cand.size):
        hit = scenarios.flats[row][scenarios.valid[row] & (scenarios.vals[row] == 1)]
        assert hit.size == 1
        contact_z.append(np.unravel_index(int(hit[0]), b.shape)[2])
    top = np.array(contact_z) == 3
    assert 0 < top.sum() < cand.size
    assert np.allclose(h[top], 0.0, atol=1e-3)
    assert np.allclose(h[~top], 16.0, atol=1e-6)
    # the thesis loop and the batched look-ahead choose the same target: the
    # first candidate (lowest flat index) whose touch lands in the top layer
    first_top = int(cand[np.flatnonzero(top)[0]])
    for strategy in (thesis, GlobalEntropyStrategy(score="target")):
        sel = strategy.select(b, truth, np.random.default_rng(0))
        assert np.ravel_multi_index(tuple(sel.target), b.shape) == first_top
        assert sel.score == pytest.approx(0.0, abs=1e-3)


def test_all_excluded_raises():
    b, _ = small_belief(r=8, n=5)
    _, cand = candidate_targets(b)
    with pytest.raises(NoCandidateError, match="no candidate"):
        make_strategy("entropy").select(
            b, PartialTruth(b.shape), np.random.default_rng(0), exclude=frozenset(cand.tolist())
        )


@pytest.mark.parametrize("mode", ["normalized", "unnormalized"])
@pytest.mark.parametrize("step", [1.0, 0.6])
def test_least_change_lookahead_is_the_real_update_per_outcome(mode, step):
    # expected-global-entropy under --update least-change: every outcome's H_all equals a
    # brute-force loop that adds the outcome to the partial truth and runs update_weights
    from core import update_weights
    from core.strategies.global_entropy import least_change_global_entropy

    b, gt = small_belief(mode=mode, r=10, n=8)
    truth = observed_truth(b, gt)
    strategy = ExpectedGlobalEntropyStrategy(score="target", step_size=step, update="least-change")
    p, cand = candidate_targets(b, frozenset(), truth)
    owner, prob, scenarios = strategy.outcomes(b, p, cand)
    fast = least_change_global_entropy(b, truth, scenarios, step_size=step)
    for i in range(len(scenarios)):
        ok = scenarios.valid[i]
        t2 = truth.copy()
        voxels = np.stack(np.unravel_index(scenarios.flats[i][ok], b.shape), axis=-1)
        vals = scenarios.vals[i][ok]
        contact = voxels[vals >= 0.5]
        t2.add(Observation(voxels[vals < 0.5], contact[0] if len(contact) else None,
                           "contact" if len(contact) else "miss"))  # fmt: skip
        ref = update_weights(b, t2, step, method="least-change").global_entropy()
        assert fast[i] == pytest.approx(ref, rel=1e-6, abs=1e-6), i
    # and the strategy scores are their expectation
    scores = strategy.scores(b, truth, p, cand)
    want = np.bincount(owner, weights=prob * fast, minlength=cand.size) / np.bincount(
        owner, weights=prob, minlength=cand.size
    )
    np.testing.assert_allclose(scores, want)


def test_global_entropy_under_least_change_says_nothing_is_left_to_learn():
    # P as the stand-in truth: every simulated touch is already explained, nothing moves
    b, gt = small_belief(r=10, n=8)
    truth = PartialTruth(b.shape)
    sel = GlobalEntropyStrategy(score="target", update="least-change").select(
        b, truth, np.random.default_rng(0)
    )
    assert not sel.informative
    assert sel.score == pytest.approx(b.global_entropy())


def test_similar_lines_are_the_nearby_candidates_with_a_like_approach():
    from core.strategies import similar_lines

    b = hand_built_belief()  # P is the cube [1, 5)^3
    p = b.projected()
    target = np.array([1, 2, 2])  # on the -x face: the approach is +x
    a = approach_vector(p, target)
    got = similar_lines(b, target, a)
    voxels = np.array(np.unravel_index(sorted(got), b.shape)).T
    assert int(np.ravel_multi_index(tuple(target), b.shape)) in got
    assert np.all(np.abs(voxels - target).max(axis=1) <= 2)  # within Chebyshev radius 2
    assert np.all(voxels[:, 0] == 1)  # all on the same face: the top/side faces differ by >= 45 deg
    assert not similar_lines(b, target, -a)  # the opposite approach is like none of them


def test_refined_global_entropy_choice_is_the_exact_loops():
    b, gt = small_belief("normalized")
    truth = observed_truth(b, gt)
    p, cand = candidate_targets(b)
    exact = GlobalEntropyStrategy(score="target", lookahead="slsqp").scores(b, truth, p, cand)
    # refining every candidate is the thesis's exact loop: the same choice
    everything = GlobalEntropyStrategy(score="target", refine=cand.size).select(
        b, truth, np.random.default_rng(0)
    )
    best = np.flatnonzero(exact <= exact.min() + 1e-9)
    assert np.ravel_multi_index(tuple(everything.target), b.shape) in cand[best]
    # the default refines the batched look-ahead's best few with exactly those scores
    s = GlobalEntropyStrategy(score="target")
    h = s.scores(b, truth, p, cand)
    refined = s.refined_scores(b, truth, p, cand, h)
    top = np.argsort(h, kind="stable")[: s.refine]
    assert np.isfinite(refined).sum() == s.refine
    np.testing.assert_allclose(refined[top], exact[top], rtol=1e-9)
    # off, least-change, or another look-ahead: nothing is rescored
    assert GlobalEntropyStrategy(score="target", refine=0).refined_scores(b, truth, p, cand, h) is h
    lc = GlobalEntropyStrategy(score="target", update="least-change")
    assert lc.refined_scores(b, truth, p, cand, h) is h


@pytest.mark.parametrize("name", ["global-entropy", "expected-global-entropy"])
def test_line_lookahead_is_the_real_update_per_predicted_outcome(name):
    # score="line": each outcome the hypotheses predict on a shortlisted line is a real touch
    # (path free, contact occupied) followed by the run's least-change update; the score is
    # the expected H_all over them, weighted by the weight mass predicting each
    from core.geometry import approach_line, traverse
    from core.lines import near_truth
    from core.optimise import update_weights

    b, gt = small_belief()
    truth = observed_truth(b, gt)
    strategy = make_strategy(name, update="least-change", shortlist=4)
    sel = strategy.select(b, truth, np.random.default_rng(0))
    assert sel.informative
    known = near_truth(truth).reshape(b.shape)
    entry, d = approach_line(b.shape, sel.target, sel.approach)
    vox = traverse(entry, d, b.shape)
    outcomes: dict[int, float] = {}
    for i in range(b.n):
        first = len(vox)
        for k, v in enumerate(vox):
            kv = known[tuple(v)]
            if (kv == 1) if kv >= 0 else b.hypotheses[i][tuple(v)] >= 0.5:
                first = k
                break
        outcomes[first] = outcomes.get(first, 0.0) + b.p[i]
    if name == "global-entropy":  # contacts within one voxel are one outcome
        merged: dict[int, float] = {}
        start = None
        for k in sorted(outcomes):
            if k < len(vox) and start is not None and k <= start + 1:
                merged[start] += outcomes[k]
            else:
                merged[k] = outcomes[k]
                start = k if k < len(vox) else None
        outcomes = merged
    expected = 0.0
    for k, mass in outcomes.items():
        t2 = truth.copy()
        contact = None if k >= len(vox) else vox[k]
        t2.add(Observation(vox[:k], contact, "contact" if contact is not None else "miss"))
        expected += mass * update_weights(b, t2, method="least-change").global_entropy()
    assert sel.score == pytest.approx(expected / sum(outcomes.values()), rel=1e-5)


def test_line_lookahead_has_something_to_learn_where_the_thesis_rule_has_not():
    # under least-change, a touch simulated on P never moves the weights, so the thesis's
    # global entropy always finds nothing to learn; the hypotheses' own outcomes do move them
    b, gt = small_belief()
    truth = PartialTruth(b.shape)
    rng = np.random.default_rng(0)
    thesis = make_strategy("global-entropy", update="least-change", score="target")
    assert not thesis.select(b, truth, rng).informative
    assert make_strategy("global-entropy", update="least-change").select(b, truth, rng).informative
    # one hypothesis: every line is predicted the same way by every weight: nothing to learn
    one = Belief(b.hypotheses[:1])
    assert (
        not make_strategy("global-entropy", update="least-change")
        .select(one, truth, rng)
        .informative
    )
