"""Contact patches: what a touch says about the surface around its contact point.

A point observation marks one voxel occupied. A *patch* observation (as
Act-VH and VISHAC add a disc of points per touch) also marks the voxels a
small disc of the tangent plane passes through as occupied, and the voxels
of a thin slab in front of that disc as empty: the fingertip came from that
side and the surface there faces it.

Everything here is in continuous voxel coordinates of the run's grid (voxel
``(i, j, k)`` spans ``[i, i+1) x [j, j+1) x [k, k+1)``); the caller converts
metres with the grid's pitch. The patch is exact for a planar surface and a
local approximation elsewhere: on a convex surface the tangent plane lies
outside the object by ``rho^2 / (2 R)`` at lateral distance ``rho`` from the
contact (R the radius of curvature), on a concave one the slab may cut into
it, which is why ``point`` stays the default.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from core.errors import ConfigError, GridError
from core.grid import Grid
from core.observation import Observation, Outcome, Probe, ProbeWrapper


@dataclass(frozen=True)
class Patch:
    """A contact patch's voxels (integer indices inside the grid).

    Attributes:
        occupied: (K, 3) voxels the disc of the tangent plane passes through.
        free: (L, 3) voxels entirely in front of the tangent plane (on the
            normal's side) within the slab and the disc's radius; disjoint from
            ``occupied``.
    """

    occupied: NDArray[np.int64]
    free: NDArray[np.int64]


def contact_patch(
    point: ArrayLike,
    normal: ArrayLike,
    radius: float,
    shape: tuple[int, int, int],
    *,
    slab: float = 1.0,
) -> Patch:
    """The patch of a contact at ``point`` with outward surface ``normal``.

    A voxel with centre ``c`` has signed height ``h = (c - p) . n`` over the
    tangent plane and lateral distance ``rho = |(c - p) - h n|`` from the
    contact. Its cube meets the plane iff ``|h| <= e`` with
    ``e = (|n_x| + |n_y| + |n_z|) / 2``, and lies in front of it iff ``h >= e``.
    Half-open, like the voxels themselves (a plane on a voxel boundary marks
    the voxel behind it, not the one in front):

    * occupied: ``-e <= h < e`` and ``rho <= radius``;
    * free: ``e <= h < e + slab`` and ``rho <= radius``.

    Args:
        point: (3,) contact point, continuous voxel coordinates.
        normal: (3,) outward surface normal (any length > 0; object axes = voxel axes).
        radius: Disc radius, voxels (>= 0).
        shape: Grid shape; voxels outside it are left out.
        slab: Thickness of the free slab in front of the plane, voxels (>= 0).

    Raises:
        GridError: A zero or non-finite normal, a negative radius or slab.
    """
    p = np.asarray(point, dtype=float).reshape(3)
    n = np.asarray(normal, dtype=float).reshape(3)
    length = float(np.linalg.norm(n))
    if not np.isfinite(length) or length < 1e-12 or not np.all(np.isfinite(p)):
        raise GridError(f"contact patch needs a finite point and a non-zero normal, got {p}, {n}")
    if not radius >= 0 or not slab >= 0:
        raise GridError(f"patch radius and slab must be >= 0 voxels, got {radius!r}, {slab!r}")
    n = n / length
    e = 0.5 * float(np.abs(n).sum())
    reach = float(radius) + e + float(slab) + 1.0
    lo = np.maximum(np.floor(p - reach).astype(np.int64), 0)
    hi = np.minimum(np.floor(p + reach).astype(np.int64) + 1, np.asarray(shape))
    empty = np.zeros((0, 3), dtype=np.int64)
    if np.any(hi <= lo):
        return Patch(empty, empty)
    axes = [np.arange(lo[i], hi[i]) for i in range(3)]
    vox = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    rel = vox + 0.5 - p
    h = rel @ n
    rho = np.linalg.norm(rel - h[:, None] * n, axis=1)
    near = rho <= float(radius) + 1e-9
    eps = 1e-9
    occupied = near & (h >= -e - eps) & (h < e - eps)
    free = near & (h >= e - eps) & (h < e + float(slab) - eps)
    return Patch(vox[occupied].astype(np.int64), vox[free].astype(np.int64))


class PatchingProbe(ProbeWrapper):
    """A probe whose contacts also observe a patch (``--observation patch``).

    Wraps any probe that reports ``contact_point`` and ``contact_normal``
    (object frame) in a contact's extras: the physical probe (from MuJoCo's
    contacts) or the ideal probe with a :class:`core.mesh_ray.MeshRay` (from
    the mesh at the ray's hit). Each contact gets :func:`contact_patch`'s
    voxels as ``patch_voxels`` / ``free_voxels``, and the extras
    ``patch_occupied`` / ``patch_free`` (how many). A contact without a point
    or normal (the ideal line grazed the voxels but missed the mesh) stays a
    point observation (``patch_free`` = ``patch_occupied`` = 0).

    Args:
        probe: The wrapped probe.
        grid: The run's grid.
        radius_m: Disc radius, metres (> 0; the default of the runs is the fingertip radius).
        slab_voxels: Thickness of the free slab in front of the disc, voxels.
    """

    def __init__(self, probe: Probe, grid: Grid, radius_m: float, slab_voxels: float = 1.0) -> None:
        if not radius_m > 0:
            raise ConfigError(f"patch radius must be > 0 metres, got {radius_m!r}")
        super().__init__(probe)
        self.grid = grid
        self.radius_m = float(radius_m)
        self.slab = float(slab_voxels)

    def touch(
        self,
        target: NDArray[np.int64],
        approach: NDArray[np.float64],
        start: NDArray[np.int64],
    ) -> Observation:
        obs = self.probe.touch(target, approach, start)
        if obs.outcome != Outcome.CONTACT:
            return obs
        point, normal = obs.extras.get("contact_point"), obs.extras.get("contact_normal")
        extras = dict(obs.extras)
        if point is None or normal is None:
            extras.update(patch_occupied=0, patch_free=0)
            return dataclasses.replace(obs, extras=extras)
        patch = contact_patch(
            self.grid.to_voxel_coords(np.asarray(point, dtype=float)),
            normal,
            self.radius_m / self.grid.pitch,
            self.grid.shape,
            slab=self.slab,
        )
        extras.update(patch_occupied=len(patch.occupied), patch_free=len(patch.free))
        return dataclasses.replace(
            obs, extras=extras, patch_voxels=patch.occupied, free_voxels=patch.free
        )
