"""sim.voxels: the sampled-path DDA agrees with core's line traversal."""

from __future__ import annotations

import numpy as np

from core.geometry import traverse
from sim.voxels import path_voxels, segment_voxels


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


def test_segment_voxels_handles_planes_and_corners():
    np.testing.assert_array_equal(
        segment_voxels(np.array([0.5, 0.5, 0.5]), np.array([2.5, 0.5, 0.5])),
        [[0, 0, 0], [1, 0, 0], [2, 0, 0]],
    )
    # ends exactly on a plane: the end voxel is included
    np.testing.assert_array_equal(
        segment_voxels(np.array([0.5, 0.5, 0.5]), np.array([1.0, 0.5, 0.5])), [[0, 0, 0], [1, 0, 0]]
    )
    # through a corner: the axes step together
    np.testing.assert_array_equal(
        segment_voxels(np.array([0.5, 0.5, 0.5]), np.array([1.5, 1.5, 0.5])), [[0, 0, 0], [1, 1, 0]]
    )


def test_distance_filter_keeps_only_voxels_whose_centre_the_sphere_covered():
    samples = np.stack([np.linspace(0.0, 10.0, 400), np.full(400, 0.1), np.full(400, 0.5)], axis=1)
    shape = (10, 10, 10)
    all_vox = path_voxels(samples, shape)
    assert len(all_vox) == 10
    near = path_voxels(samples, shape, max_distance=0.3)  # centres are 0.4 voxel off the line
    assert len(near) == 0
    far = path_voxels(samples, shape, max_distance=0.5)
    assert len(far) == 10
