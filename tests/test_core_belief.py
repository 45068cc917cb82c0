"""Belief: combined shape, metrics with known answers, bad input."""

import numpy as np
import pytest

from core import Belief, ConfigError, HypothesisError, WeightError
from core.line_scores import weighted_occupancy
from core.lines import occupancy_table, packed_full, packed_occupancy


def two_voxel(a, b):
    """Two hypotheses over a 1x1x2 grid with values a and b (per voxel)."""
    return np.array([a, b], dtype=np.float32).reshape(2, 1, 1, 2)


def test_thesis_two_voxel_entropy_example():
    # both hypotheses 0.5 at a voxel -> both in the middle bin -> H = 0
    # one says 0, the other 1 -> two bins with mass 1/2 -> H = 1 bit
    b = Belief(two_voxel([0.5, 0.0], [0.5, 1.0]))
    h = b.entropy().reshape(-1)
    assert h[0] == pytest.approx(0.0, abs=1e-6)
    assert h[1] == pytest.approx(1.0, abs=1e-6)
    assert b.global_entropy() == pytest.approx(1.0, abs=1e-6)


def test_entropy_bins_and_weights():
    # three hypotheses with values in bins 0, 1, 2, weights 0.5, 0.25, 0.25
    h = np.array([0.1, 0.5, 0.9], dtype=np.float32).reshape(3, 1, 1, 1)
    b = Belief(h, weights=[0.5, 0.25, 0.25])
    expected = -(0.5 * np.log2(0.5) + 2 * 0.25 * np.log2(0.25))
    assert b.entropy().item() == pytest.approx(expected, abs=1e-6)
    # bin edges: 1/3 belongs to the middle bin, 2/3 to the top bin
    e = Belief(np.array([1 / 3, 2 / 3], dtype=np.float64).reshape(2, 1, 1, 1))
    assert e.entropy().item() == pytest.approx(1.0, abs=1e-6)


def test_weighted_mean_and_variance_by_hand():
    h = np.array([0.0, 1.0, 0.5], dtype=np.float32).reshape(3, 1, 1, 1)
    w = np.array([0.2, 0.6, 0.2])
    b = Belief(h, weights=w, mode="unnormalized")
    p = w / w.sum()
    m = 0.0 * p[0] + 1.0 * p[1] + 0.5 * p[2]  # 0.7
    var = (
        p[0] * (0 - m) ** 2 + p[1] * (1 - m) ** 2 + p[2] * (0.5 - m) ** 2
    )  # 0.2*0.49 + 0.6*0.09 + 0.2*0.04 = 0.16
    assert m == pytest.approx(0.7)
    assert b.mean().item() == pytest.approx(m)
    assert b.variance().item() == pytest.approx(var)
    assert var == pytest.approx(0.16)


def test_variance_and_combined_on_constant_and_varying_voxels():
    # voxel 0: all 0; voxel 1: all 1; voxel 2: all 0.5 (a soft constant); voxel 3: 0 / 1 / 1;
    # more voxels than one column block, so the padded columns and the scatter are exercised
    rng = np.random.default_rng(3)
    h = rng.random((3, 5, 5, 6)).astype(np.float32)  # 150 voxels
    flat = h.reshape(3, -1)
    flat[:, 0], flat[:, 1], flat[:, 2] = 0.0, 1.0, 0.5
    flat[:, 3] = [0.0, 1.0, 1.0]
    flat[:, 4:40] = 1.0  # many all-one voxels: they share one column's value
    w = np.array([0.25, 0.5, 0.25])
    var = Belief(h, weights=w).variance().reshape(-1)
    assert var[0] == 0.0 and var[1] == 0.0 and var[2] == pytest.approx(0.0, abs=1e-15)
    assert var[3] == pytest.approx(0.25 * 0.75)  # Bernoulli(0.75)
    assert np.all(var[4:40] == var[1])
    s = flat.astype(np.float64)
    m = w @ s
    brute = np.maximum(w @ (s * s) - m * m, 0.0)
    np.testing.assert_allclose(var, brute, rtol=0, atol=1e-15)
    # the combined shape from the same columns
    c = Belief(h, weights=w).combined().reshape(-1)
    assert c[0] == 0.0 and c[1] == pytest.approx(1.0) and np.all(c[4:40] == c[1])
    assert c[3] == pytest.approx(0.75) and c[2] == pytest.approx(0.5)
    np.testing.assert_allclose(c, m, rtol=0, atol=1e-15)
    # no voxel where every hypothesis is 0: the padding columns are zeros all the same
    g = np.clip(h, 0.05, 1.0)
    gs = g.reshape(3, -1).astype(np.float64)
    gm = w @ gs
    bg = Belief(g, weights=w)
    np.testing.assert_allclose(bg.combined().reshape(-1), gm, rtol=0, atol=1e-15)
    np.testing.assert_allclose(
        bg.variance().reshape(-1), np.maximum(w @ (gs * gs) - gm * gm, 0.0), rtol=0, atol=1e-15
    )


def test_combined_modes():
    # the thesis's union example: three disjoint hypotheses at weight 1 give their union
    h = np.zeros((3, 1, 1, 3), dtype=np.float32)
    for i in range(3):
        h[i, 0, 0, i] = 1.0
    u = Belief(h, weights=[1.0, 1.0, 1.0], mode="unnormalized")
    assert np.array_equal(u.projected().reshape(-1), [True, True, True])
    n = Belief(h, weights=[1.0, 1.0, 1.0], mode="normalized")  # rescaled to 1/3 each
    assert n.weights.sum() == pytest.approx(1.0)
    assert not n.projected().any()
    # at the start both modes give the plain mean (eq. 6)
    a = Belief(h)
    b = Belief(h, mode="unnormalized")
    assert np.allclose(a.combined(), h.mean(axis=0))
    assert np.allclose(b.combined(), h.mean(axis=0))


def test_with_weights_shares_hypotheses():
    h = np.random.default_rng(0).random((4, 3, 3, 3)).astype(np.float32)
    b = Belief(h)
    c = b.with_weights([0.1, 0.2, 0.3, 0.4])
    assert c.hypotheses is b.hypotheses
    assert np.allclose(c.weights, [0.1, 0.2, 0.3, 0.4])
    assert np.allclose(b.weights, 0.25)


def test_bool_and_float64_accepted():
    h = np.zeros((2, 2, 2, 2), dtype=bool)
    assert Belief(h).hypotheses.dtype == np.float32
    assert Belief(h.astype(np.float64)).hypotheses.dtype == np.float32


@pytest.mark.parametrize(
    "array, match",
    [
        (np.zeros((2, 3, 3), np.float32), r"shape \(2, 3, 3\)"),
        (np.zeros((2, 3, 3, 3), np.int64), "dtype int64"),
        (np.full((2, 3, 3, 3), np.nan, np.float32), "NaN"),
        (np.full((2, 3, 3, 3), 1.5, np.float32), r"\[1.5, 1.5\]"),
        (np.full((2, 3, 3, 3), -0.1, np.float32), r"\[-0.1"),
    ],
)
def test_bad_hypotheses(array, match):
    with pytest.raises(HypothesisError, match=match):
        Belief(array)


@pytest.mark.parametrize(
    "weights, match",
    [
        ([0.5, 0.5, 0.0], r"shape \(3,\), expected \(2,\)"),
        ([0.5, 1.5], r"\[0.5, 1.5\]"),
        ([np.nan, 0.5], "NaN"),
        ([0.0, 0.0], "all zero"),
        ([-0.1, 0.5], r"\[-0.1"),
    ],
)
def test_bad_weights(weights, match):
    h = np.zeros((2, 2, 2, 2), np.float32)
    with pytest.raises(WeightError, match=match):
        Belief(h, weights=weights)


def test_bad_mode():
    with pytest.raises(ConfigError, match="'softmax'"):
        Belief(np.zeros((1, 2, 2, 2), np.float32), mode="softmax")


def test_entropy_tables_group_voxels_by_their_bin_pattern_as_numpys_column_unique_does():
    from core.belief import EntropyTables, bin_edges

    rng = np.random.default_rng(0)
    flat = (rng.random((30, 4000)) ** 2).astype(np.float32)
    flat[:, :1000] = flat[:, :1]  # many voxels with one shared pattern
    tables = EntropyTables.build(flat, 3)
    b = np.zeros(flat.shape, np.int8)
    for edge in bin_edges(3):
        b += (flat >= edge).astype(np.int8)
    uniq, pattern, counts = np.unique(
        b[:, tables.voxels], axis=1, return_inverse=True, return_counts=True
    )
    np.testing.assert_array_equal(tables.pattern, np.asarray(pattern).reshape(-1))
    np.testing.assert_array_equal(tables.counts, counts)
    for k, member in zip((1, 2), tables.members, strict=True):
        np.testing.assert_array_equal(member, (uniq == k).astype(np.float32))


def test_the_combined_shape_is_computed_once_per_weights_and_read_only():
    rng = np.random.default_rng(3)
    h = rng.random((5, 4, 4, 4)).astype(np.float32)
    b = Belief(h, weights=[0.1, 0.2, 0.3, 0.25, 0.15])
    c = b.combined()
    by_hand = np.tensordot(b.weights, h.astype(np.float64), axes=1)
    np.testing.assert_allclose(c, by_hand, rtol=0, atol=1e-12)
    assert b.combined() is c  # kept
    with pytest.raises(ValueError):
        c[0, 0, 0] = 1.0  # callers cannot change what the next caller reads
    other = b.with_weights([0.5, 0.0, 0.0, 0.5, 0.0])
    assert other.combined() is not c
    np.testing.assert_array_equal(b.combined(), c)  # the first belief's is unchanged
    # weights changed in place (not an API, but never served stale)
    b.weights[:] = [0.0, 0.0, 0.0, 0.0, 1.0]
    np.testing.assert_array_equal(b.combined(), h[4].astype(np.float64))


def test_with_hypotheses_keeps_weights_and_builds_its_own_tables():
    rng = np.random.default_rng(0)
    h = rng.random((5, 4, 4, 4)).astype(np.float32)
    b = Belief(h, [0.1, 0.2, 0.3, 0.2, 0.2])
    b.combined()  # fills the tables of the first hypotheses
    h2 = h.copy()
    h2[:, 1, 1, 1] = 1.0
    new = b.with_hypotheses(h2)
    again = Belief(h2, b.weights)  # what the full constructor gives
    # the weights as the constructor takes them (normalised again), bit for bit
    assert np.array_equal(new.weights, again.weights) and new.mode == b.mode
    np.testing.assert_array_equal(new.combined(), again.combined())
    np.testing.assert_array_equal(new.variance(), again.variance())
    assert new.global_entropy() == again.global_entropy()
    assert b.combined()[1, 1, 1] != new.combined()[1, 1, 1]  # the old belief kept its own
    with pytest.raises(HypothesisError, match="float32"):
        b.with_hypotheses(h2.astype(np.float64))
    with pytest.raises(HypothesisError, match="shape"):
        b.with_hypotheses(h2[:, :3])


def test_build_tables_builds_another_beliefs_tables_now():
    """``build_tables(old.table_builders())`` builds every table the old belief had, for the
    new hypotheses, at once and by the same computations: each equal, bit for bit, to the
    table a fresh belief of those hypotheses builds when asked; tables the old belief never
    built stay unbuilt."""
    rng = np.random.default_rng(3)
    h = rng.random((12, 6, 6, 6)).astype(np.float32)
    h[:, :2] = 0.0  # all-zero and all-one voxels: the columns' special cases
    h[:, -1] = 1.0
    b = Belief(h)
    b.variance()
    b.global_entropy()
    packed_occupancy(b)
    weighted_occupancy(b)
    h2 = h.copy()
    h2[:5, 2:4, 2:4, 2:4] = rng.random((5, 2, 2, 2)).astype(np.float32)
    h2[:, 0, 0, 0] = 0.7  # an all-zero voxel that varies now
    built = list(b._cache)
    new = b.with_hypotheses(h2)
    assert not new._cache  # built when asked for
    new.build_tables(b.table_builders())
    assert [key for key, _ in b.table_builders()] == built
    assert list(new._cache) == built  # the same tables, already there
    assert "occupancy_vn" not in new._cache  # never asked for by the old belief
    fresh = Belief(h2)
    np.testing.assert_array_equal(new.variance(), fresh.variance())
    np.testing.assert_array_equal(new.combined(), fresh.combined())
    assert new.global_entropy() == fresh.global_entropy()
    np.testing.assert_array_equal(packed_occupancy(new), packed_occupancy(fresh))
    np.testing.assert_array_equal(packed_full(new), packed_full(fresh))
    np.testing.assert_array_equal(weighted_occupancy(new), weighted_occupancy(fresh))
    np.testing.assert_array_equal(occupancy_table(new), occupancy_table(fresh))
    # and none of them is the old belief's
    assert new.combined()[0, 0, 0] != b.combined()[0, 0, 0]
    assert all(new._cache[k][0] is not b._cache[k][0] for k in built)
