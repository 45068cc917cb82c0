"""The voxel grid shared by every voxel array of a run.

Conventions (the same as trimesh's voxel transforms):

* Voxel ``(i, j, k)`` is a cube of edge ``pitch`` metres whose **centre** is at
  ``origin + pitch * (i, j, k)`` in the object's frame (metres).
* *Voxel coordinates* ``u`` are continuous: ``u = (p - origin) / pitch + 0.5``, so
  voxel ``i`` spans ``[i, i + 1)`` along each axis and its centre is ``i + 0.5``.
  The DDA traversal works in these coordinates.
* The grid is axis-aligned in the object's frame, so a direction in voxel
  coordinates is the same direction in the object's frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from core.errors import GridError

DEFAULT_RESOLUTION = 40
DEFAULT_SPAN = 32  # voxels spanned by the object's largest extent


@dataclass(frozen=True)
class Grid:
    """An axis-aligned cubic voxel grid.

    Attributes:
        shape: Number of voxels along x, y, z.
        origin: Centre of voxel (0, 0, 0) in the object frame, metres, shape (3,).
        pitch: Voxel edge length, metres.
    """

    shape: tuple[int, int, int]
    origin: tuple[float, float, float]
    pitch: float

    def __post_init__(self) -> None:
        shape = tuple(int(s) for s in self.shape)
        if len(shape) != 3 or min(shape) < 1:
            raise GridError(f"grid shape must be three positive integers, got {self.shape!r}")
        origin = tuple(float(o) for o in np.asarray(self.origin, dtype=float).reshape(-1))
        if len(origin) != 3 or not np.all(np.isfinite(origin)):
            raise GridError(f"grid origin must be 3 finite numbers (metres), got {self.origin!r}")
        pitch = float(self.pitch)
        if not np.isfinite(pitch) or pitch <= 0:
            raise GridError(f"grid pitch must be a positive number of metres, got {self.pitch!r}")
        object.__setattr__(self, "shape", shape)
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "pitch", pitch)

    # ------------------------------------------------------------------ construction
    @classmethod
    def cube(cls, resolution: int, origin: ArrayLike, pitch: float) -> Grid:
        """A ``resolution``^3 grid with the given voxel-(0,0,0) centre and pitch."""
        r = int(resolution)
        return cls((r, r, r), tuple(np.asarray(origin, dtype=float)), float(pitch))

    @classmethod
    def fit(
        cls,
        bounds: ArrayLike,
        resolution: int = DEFAULT_RESOLUTION,
        span: int = DEFAULT_SPAN,
    ) -> Grid:
        """Fit a cubic grid to axis-aligned bounds (2, 3) in metres.

        The pitch is chosen so the largest extent spans ``span`` voxels, and the
        bounds' centre sits at the grid's centre, leaving a margin of about
        ``(resolution - span) / 2`` voxels on every side (4 for the defaults).
        """
        b = np.asarray(bounds, dtype=float)
        if b.shape != (2, 3) or not np.all(np.isfinite(b)):
            raise GridError(f"bounds must be a finite (2, 3) array [min, max], got shape {b.shape}")
        extent = b[1] - b[0]
        if np.any(extent < 0) or extent.max() <= 0:
            raise GridError(f"bounds must have max >= min and a positive extent, got {b.tolist()}")
        r = int(resolution)
        if r < 4:
            raise GridError(f"resolution must be at least 4 voxels, got {resolution}")
        span = min(int(span), r)
        if span < 1:
            raise GridError(f"span must be a positive number of voxels, got {span}")
        pitch = float(extent.max()) / span
        centre = b.mean(axis=0)
        origin = centre - 0.5 * (r - 1) * pitch
        return cls((r, r, r), tuple(origin), pitch)

    # ------------------------------------------------------------------ properties
    @property
    def resolution(self) -> int:
        """Voxels along the first axis (grids here are cubic)."""
        return self.shape[0]

    @property
    def size(self) -> int:
        """Total number of voxels."""
        return int(np.prod(self.shape))

    @property
    def origin_array(self) -> NDArray[np.float64]:
        return np.asarray(self.origin, dtype=float)

    @property
    def centre(self) -> NDArray[np.float64]:
        """Centre of the grid in the object frame, metres."""
        return self.origin_array + 0.5 * (np.asarray(self.shape) - 1) * self.pitch

    @property
    def bounds(self) -> NDArray[np.float64]:
        """Outer corners of the grid (2, 3) in the object frame, metres."""
        lo = self.origin_array - 0.5 * self.pitch
        return np.stack([lo, lo + np.asarray(self.shape) * self.pitch])

    @property
    def transform(self) -> NDArray[np.float64]:
        """4x4 homogeneous transform from voxel index to object frame (trimesh's convention)."""
        t = np.eye(4)
        t[:3, :3] *= self.pitch
        t[:3, 3] = self.origin
        return t

    # ------------------------------------------------------------------ conversions
    def to_voxel_coords(self, points: ArrayLike) -> NDArray[np.float64]:
        """Object-frame points (..., 3) in metres -> continuous voxel coordinates (..., 3)."""
        p = np.asarray(points, dtype=float)
        return (p - self.origin_array) / self.pitch + 0.5

    def from_voxel_coords(self, coords: ArrayLike) -> NDArray[np.float64]:
        """Continuous voxel coordinates (..., 3) -> object-frame points in metres."""
        u = np.asarray(coords, dtype=float)
        return (u - 0.5) * self.pitch + self.origin_array

    def points_to_indices(self, points: ArrayLike) -> NDArray[np.int64]:
        """Object-frame points (..., 3) -> integer voxel indices (..., 3); may lie outside."""
        return np.floor(self.to_voxel_coords(points)).astype(np.int64)

    def indices_to_points(self, indices: ArrayLike) -> NDArray[np.float64]:
        """Voxel indices (..., 3) -> voxel centres in the object frame, metres."""
        i = np.asarray(indices, dtype=float)
        return self.origin_array + i * self.pitch

    def contains(self, indices: ArrayLike) -> NDArray[np.bool_]:
        """Whether integer voxel indices (..., 3) lie inside the grid."""
        i = np.asarray(indices)
        return np.all((i >= 0) & (i < np.asarray(self.shape)), axis=-1)

    def flat(self, indices: ArrayLike) -> NDArray[np.int64]:
        """Integer voxel indices (..., 3) -> flat (C-order) indices (...)."""
        i = np.asarray(indices, dtype=np.int64)
        return np.ravel_multi_index(tuple(np.moveaxis(i, -1, 0)), self.shape)

    def unflat(self, flat: ArrayLike) -> NDArray[np.int64]:
        """Flat indices (...) -> integer voxel indices (..., 3)."""
        return np.stack(np.unravel_index(np.asarray(flat, dtype=np.int64), self.shape), axis=-1)

    def voxel_centres(self) -> NDArray[np.float64]:
        """All voxel centres (R, R, R, 3) in the object frame, metres."""
        axes = [self.origin[d] + self.pitch * np.arange(self.shape[d]) for d in range(3)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)

    # ------------------------------------------------------------------ checks
    def check_array(self, array: np.ndarray, name: str, leading: int = 0) -> None:
        """Raise :class:`GridError` unless ``array.shape[leading:] == self.shape``."""
        if tuple(array.shape[leading:]) != self.shape:
            raise GridError(
                f"{name} has voxel shape {tuple(array.shape[leading:])}, expected the grid's {self.shape}"
            )

    def is_close(self, other: Grid, rtol: float = 1e-6) -> bool:
        """Same shape, and origin and pitch equal within ``rtol`` of the pitch."""
        return (
            self.shape == other.shape
            and abs(self.pitch - other.pitch) <= rtol * self.pitch
            and bool(np.all(np.abs(self.origin_array - other.origin_array) <= rtol * self.pitch))
        )

    def to_dict(self) -> dict:
        return {"shape": list(self.shape), "origin": list(self.origin), "pitch": self.pitch}

    @classmethod
    def from_dict(cls, d: dict) -> Grid:
        return cls(tuple(d["shape"]), tuple(d["origin"]), float(d["pitch"]))
