"""Target strategies: known argmaxes, the random contact guarantee, and the
global-entropy fast paths against brute-force per-candidate references."""

import numpy as np
import pytest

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
from core.optimise import LookaheadProblem, lookahead_weights
from core.strategies import ExpectedGlobalEntropyStrategy, GlobalEntropyStrategy, candidate_targets


def small_belief(mode="normalized", r=12, n=10, seed=0):
    """Soft spheres of different radii/centres on an r^3 grid, and a ground truth."""
    rng = np.random.default_rng(seed)
    g = np.stack(np.meshgrid(*[np.arange(r) + 0.5] * 3, indexing="ij"), -1)
    h = np.empty((n, r, r, r), np.float32)
    for i in range(n):
        c = r / 2 + rng.normal(0, 0.8, 3)
        rad = rng.uniform(0.2, 0.38) * r
        d = np.linalg.norm(g - c, axis=-1)
        h[i] = 1 / (1 + np.exp((d - rad) * 2.5))
    h[h < 0.02] = 0.0
    gt = np.linalg.norm(g - r / 2, axis=-1) <= 0.3 * r
    return Belief(h, mode=mode), gt


def test_registry_and_unknown_name():
    assert STRATEGIES == (
        "random",
        "variance",
        "entropy",
        "global-entropy",
        "expected-global-entropy",
    )
    for name in STRATEGIES:
        assert make_strategy(name).name == name
    with pytest.raises(ConfigError, match="'closest'.*random, variance, entropy"):
        make_strategy("closest")
    with pytest.raises(ConfigError, match="does not take"):
        make_strategy("entropy", foo=1)


@pytest.mark.parametrize("name", ["variance", "entropy"])
def test_local_strategies_pick_argmax_and_respect_exclude(name):
    b, _ = small_belief()
    p = b.projected()
    s = surface_voxels(p).reshape(-1)
    metric = (b.variance() if name == "variance" else b.entropy()).reshape(-1)
    masked = np.where(s, metric, -np.inf)
    best = int(np.argmax(masked))
    sel = make_strategy(name).select(b, PartialTruth(b.shape), np.random.default_rng(0))
    assert np.ravel_multi_index(tuple(sel.target), b.shape) == best
    assert sel.score == pytest.approx(metric[best])
    assert np.allclose(sel.approach, approach_vector(p, sel.target))
    # excluded: the next best (lowest flat index among equal values)
    sel2 = make_strategy(name).select(
        b, PartialTruth(b.shape), np.random.default_rng(0), exclude=frozenset({best})
    )
    masked[best] = -np.inf
    assert np.ravel_multi_index(tuple(sel2.target), b.shape) == int(np.argmax(masked))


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


def brute_force_global_entropy(b, truth, iters, first_iters, stages):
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
            s,
            t2.values,
            np.ones((1, len(t2)), bool),
            np.zeros((1, 1, b.n)),
            np.zeros((1, 1)),
            np.zeros((1, 1), bool),
        )
        w = lookahead_weights(
            b.weights, prob, b.mode, stages=stages, iters=iters, first_iters=first_iters
        )[0]
        out.append(b.with_weights(w).global_entropy())
    return cand, np.array(out)


@pytest.mark.parametrize("mode", ["normalized", "unnormalized"])
def test_global_entropy_fast_path_equals_brute_force(mode):
    b, gt = small_belief(mode)
    truth = observed_truth(b, gt)
    opts = dict(iters=3, first_iters=10, stages=12)
    fast = GlobalEntropyStrategy(**opts)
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
    loop = GlobalEntropyStrategy(lookahead="loop", **opts).scores(b, truth, p, cand[:15])
    assert np.allclose(loop, h_fast[:15], rtol=1e-5, atol=1e-3)


def test_expected_global_entropy_fast_equals_loop_and_probabilities():
    b, gt = small_belief()
    truth = observed_truth(b, gt)
    opts = dict(iters=2, first_iters=5, stages=6)
    p, cand = candidate_targets(b)
    sub = cand[::9]
    s = ExpectedGlobalEntropyStrategy(min_probability=0.0, **opts)
    owner, prob, flats, vals, valid = s.outcomes(b, p, sub)
    # first-contact probabilities c_k prod_{j<k}(1 - c_j) and the miss sum to 1 per line
    assert np.allclose(np.bincount(owner, weights=prob, minlength=sub.size), 1.0)
    fast = ExpectedGlobalEntropyStrategy(**opts).scores(b, truth, p, sub)
    loop = ExpectedGlobalEntropyStrategy(lookahead="loop", **opts).scores(b, truth, p, sub)
    assert np.allclose(fast, loop, rtol=1e-5, atol=1e-3)
    sel = ExpectedGlobalEntropyStrategy(**opts).select(b, truth, np.random.default_rng(0))
    assert surface_voxels(p)[tuple(sel.target)]


def test_global_entropy_thesis_loop_runs():
    # the SLSQP per-candidate loop (the benchmark's reference) on a few candidates
    b, gt = small_belief(r=8, n=5)
    truth = PartialTruth(b.shape)
    p, cand = candidate_targets(b)
    h = GlobalEntropyStrategy(lookahead="slsqp", stages=4).scores(b, truth, p, cand[:3])
    assert h.shape == (3,) and np.all(np.isfinite(h)) and np.all(h >= 0)


def test_all_excluded_raises():
    b, _ = small_belief(r=8, n=5)
    _, cand = candidate_targets(b)
    with pytest.raises(NoCandidateError, match="no candidate"):
        make_strategy("entropy").select(
            b, PartialTruth(b.shape), np.random.default_rng(0), exclude=frozenset(cand.tolist())
        )
