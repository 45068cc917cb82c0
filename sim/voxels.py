"""Voxelising a sampled fingertip path (continuous voxel coordinates).

The fingertip centre is sampled once per physics step; consecutive samples
are joined by straight segments and every voxel a segment passes through is
listed (a 3-D DDA per segment, exact at voxel planes), in order.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

_EPS = 1e-9


def segment_voxels(u0: NDArray[np.float64], u1: NDArray[np.float64]) -> NDArray[np.int64]:
    """Voxels (K, 3) the segment u0 -> u1 (voxel coordinates) passes through, in order.

    Includes the voxels of both end points; where the segment crosses several
    planes at once (an edge or a corner) the axes step together.
    """
    u0 = np.asarray(u0, dtype=float)
    u1 = np.asarray(u1, dtype=float)
    d = u1 - u0
    v0 = np.floor(u0).astype(np.int64)
    v1 = np.floor(u1).astype(np.int64)
    if np.array_equal(v0, v1):
        return v0[None]
    ts = []
    for ax in range(3):
        if v1[ax] == v0[ax]:
            continue
        if d[ax] > 0:
            planes = np.arange(v0[ax] + 1, v1[ax] + 1, dtype=float)
        else:
            planes = np.arange(v0[ax], v1[ax], -1, dtype=float)
        ts.append((planes - u0[ax]) / d[ax])
    t = np.unique(np.round(np.concatenate(ts), 12))
    t = t[(t > _EPS) & (t < 1.0 - _EPS)] if t.size else t
    bounds = np.concatenate([[0.0], t, [1.0]])
    mids = 0.5 * (bounds[:-1] + bounds[1:])
    vox = np.floor(u0[None] + mids[:, None] * d[None]).astype(np.int64)
    keep = np.ones(len(vox), dtype=bool)
    keep[1:] = np.any(vox[1:] != vox[:-1], axis=1)
    vox = vox[keep]
    if not np.array_equal(
        vox[-1], v1
    ):  # the segment ends exactly on a plane: include the end voxel
        vox = np.concatenate([vox, v1[None]])
    return vox


def path_voxels(
    samples: NDArray[np.float64], shape: tuple[int, int, int], max_distance: float | None = None
) -> NDArray[np.int64]:
    """Ordered unique voxels (M, 3) inside the grid that a polyline passes through.

    Args:
        samples: (K, 3) points in continuous voxel coordinates, in travel order.
        shape: Grid shape.
        max_distance: If given (voxel units), keep only voxels whose centre is
            within this distance of the path (measured to the nearest sample,
            less half the largest sample spacing, so it is conservative): for a
            sphere of that radius such a voxel's centre was inside the sphere,
            so it is certainly empty.
    """
    u = np.asarray(samples, dtype=float).reshape(-1, 3)
    if u.shape[0] == 0:
        return np.zeros((0, 3), dtype=np.int64)
    vox_all = np.floor(u).astype(np.int64)
    change = np.flatnonzero(np.any(vox_all[1:] != vox_all[:-1], axis=1))
    pieces = [vox_all[:1]]
    for i in change:
        sv = segment_voxels(u[i], u[i + 1])
        pieces.append(sv)
    vox = np.concatenate(pieces)
    s = np.asarray(shape)
    inside = np.all((vox >= 0) & (vox < s), axis=1)
    if max_distance is not None and len(vox):
        from scipy.spatial import cKDTree

        spacing = float(np.linalg.norm(np.diff(u, axis=0), axis=1).max()) if len(u) > 1 else 0.0
        dist, _ = cKDTree(u).query(vox + 0.5)
        inside &= dist <= max_distance - 0.5 * spacing + 1e-9
    vox = vox[inside]
    if len(vox) == 0:
        return np.zeros((0, 3), dtype=np.int64)
    flat = np.ravel_multi_index(tuple(vox.T), tuple(shape))
    _, first = np.unique(flat, return_index=True)
    return vox[np.sort(first)]
