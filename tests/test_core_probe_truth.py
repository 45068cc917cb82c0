"""Ideal probe (ray cast) and the partial truth with conflict counting."""

import numpy as np
import pytest

from core import (
    GridError,
    GroundTruthError,
    IdealProbe,
    Observation,
    Outcome,
    PartialTruth,
    approach_line,
    traverse,
)


def slab():
    g = np.zeros((10, 10, 10), bool)
    g[:, :, :4] = True  # the lower 4 layers are occupied
    return g


def test_touch_from_above_contacts_top_layer():
    probe = IdealProbe(slab())
    assert probe.name == "ideal"
    obs = probe.touch(np.array([5, 5, 7]), np.array([0.0, 0.0, -1.0]), np.array([5, 5, 9]))
    assert obs.outcome == Outcome.CONTACT
    assert obs.contact_voxel.tolist() == [5, 5, 3]
    assert obs.path_voxels.tolist() == [[5, 5, z] for z in (9, 8, 7, 6, 5, 4)]


def test_miss_records_whole_line():
    probe = IdealProbe(slab())
    obs = probe.touch(np.array([5, 5, 7]), np.array([1.0, 0.0, 0.0]), None)
    assert obs.outcome == Outcome.MISS and obs.contact_voxel is None
    assert obs.path_voxels.tolist() == [[x, 5, 7] for x in range(10)]


def test_contact_is_first_occupied_voxel_on_random_lines():
    rng = np.random.default_rng(2)
    g = rng.random((8, 8, 8)) < 0.05
    probe = IdealProbe(g)
    for _ in range(200):
        t = rng.integers(0, 8, 3)
        a = rng.normal(size=3)
        obs = probe.touch(t, a, None)
        line = traverse(*approach_line(g.shape, t, a), g.shape)
        occ = g[tuple(line.T)]
        if occ.any():
            f = int(np.argmax(occ))
            assert obs.outcome == "contact" and obs.contact_voxel.tolist() == line[f].tolist()
            assert np.array_equal(obs.path_voxels, line[:f])
        else:
            assert obs.outcome == "miss" and np.array_equal(obs.path_voxels, line)
        assert not g[tuple(obs.path_voxels.T)].any()


def test_cast_arbitrary_line():
    obs = IdealProbe(slab()).cast([0.0, 0.5, 9.5], [1.0, 0.0, -1.0])
    assert obs.outcome == "contact" and obs.contact_voxel.tolist() == [5, 0, 3]  # z = 4 at x = 5.5


@pytest.mark.parametrize(
    "gt, match",
    [
        (np.zeros((4, 4, 4), bool), "empty"),
        (np.ones((4, 4, 4), np.uint8), "dtype uint8"),
        (np.ones((4, 4), bool), r"shape \(4, 4\)"),
    ],
)
def test_bad_ground_truth(gt, match):
    with pytest.raises(GroundTruthError, match=match):
        IdealProbe(gt)


def test_partial_truth_add_and_conflicts():
    t = PartialTruth((4, 4, 4))
    o1 = Observation(np.array([[0, 0, 0], [0, 0, 1]]), np.array([0, 0, 2]), "contact")
    assert t.add(o1) == 0 and len(t) == 3
    flat = np.ravel_multi_index(([0, 0, 0], [0, 0, 0], [0, 1, 2]), (4, 4, 4))
    assert t.indices.tolist() == sorted(flat.tolist())
    assert t.values.tolist() == [0.0, 0.0, 1.0]
    assert t.mask().sum() == 3 and t.mask()[0, 0, 2]
    # the same voxels again with the same values: no conflict
    assert t.add(o1) == 0
    # (0,0,2) now seen empty and (0,0,1) occupied: two flips, latest value kept
    o2 = Observation(np.array([[0, 0, 2], [1, 1, 1]]), np.array([0, 0, 1]), "contact")
    assert t.add(o2) == 2 and t.conflicts == 2 and len(t) == 4
    values = dict(zip(t.indices.tolist(), t.values.tolist(), strict=True))
    assert values[int(flat[1])] == 1.0 and values[int(flat[2])] == 0.0
    # an unreachable touch carries nothing
    assert t.add(Observation(np.zeros((0, 3)), None, "unreachable")) == 0 and len(t) == 4
    # outside the grid
    with pytest.raises(GridError, match=r"\[4, 0, 0\]"):
        t.add(Observation(np.array([[4, 0, 0]]), None, "miss"))
