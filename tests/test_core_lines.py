"""Lines, not targets: line outcomes, reach, information gain and the line scores, against
hand-computed answers and brute-force loops; repeats and effective hypotheses by hand."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import soft_spheres

from core import Belief, IdealProbe, Observation, Outcome, PartialTruth, explore, make_strategy
from core.audit import effective_hypotheses, repeat_flags
from core.errors import ConfigError
from core.geometry import approach_line, surface_voxels, traverse
from core.lines import (
    LineCache,
    candidate_lines,
    expected_observation,
    first_contacts,
    grouped_masses,
    line_masses,
    near_truth,
    outcome_entropy,
    outcome_masses,
    predict_lines,
    reach_probability,
)
from core.strategies import candidate_targets


def weighted_spheres(mode="normalized"):
    """Soft-sphere hypotheses with random weights (``conftest.soft_spheres``)."""
    h, gt = soft_spheres()
    w = np.random.default_rng(1).dirichlet(np.ones(h.shape[0]))
    return Belief(h, weights=w if mode == "normalized" else w * 3 / w.max() / 4, mode=mode), gt


def line_belief():
    """Three hypotheses on a 1 x 1 x 8 row of voxels, a line entering at z = 0 along +z:
    hypothesis 0 is occupied from z = 2, hypothesis 1 from z = 3, hypothesis 2 nowhere."""
    h = np.zeros((3, 1, 1, 8), np.float32)
    h[0, 0, 0, 2:] = 1.0
    h[1, 0, 0, 3:] = 1.0
    return Belief(h, weights=[0.5, 0.3, 0.2])


def test_outcomes_reach_and_entropy_by_hand():
    b = line_belief()
    p = np.ones((1, 1, 8), bool)
    lines = candidate_lines(p, np.array([7]), approaches=np.array([[0.0, 0.0, 1.0]]))
    assert lines.counts.tolist() == [8]
    assert lines.flats[0].tolist() == list(range(8))
    first = first_contacts(b, lines)
    assert first.tolist() == [[2, 3, 8]]  # 8 = K: a miss
    mass = outcome_masses(first, b.p, lines.width)
    np.testing.assert_allclose(mass[0], [0, 0, 0.5, 0.3, 0, 0, 0, 0, 0.2])
    np.testing.assert_allclose(line_masses(b, lines), mass)
    reach = reach_probability(mass)
    np.testing.assert_allclose(reach[0], [1, 1, 1, 0.5, 0.2, 0.2, 0.2, 0.2])
    # contacts at 2 and 3 are within one voxel: one outcome of mass 0.8, the miss 0.2
    np.testing.assert_allclose(grouped_masses(mass)[0, :2], [0.8, 0.2])
    h = -(0.8 * np.log2(0.8) + 0.2 * np.log2(0.2))
    assert outcome_entropy(mass)[0] == pytest.approx(h)
    # expected observed uncertainty: u = 1 everywhere -> sum of reach; max -> 1
    u = np.ones(8)
    assert expected_observation(reach, lines, u)[0] == pytest.approx(4.3)
    assert expected_observation(reach, lines, u, aggregate="max")[0] == pytest.approx(1.0)
    with pytest.raises(ConfigError, match="aggregate"):
        expected_observation(reach, lines, u, aggregate="mean")


def test_observed_voxels_override_every_hypothesis():
    b = line_belief()
    p = np.ones((1, 1, 8), bool)
    lines = candidate_lines(p, np.array([7]), approaches=np.array([[0.0, 0.0, 1.0]]))
    truth = PartialTruth(b.shape)
    # z = 0..1 observed free, z = 2 observed free too (hypothesis 0 is wrong there), and z = 5
    # occupied: the line now ends at 5 for the miss, and hypothesis 0 contacts at 3
    truth.add(Observation(np.array([[0, 0, 0], [0, 0, 1], [0, 0, 2]]), None, Outcome.MISS))
    truth.add(Observation(np.zeros((0, 3), np.int64), np.array([0, 0, 5]), Outcome.CONTACT))
    known = near_truth(truth, radius=0)
    assert first_contacts(b, lines, known).tolist() == [[3, 3, 5]]
    np.testing.assert_allclose(line_masses(b, lines, known)[0, [3, 5, 8]], [0.8, 0.2, 0.0])
    # every hypothesis agrees now, up to one voxel: no information left
    assert outcome_entropy(line_masses(b, lines, known))[0] == pytest.approx(
        -(0.8 * np.log2(0.8) + 0.2 * np.log2(0.2))
    )
    truth.add(Observation(np.zeros((0, 3), np.int64), np.array([0, 0, 3]), Outcome.CONTACT))
    assert outcome_entropy(line_masses(b, lines, near_truth(truth, 0)))[0] == 0.0


def test_near_truth_takes_the_nearest_observed_value_within_the_radius():
    truth = PartialTruth((7, 7, 7))
    truth.add(Observation(np.array([[3, 3, 0], [3, 3, 1], [3, 3, 2]]), None, Outcome.MISS))
    truth.add(Observation(np.zeros((0, 3), np.int64), np.array([3, 3, 3]), Outcome.CONTACT))
    k = near_truth(truth, radius=1.5).reshape(7, 7, 7)
    assert k[3, 3, 3] == 1 and k[3, 3, 2] == 0  # observed
    assert k[3, 3, 4] == 1 and k[4, 3, 3] == 1 and k[4, 4, 3] == 1  # nearest is the contact
    assert k[4, 3, 1] == 0 and k[3, 4, 0] == 0  # nearest is a path voxel
    assert k[3, 3, 5] == -1 and k[4, 4, 4] == -1  # 2 and sqrt(3) away: unknown
    assert k[5, 3, 3] == -1
    np.testing.assert_array_equal(near_truth(truth, 0), truth.state)
    with pytest.raises(ConfigError, match="radius"):
        near_truth(truth, float("nan"))


def brute_force(belief, truth, p, cand, radius):
    """Per line, per hypothesis: walk the ideal probe's voxels (core.geometry.traverse)."""
    known = near_truth(truth, radius).reshape(belief.shape)
    var = belief.variance()
    out_ig, out_var = [], []
    for f in cand:
        t = np.array(np.unravel_index(f, p.shape))
        from core.geometry import approach_vector

        a = approach_vector(p, t)
        entry, d = approach_line(p.shape, t, a)
        vox = traverse(entry, d, p.shape)
        outcomes = {}
        firsts = []
        for i in range(belief.n):
            first = len(vox)
            for k, v in enumerate(vox):
                kv = known[tuple(v)]
                occ = kv == 1 if kv >= 0 else belief.hypotheses[i][tuple(v)] >= 0.5
                if occ:
                    first = k
                    break
            firsts.append(first)
            outcomes[first] = outcomes.get(first, 0.0) + belief.p[i]
        # group contacts within one voxel (greedy from the start), the miss alone
        groups, start = [], None
        for k in sorted(x for x in outcomes if x < len(vox)):
            if start is not None and k <= start + 1:
                groups[-1] += outcomes[k]
            else:
                groups.append(outcomes[k])
                start = k
        groups.append(outcomes.get(len(vox), 0.0))
        q = np.array([g for g in groups if g > 0])
        q = q / q.sum()
        out_ig.append(float(-(q * np.log2(q)).sum()))
        seen = 0.0
        for k, v in enumerate(vox):
            reach = sum(belief.p[i] for i in range(belief.n) if firsts[i] >= k)
            if known[tuple(v)] < 0:
                seen += reach * var[tuple(v)]
        out_var.append(seen)
    return np.array(out_ig), np.array(out_var)


@pytest.mark.parametrize("mode", ["normalized", "unnormalized"])
@pytest.mark.parametrize("radius", [0.0, 2.5])
def test_information_gain_and_line_variance_match_a_brute_force_loop(mode, radius):
    b, gt = weighted_spheres(mode=mode)
    truth = PartialTruth(b.shape)
    probe = IdealProbe(gt)
    p = b.projected()
    t = np.argwhere(surface_voxels(p))[5]
    from core.geometry import approach_vector

    truth.add(probe.touch(t, approach_vector(p, t)))
    _, cand = candidate_targets(b, frozenset(), truth)
    cand = cand[::7]
    lines = candidate_lines(p, cand)
    pred = predict_lines(b, truth, lines, radius=radius)
    ig = outcome_entropy(pred.mass)
    seen = expected_observation(pred.reach, lines, b.variance().reshape(-1), pred.known)
    ref_ig, ref_seen = brute_force(b, truth, p, cand, radius)
    np.testing.assert_allclose(ig, ref_ig, atol=1e-9)
    np.testing.assert_allclose(seen, ref_seen, rtol=1e-9, atol=1e-12)
    assert ig.max() > 0.5  # the hypotheses disagree on some lines


def test_line_cache_returns_the_lines_it_would_traverse():
    b, _ = weighted_spheres()
    p = b.projected()
    _, cand = candidate_targets(b)
    cache = LineCache()
    for sub in (cand, cand[::3], cand[1::5]):
        got, want = cache.lines(p, sub), candidate_lines(p, sub)
        for name in ("targets", "approaches", "flats", "valid", "counts"):
            np.testing.assert_array_equal(getattr(got, name), getattr(want, name))


def test_repeats_and_effective_hypotheses_by_hand():
    contacts = [np.array([5, 5, 5]), None, np.array([7, 6, 5]), np.array([8, 5, 5]),
                np.array([5, 5, 6])]  # fmt: skip
    approaches = np.array([[1, 0, 0], [1, 0, 0], [1, 0.1, 0], [1, 0, 0], [0, 1, 0]], float)
    # touch 3 is 2 voxels from touch 1 along x, 5.7 deg apart: a repeat; touch 4 is 3 voxels
    # away from 1 but 1 from 3: a repeat; touch 5 is beside 1 but at 90 deg: not
    assert repeat_flags(contacts, approaches).tolist() == [False, False, True, True, False]
    assert effective_hypotheses([0.25] * 4) == pytest.approx(4.0)
    assert effective_hypotheses([0.5, 0.5, 0, 0]) == pytest.approx(2.0)
    assert effective_hypotheses([0.2, 0.6]) == pytest.approx(1 / (0.25**2 + 0.75**2))


def test_line_scoring_stops_re_touching_on_the_bundled_mug():
    # the README's main job, ideal probe: the target rule touches one patch of the mug again
    # and again; line scoring does not (issue: touches that teach)
    from core import load_object, prepare

    prep = prepare(load_object("mug"), resolution=40, n=100, seed=0)
    runs = {}
    for score in ("target", "line"):
        ex = explore(
            Belief(prep.hypotheses),
            prep.ground_truth,
            IdealProbe(prep.ground_truth),
            make_strategy("variance", score=score),
            touches=10,
            seed=0,
        )
        runs[score] = sum(r.repeat for r in ex.records)
    assert runs["target"] >= 5
    assert runs["line"] <= 1
