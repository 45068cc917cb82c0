"""sim.evidence.path_voxels: the sampled fingertip path, voxelised with core's traversal."""

from __future__ import annotations

import numpy as np

from core.geometry import traverse, traverse_segments
from sim.evidence import path_voxels


def test_dense_samples_of_a_line_give_the_same_voxels_as_core_traverse():
    rng = np.random.default_rng(7)
    shape = (20, 20, 20)
    for _ in range(40):
        start = rng.uniform(0.2, 19.8, 3)
        start[rng.integers(3)] = 0.0  # on the grid face, like an entry point
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        if d[np.argmin(np.abs(start - 0))] < 0:
            d = -d
        ref = traverse(start, d, shape)
        if len(ref) < 3:
            continue
        length = 3.0 * len(ref)
        t = np.linspace(0.0, length, 500)
        samples = start[None] + t[:, None] * d[None]
        got = path_voxels(samples, shape)
        # every voxel of the ideal traversal, in order (brute-force reference from core)
        n = min(len(got), len(ref))
        assert n >= len(ref) - 1
        np.testing.assert_array_equal(got[:n], ref[:n])


def _two_samples(u0, u1):
    return path_voxels(np.array([u0, u1], dtype=float), (10, 10, 10))


def test_segments_handle_planes_and_corners():
    np.testing.assert_array_equal(
        _two_samples([0.5, 0.5, 0.5], [2.5, 0.5, 0.5]), [[0, 0, 0], [1, 0, 0], [2, 0, 0]]
    )
    # ends exactly on a plane: the end voxel is included (the end sample is in it)
    np.testing.assert_array_equal(
        _two_samples([0.5, 0.5, 0.5], [1.0, 0.5, 0.5]), [[0, 0, 0], [1, 0, 0]]
    )
    # through a corner: the axes step together
    np.testing.assert_array_equal(
        _two_samples([0.5, 0.5, 0.5], [1.5, 1.5, 0.5]), [[0, 0, 0], [1, 1, 0]]
    )


def test_core_segment_traversal_known_answers():
    starts = np.array([[0.5, 0.5, 0.5], [0.5, 0.5, 0.5], [0.5, 0.5, 0.5], [-1.0, 0.5, 0.5]])
    ends = np.array([[2.5, 0.5, 0.5], [1.0, 0.5, 0.5], [1.5, 1.5, 0.5], [0.5, 0.5, 0.5]])
    vox, counts = traverse_segments(starts, ends)
    np.testing.assert_array_equal(counts, [3, 2, 2, 2])
    np.testing.assert_array_equal(vox[0, :3], [[0, 0, 0], [1, 0, 0], [2, 0, 0]])
    # ends exactly on a plane: the end voxel is included
    np.testing.assert_array_equal(vox[1, :2], [[0, 0, 0], [1, 0, 0]])
    # through a corner: the axes step together
    np.testing.assert_array_equal(vox[2, :2], [[0, 0, 0], [1, 1, 0]])
    # not clipped to any grid
    np.testing.assert_array_equal(vox[3, :2], [[-1, 0, 0], [0, 0, 0]])
    # a fingertip step along (1, 1, -1) through a voxel corner, a few ulps off in floating
    # point (a real sampled path): the voxel touching only the corner's edge is listed too
    v, n = traverse_segments(
        [[0.9903777694319877, 0.9903777694319877, 38.009622230560225]],
        [[1.0081423931140416, 1.0081423931140416, 37.99185760688377]],
    )
    np.testing.assert_array_equal(v[0, : n[0]], [[0, 0, 38], [0, 0, 37], [1, 1, 37]])
    empty, k = traverse_segments(np.zeros((0, 3)), np.zeros((0, 3)))
    assert empty.shape == (0, 0, 3) and k.shape == (0,)


def test_segments_agree_with_core_line_traversal_away_from_edges():
    rng = np.random.default_rng(3)
    p0 = rng.uniform(0.0, 10.0, (50, 3))
    p1 = np.clip(p0 + rng.normal(size=(50, 3)) * 3.0, 0.0, 9.999)
    vox, counts = traverse_segments(p0, p1)
    for m in range(50):
        line = traverse(p0[m], p1[m] - p0[m], (10, 10, 10))
        np.testing.assert_array_equal(vox[m, : counts[m]], line[: counts[m]])


def test_distance_filter_keeps_only_voxels_whose_centre_the_sphere_covered():
    samples = np.stack([np.linspace(0.0, 10.0, 400), np.full(400, 0.1), np.full(400, 0.5)], axis=1)
    shape = (10, 10, 10)
    all_vox = path_voxels(samples, shape)
    assert len(all_vox) == 10
    near = path_voxels(samples, shape, max_distance=0.3)  # centres are 0.4 voxel off the line
    assert len(near) == 0
    far = path_voxels(samples, shape, max_distance=0.5)
    assert len(far) == 10
