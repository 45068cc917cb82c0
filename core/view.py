"""A single depth view of an object: pinhole camera, depth image, seen surface, free space.

This is what the hypothesis generator gets instead of the mesh. Everything is in
the object's frame (metres). The camera looks along ``target - position``;
image rows run top to bottom, columns left to right; pixel ``(row, col)``'s ray
passes through the pixel centre.

* ``depth`` (H, W): distance along the optical axis (z-depth, metres) of the
  first surface hit, NaN where the ray misses the object.
* ``points`` (P, 3): the hit points (one per hit pixel, row-major order).
* ``view_occupied`` (R, R, R): voxels containing a hit point.
* ``view_free`` (R, R, R): voxels seen entirely in front of the surface, a
  conservative rule: a voxel is free only if its whole image footprint (the
  pixels its eight corners project into, grown by one pixel) lies inside the
  image, and every one of those pixels saw the surface (or nothing) farther
  than the voxel's farthest corner plus half a pitch. So every camera ray near
  the voxel passes it entirely before its hit, and a voxel whose centre is
  inside the object is never free. Voxels in ``view_occupied`` are never free.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from core.errors import ConfigError
from core.grid import Grid

DEFAULT_ELEVATION_DEG = 30.0
DEFAULT_DISTANCE_FACTOR = 2.5
DEFAULT_IMAGE = 96
#: version of the view's rules (part of the prepare cache key); 2: conservative free space
VIEW_VERSION = 2
FREE_MARGIN_VOXELS = 0.5  # the surface must be this far (voxels) behind a free voxel
FREE_FOOTPRINT_GROW = 1  # pixels added around a voxel's projected footprint


@dataclass(frozen=True)
class Camera:
    """A pinhole camera in the object frame.

    Attributes:
        position: Optical centre (3,), metres.
        target: A point the optical axis passes through (3,), metres.
        up: Approximate up direction (3,); the image's up is its component
            orthogonal to the optical axis.
        fov_deg: Vertical field of view, degrees.
        width, height: Image size in pixels.
    """

    position: tuple[float, float, float]
    target: tuple[float, float, float]
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    fov_deg: float = 40.0
    width: int = DEFAULT_IMAGE
    height: int = DEFAULT_IMAGE

    def __post_init__(self) -> None:
        for name in ("position", "target", "up"):
            v = np.asarray(getattr(self, name), dtype=float).reshape(-1)
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                raise ConfigError(
                    f"camera {name} must be 3 finite numbers, got {getattr(self, name)!r}"
                )
            object.__setattr__(self, name, tuple(float(x) for x in v))
        if not 0.0 < float(self.fov_deg) < 179.0:
            raise ConfigError(f"camera fov_deg must be in (0, 179) degrees, got {self.fov_deg!r}")
        if int(self.width) < 1 or int(self.height) < 1:
            raise ConfigError(
                f"camera image must be at least 1x1 pixels, got {self.width}x{self.height}"
            )
        f = np.subtract(self.target, self.position)
        if np.linalg.norm(f) == 0:
            raise ConfigError("camera position and target coincide")
        if np.linalg.norm(np.cross(f, self.up)) < 1e-9 * np.linalg.norm(f) * np.linalg.norm(
            self.up
        ):
            raise ConfigError("camera up vector is parallel to the viewing direction")
        object.__setattr__(self, "fov_deg", float(self.fov_deg))
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))

    @property
    def basis(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """(forward, right, up) orthonormal vectors of the camera in the object frame."""
        f = np.subtract(self.target, self.position)
        f = f / np.linalg.norm(f)
        r = np.cross(f, self.up)
        r /= np.linalg.norm(r)
        u = np.cross(r, f)
        return f, r, u

    @property
    def tan_half(self) -> tuple[float, float]:
        """tan of the half field of view, (horizontal, vertical)."""
        ty = float(np.tan(np.deg2rad(self.fov_deg) / 2))
        return ty * self.width / self.height, ty

    def rays(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Ray origins and unit directions (H*W, 3), row-major over the image."""
        f, r, u = self.basis
        tx, ty = self.tan_half
        cols = ((np.arange(self.width) + 0.5) / self.width * 2 - 1) * tx
        rows = (1 - (np.arange(self.height) + 0.5) / self.height * 2) * ty
        x, y = np.meshgrid(cols, rows)  # (H, W)
        d = f[None, :] + x.reshape(-1, 1) * r[None, :] + y.reshape(-1, 1) * u[None, :]
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        o = np.broadcast_to(np.asarray(self.position), d.shape).copy()
        return o, d

    def project(self, points: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Object-frame points (..., 3) -> continuous pixel coords (..., 2) as (row, col), z-depth (...).

        Pixel ``(i, j)`` covers rows ``[i, i+1)`` and columns ``[j, j+1)``; points
        behind the camera get depth <= 0 (their pixel coordinates are meaningless).
        """
        f, r, u = self.basis
        tx, ty = self.tan_half
        p = np.asarray(points, dtype=float) - np.asarray(self.position)
        z = p @ f
        zs = np.where(np.abs(z) < 1e-12, 1e-12, z)
        col = ((p @ r) / zs / tx + 1) / 2 * self.width
        row = (1 - (p @ u) / zs / ty) / 2 * self.height
        return np.stack([row, col], axis=-1), z

    def to_dict(self) -> dict:
        return {
            "position": list(self.position),
            "target": list(self.target),
            "up": list(self.up),
            "fov_deg": self.fov_deg,
            "width": self.width,
            "height": self.height,
        }

    @classmethod
    def from_dict(cls, d: dict) -> Camera:
        return cls(
            tuple(d["position"]),
            tuple(d["target"]),
            tuple(d.get("up", (0, 0, 1))),
            float(d.get("fov_deg", 40.0)),
            int(d.get("width", DEFAULT_IMAGE)),
            int(d.get("height", DEFAULT_IMAGE)),
        )


def default_camera(
    bounds: ArrayLike,
    elevation_deg: float = DEFAULT_ELEVATION_DEG,
    azimuth_deg: float = -90.0,
    distance_factor: float = DEFAULT_DISTANCE_FACTOR,
    size: int = DEFAULT_IMAGE,
) -> Camera:
    """One view from the front and above.

    The camera looks at the centre of ``bounds`` (2, 3) from ``distance_factor``
    (2.5) times the largest extent away, from the -y side (azimuth -90 degrees
    about +z, measured from +x) and ``elevation_deg`` (30 degrees) above the
    horizontal xy plane, with +z up; the vertical field of view fits the
    bounds' circumscribed sphere with a 10 % margin. Image ``size`` x ``size``
    pixels (96).
    """
    b = np.asarray(bounds, dtype=float)
    if b.shape != (2, 3) or not np.all(np.isfinite(b)):
        raise ConfigError(f"bounds must be a finite (2, 3) array, got shape {b.shape}")
    centre = b.mean(axis=0)
    extent = b[1] - b[0]
    dist = distance_factor * float(extent.max())
    el, az = np.deg2rad(elevation_deg), np.deg2rad(azimuth_deg)
    direction = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    radius = 0.5 * float(np.linalg.norm(extent))
    fov = 2 * np.degrees(np.arctan(1.1 * radius / dist))
    return Camera(tuple(centre + dist * direction), tuple(centre), (0.0, 0.0, 1.0), fov, size, size)


@dataclass
class DepthView:
    """One depth image of the object and what it says about the voxels.

    Attributes:
        camera: The camera (object frame).
        depth: (H, W) z-depth in metres, NaN where the ray missed.
        points: (P, 3) observed surface points, object frame, metres.
        view_occupied: (R, R, R) bool, voxels containing an observed point.
        view_free: (R, R, R) bool, voxels seen to be empty (in front of the surface).
        pixels: (P, 2) int (row, col) of each observed point.
    """

    camera: Camera
    depth: NDArray[np.float64]
    points: NDArray[np.float64]
    view_occupied: NDArray[np.bool_]
    view_free: NDArray[np.bool_]
    pixels: NDArray[np.int64] = field(default_factory=lambda: np.zeros((0, 2), dtype=np.int64))

    @property
    def view_unknown(self) -> NDArray[np.bool_]:
        """Voxels the view says nothing about (neither occupied nor free)."""
        return ~(self.view_occupied | self.view_free)


def render_depth_view(mesh, grid: Grid, camera: Camera | None = None) -> DepthView:
    """Ray-cast ``mesh`` (trimesh, object frame) from ``camera`` and voxelise the view on ``grid``.

    ``camera`` defaults to :func:`default_camera` of the mesh's bounds.
    """
    cam = camera if camera is not None else default_camera(mesh.bounds)
    origins, dirs = cam.rays()
    locations, index_ray, _ = mesh.ray.intersects_location(origins, dirs, multiple_hits=False)
    f, _, _ = cam.basis
    order = np.argsort(index_ray, kind="stable")
    index_ray, locations = index_ray[order], np.asarray(locations, dtype=float)[order]
    depth = np.full(cam.height * cam.width, np.nan)
    depth[index_ray] = (locations - np.asarray(cam.position)) @ f

    occupied = np.zeros(grid.shape, dtype=bool)
    # nudge each hit a hair into the surface so a hit on a voxel face lands in the solid's voxel
    hit_dirs = dirs[index_ray]
    idx = grid.points_to_indices(locations + 1e-4 * grid.pitch * hit_dirs)
    idx = idx[grid.contains(idx)]
    occupied[idx[:, 0], idx[:, 1], idx[:, 2]] = True
    free = free_in_front(grid, cam, depth.reshape(cam.height, cam.width)) & ~occupied
    pixels = np.stack(np.unravel_index(index_ray, (cam.height, cam.width)), axis=1).astype(np.int64)
    return DepthView(cam, depth.reshape(cam.height, cam.width), locations, occupied, free, pixels)


def free_in_front(grid: Grid, camera: Camera, depth: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Voxels seen entirely in front of the surface (the conservative rule of the module doc).

    Args:
        grid: The voxel grid (object frame).
        camera: The camera that took ``depth``.
        depth: (H, W) z-depth of the first hit per pixel, metres; NaN = no hit.

    Returns:
        (R, R, R) bool: the voxel's whole grown footprint is in the image and
        every pixel there saw the surface (or nothing) beyond the voxel's
        farthest corner plus ``FREE_MARGIN_VOXELS`` pitches.
    """
    h, w = depth.shape
    seen = np.where(np.isnan(depth), np.inf, depth)
    # min-filter the depth over the pixel neighbourhood added around each footprint
    g = FREE_FOOTPRINT_GROW
    padded = np.pad(seen, g, constant_values=-np.inf)  # outside the image: never free
    near = np.full_like(seen, np.inf)
    for dr in range(2 * g + 1):
        for dc in range(2 * g + 1):
            near = np.minimum(near, padded[dr : dr + h, dc : dc + w])
    centres = grid.indices_to_points(np.indices(grid.shape).reshape(3, -1).T)
    half = grid.pitch / 2
    corners = np.array(np.meshgrid([-half, half], [-half, half], [-half, half])).reshape(3, -1).T
    pix, z = camera.project(centres[:, None, :] + corners[None, :, :])  # (V, 8, 2), (V, 8)
    lo = np.floor(pix.min(axis=1)).astype(np.int64)  # (V, 2) first row, col
    hi = np.floor(pix.max(axis=1)).astype(np.int64)  # (V, 2) last row, col
    far = z.max(axis=1) + FREE_MARGIN_VOXELS * grid.pitch
    ok = (z.min(axis=1) > 0) & (lo[:, 0] >= 0) & (lo[:, 1] >= 0) & (hi[:, 0] < h) & (hi[:, 1] < w)
    span = np.where(ok[:, None], hi - lo, 0)
    free = ok.copy()
    for dr in range(int(span[:, 0].max(initial=0)) + 1):
        for dc in range(int(span[:, 1].max(initial=0)) + 1):
            inside = ok & (dr <= span[:, 0]) & (dc <= span[:, 1])
            r = np.clip(lo[:, 0] + dr, 0, h - 1)
            c = np.clip(lo[:, 1] + dc, 0, w - 1)
            free &= ~inside | (near[r, c] > far)
    return free.reshape(grid.shape)
