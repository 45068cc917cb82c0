"""What a touch's readings say: the voxels the fingertip swept, and how far the object moved.

:func:`path_voxels` voxelises the fingertip centre's sampled path (forward
kinematics) into the voxels its sphere certainly emptied (:func:`filtered_path` first
averages noisy samples); :func:`pose_change`
measures an object's motion between two poses; :func:`implausible` says why a touch's
evidence cannot be true.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from core.choices import ObjectMode
from core.geometry import traverse_segments
from core.observation import Outcome
from sim.contacts import penetration
from sim.watch import TouchWatch


def path_voxels(
    samples: ArrayLike, shape: tuple[int, int, int], max_distance: float | None = None
) -> NDArray[np.int64]:
    """Ordered unique voxels (M, 3) inside the grid that a sampled polyline passes through.

    The first sample's voxel, then for consecutive samples in different
    voxels the voxels of the segment joining them
    (:func:`core.geometry.traverse_segments`), in travel order.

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
    seg, counts = traverse_segments(u[change], u[change + 1])
    listed = np.arange(seg.shape[1])[None, :] < counts[:, None]
    vox = np.concatenate([vox_all[:1], seg[listed]])
    s = np.asarray(shape)
    inside = np.all((vox >= 0) & (vox < s), axis=1)
    if max_distance is not None and len(vox):
        spacing = float(np.linalg.norm(np.diff(u, axis=0), axis=1).max()) if len(u) > 1 else 0.0
        dist, _ = cKDTree(u).query(vox + 0.5)
        inside &= dist <= max_distance - 0.5 * spacing + 1e-9
    vox = vox[inside]
    if len(vox) == 0:
        return np.zeros((0, 3), dtype=np.int64)
    flat = np.ravel_multi_index(tuple(vox.T), tuple(shape))
    _, first = np.unique(flat, return_index=True)
    return vox[np.sort(first)]


def filtered_path(samples: ArrayLike, steps: int) -> tuple[NDArray[np.float64], float]:
    """The sampled fingertip positions (K, 3) after a trailing moving average of ``steps``
    samples, and how much less than the fingertip's radius to trust them by (same unit).

    With noisy joint readings the sampled positions jump by more than the fingertip's radius
    from one physics step to the next, and :func:`path_voxels`'s conservative rule (the
    radius less half the largest step) then keeps no voxel at all. The mean of the last
    ``steps`` positions jumps ``steps`` times less from step to step and is off by about
    ``sqrt(steps)`` times less; on a straight approach it lags the fingertip along its own
    path (toward where it has already been: the safe side). The first ``steps - 1`` entries,
    whose window is not yet full, take the first full window's mean. The margin is three
    standard errors of the mean, ``3 sigma / sqrt(steps)``, with ``sigma`` the readings' own
    noise measured from their step-to-step jumps (``rms |u_{t+1} - u_t| / sqrt(2)``; the motion
    itself adds to it, so it errs large). ``steps`` 1: the samples as they are, no margin.
    """
    u = np.asarray(samples, dtype=np.float64).reshape(-1, 3)
    k = int(steps)
    if k <= 1 or len(u) < 2:
        return u, 0.0
    sigma = float(np.sqrt(np.mean(np.sum(np.diff(u, axis=0) ** 2, axis=1)) / 2.0))
    margin = 3.0 * sigma / float(np.sqrt(k))
    if len(u) < k:  # no full window: the mean of all of them, everywhere
        return np.broadcast_to(u.mean(axis=0), u.shape).copy(), margin
    csum = np.cumsum(np.vstack([np.zeros((1, 3)), u]), axis=0)
    full = (csum[k:] - csum[:-k]) / k  # the means of samples t-k+1..t, t = k-1 .. K-1
    return np.vstack([np.repeat(full[:1], k - 1, axis=0), full]), margin


def pose_change(a: NDArray[np.float64], b: NDArray[np.float64]) -> tuple[float, float]:
    """Translation (mm) and rotation angle (degrees) from pose ``a`` to pose ``b`` (4x4)."""
    rel = a[:3, :3].T @ b[:3, :3]
    ang = np.degrees(np.arccos(np.clip((np.trace(rel) - 1) / 2, -1.0, 1.0)))
    return float(1000 * np.linalg.norm(b[:3, 3] - a[:3, 3])), float(ang)


#: Tilted this far from its settled pose, or this far below it: toppled or fallen (deg, mm)
TOPPLED_DEG = 30.0
FALLEN_MM = 20.0


def toppled(settled: NDArray[np.float64], pose: NDArray[np.float64]) -> bool:
    """Has a free object toppled (tilted) or fallen (dropped) from its ``settled`` pose (4x4)?"""
    up0, up = settled[:3, 2], pose[:3, 2]
    tilt = np.degrees(np.arccos(np.clip(float(up0 @ up), -1.0, 1.0)))
    drop = 1000 * (settled[2, 3] - pose[2, 3])
    return bool(tilt > TOPPLED_DEG or drop > FALLEN_MM)


def reset_reason(
    grid_pose: NDArray[np.float64],
    pose: NDArray[np.float64],
    track_object: bool,
    moved_mm: float,
    moved_deg: float,
) -> str:
    """Why a free object at ``pose`` must be put back to where the grid is (``""``: it need not).

    Toppled or fallen (:func:`toppled`); or, when the robot does not track the
    object, more than ``moved_mm`` / ``moved_deg`` from ``grid_pose``: the next
    touch would observe in a frame the object has left.
    """
    if toppled(grid_pose, pose):
        return "toppled or fallen"
    drift_mm, drift_deg = pose_change(grid_pose, pose)
    if not track_object and (drift_mm > moved_mm or drift_deg > moved_deg):
        return f"moved {drift_mm:.1f} mm / {drift_deg:.1f} deg from the grid's pose"
    return ""


#: Evidence that cannot be true ends a touch ``unstable`` with free space only up to where the
#: fingertip first met the object and no contact voxel: a fingertip-object force above
#: max(FORCE_CEILING_N, FORCE_CEILING_FACTOR x the threshold), a robot geom more than
#: PENETRATION_M inside anything at the end of the touch, or a miss on a fixed object that
#: the fingertip met (a detector so late the fingertip went through)
FORCE_CEILING_N = 20.0
FORCE_CEILING_FACTOR = 10.0
PENETRATION_M = 2e-3


def implausible(outcome: Outcome, watch: TouchWatch, force_threshold: float) -> str:
    """Why a touch's evidence cannot be true, or "": the fingertip-object force passed
    the ceiling (:data:`FORCE_CEILING_FACTOR` times the threshold, at least
    :data:`FORCE_CEILING_N`, newtons), a robot geom ended more than :data:`PENETRATION_M`
    metres inside something, or the fingertip met the fixed object and the touch still ended
    as a miss (a late detector)."""
    ceiling = max(FORCE_CEILING_N, FORCE_CEILING_FACTOR * force_threshold)
    if watch.max_force > ceiling:
        return f"the fingertip pushed at {watch.max_force:.1f} N, over the {ceiling:g} N ceiling"
    deep = penetration(watch.scene, depth=PENETRATION_M)
    if deep and outcome != Outcome.OBSTRUCTED:
        return f"{deep} by more than {1000 * PENETRATION_M:g} mm"
    if (
        outcome == Outcome.MISS
        and watch.first_met is not None
        and watch.scene.object_mode == ObjectMode.FIXED
    ):
        return f"the fingertip met the object ({watch.max_force:.2f} N) but detected no contact"
    return ""
