"""sim.evidence.path_voxels: the sampled fingertip path, voxelised with core's traversal."""

from __future__ import annotations

import numpy as np
import pytest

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


def test_filtered_path_by_hand():
    from sim.evidence import filtered_path

    u = np.array([[0.0, 0, 0], [1.0, 0, 0], [2.0, 0, 0], [6.0, 0, 0]])
    same, margin = filtered_path(u, 1)
    assert same is not None and np.array_equal(same, u) and margin == 0.0
    mean, margin = filtered_path(u, 2)
    # full windows: (0+1)/2, (1+2)/2, (2+6)/2; the first entry takes the first full window's
    np.testing.assert_allclose(mean[:, 0], [0.5, 0.5, 1.5, 4.0])
    assert mean.shape == u.shape
    # sigma = rms of the steps (1, 1, 4) / sqrt(2) = sqrt(6 / 2); margin 3 sigma / sqrt(2)
    assert margin == pytest.approx(3.0 * np.sqrt(6.0 / 2.0) / np.sqrt(2.0))
    short, _ = filtered_path(u, 10)  # no full window: the mean of all, everywhere
    np.testing.assert_allclose(short, np.tile(u.mean(axis=0), (4, 1)))


def test_filtered_noisy_path_keeps_only_voxels_the_true_path_emptied():
    from sim.evidence import filtered_path

    # a straight approach sampled every 0.05 voxel, each sample off by N(0, 1.5 voxels) per
    # axis: the raw samples jump by more than the 1.4-voxel radius and keep nothing
    rng = np.random.default_rng(3)
    n = 2000
    true = np.stack([np.linspace(2.0, 30.0, n), np.full(n, 16.3), np.full(n, 16.6)], axis=1)
    noisy = true + rng.normal(scale=1.5, size=true.shape)
    shape, radius = (40, 40, 40), 1.4
    raw = path_voxels(noisy, shape, max_distance=radius)
    assert len(raw) == 0
    mean, margin = filtered_path(noisy, 200)
    kept = path_voxels(mean, shape, max_distance=radius - margin)
    # the true sphere's sweep: every voxel whose centre came within the radius of the path
    truth = {tuple(v) for v in path_voxels(true, shape, max_distance=radius)}
    assert len(kept) >= 10
    assert {tuple(v) for v in kept} <= truth
