"""Surface metrics beside the Jaccard: Chamfer distance and F-score against the mesh.

Definitions (the results files' ``chamfer_mm`` and ``fscore``):

* ``A``: the centres of the projected shape's surface voxels (``P = 1`` with a
  6-neighbour ``P = 0``, :func:`core.geometry.surface_voxels`), object frame;
* ``B``: ``SURFACE_SAMPLES`` points sampled uniformly on the ground-truth mesh's
  surface (trimesh, seed 0, so every run of an object uses the same points);
* ``chamfer_mm = 1000 (mean_a min_b |a - b| + mean_b min_a |a - b|) / 2``, the
  symmetric mean nearest-neighbour distance in millimetres;
* ``fscore`` at threshold ``tau`` (default one voxel pitch): precision = the
  fraction of ``A`` within ``tau`` of ``B``, recall = the fraction of ``B``
  within ``tau`` of ``A``, ``F = 2 P R / (P + R)`` (0 when both are 0).

An empty projected shape has no surface: Chamfer is infinite and F is 0.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import trimesh
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from core.geometry import surface_voxels
from core.grid import Grid

#: points sampled on the ground-truth mesh surface
SURFACE_SAMPLES = 4096


def chamfer_and_fscore(
    points_a: ArrayLike, points_b: ArrayLike, threshold: float, tree_b: cKDTree | None = None
) -> tuple[float, float]:
    """Symmetric Chamfer distance (same unit as the points) and F-score at ``threshold``
    (``tree_b``: a k-d tree of ``points_b`` already built)."""
    a = np.asarray(points_a, dtype=np.float64).reshape(-1, 3)
    b = np.asarray(points_b, dtype=np.float64).reshape(-1, 3)
    if a.shape[0] == 0 or b.shape[0] == 0:
        return float("inf"), 0.0
    d_ab, _ = (cKDTree(b) if tree_b is None else tree_b).query(a)
    return _chamfer_and_fscore(np.asarray(d_ab, dtype=np.float64), a, b, threshold)


def _chamfer_and_fscore(
    d_ab: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64], threshold: float
) -> tuple[float, float]:
    """:func:`chamfer_and_fscore` given ``d_ab``, each point of ``a``'s distance to ``b``."""
    d_ba, _ = cKDTree(a).query(b)
    chamfer = 0.5 * (float(d_ab.mean()) + float(d_ba.mean()))
    precision = float(np.mean(d_ab <= threshold))
    recall = float(np.mean(d_ba <= threshold))
    f = 0.0 if precision + recall == 0 else 2 * precision * recall / (precision + recall)
    return chamfer, f


@dataclass(frozen=True)
class SurfaceScorer:
    """Chamfer (mm) and F-score of projected shapes on ``grid`` against one mesh's surface.

    Attributes:
        grid: The run's grid (voxel centres in the mesh's frame).
        surface: (S, 3) points on the ground-truth surface, metres.
        threshold_m: The F-score's distance threshold, metres.
    """

    grid: Grid
    surface: NDArray[np.float64]
    threshold_m: float

    @classmethod
    def of(
        cls, mesh: trimesh.Trimesh, grid: Grid, threshold_m: float | None = None
    ) -> SurfaceScorer:
        """The scorer of ``mesh`` on ``grid`` (threshold: one voxel pitch by default)."""
        points, _ = trimesh.sample.sample_surface(mesh, SURFACE_SAMPLES, seed=0)
        tau = grid.pitch if threshold_m is None else float(threshold_m)
        return cls(grid, np.asarray(points, dtype=np.float64), tau)

    def __call__(self, projected: NDArray[np.bool_]) -> tuple[float, float]:
        """``(chamfer_mm, fscore)`` of a projected shape (R, R, R) bool.

        A voxel centre's distance to the surface samples is queried once per scorer and
        kept: the next touch's projected surface is mostly the same voxels (the same
        query, the same value).
        """
        idx = np.argwhere(surface_voxels(projected))
        centres = self.grid.indices_to_points(idx)
        if centres.shape[0] == 0:
            return float("inf"), 0.0
        flat = np.asarray(np.ravel_multi_index(tuple(idx.T), projected.shape), dtype=np.int64)
        known = self._to_surface
        d_ab = known[flat]
        new = np.isnan(d_ab)
        if new.any():
            d_new, _ = self._tree.query(centres[new])
            d_ab[new] = d_new
            known[flat[new]] = d_new
        chamfer, f = _chamfer_and_fscore(d_ab, centres, self.surface, self.threshold_m)
        return chamfer * 1000.0, f

    @functools.cached_property
    def _to_surface(self) -> NDArray[np.float64]:
        """Flat (V,) distance of each voxel centre to the nearest surface sample, NaN until
        a projected surface first holds the voxel."""
        return np.full(int(np.prod(self.grid.shape)), np.nan)

    @functools.cached_property
    def _tree(self) -> cKDTree:
        """The surface points' k-d tree, built once per scorer (every touch queries it)."""
        return cKDTree(self.surface)
