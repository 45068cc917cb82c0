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
import trimesh
from numpy.typing import ArrayLike, NDArray

from core.errors import ConfigError
from core.grid import Grid

DEFAULT_ELEVATION_DEG = 30.0
DEFAULT_DISTANCE_FACTOR = 2.5
DEFAULT_IMAGE = 96
#: the fixed survey camera (table frame): target (m), distance (m), field of view, pixels
SURVEY_TARGET = (0.0, 0.0, 0.1)
SURVEY_DISTANCE = 1.2
SURVEY_FOV_DEG = 45.0
SURVEY_IMAGE = 192
IDENTITY_POSE = (
    (1.0, 0.0, 0.0, 0.0),
    (0.0, 1.0, 0.0, 0.0),
    (0.0, 0.0, 1.0, 0.0),
    (0.0, 0.0, 0.0, 1.0),
)
AIM_MARGIN = 1.3
HIDDEN_DEPTH = 0.5  # the grid reaches this fraction of the seen width behind the seen points  # the aimed camera's field of view fits the seen points' sphere times this
#: version of the view's rules (part of the prepare cache key); 2: conservative free space
VIEW_VERSION = 3  # 3: camera aimed from a survey view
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


@dataclass(frozen=True)
class Shot:
    """One depth image before it is voxelised: what the camera measured.

    Attributes:
        camera: The camera (object frame).
        depth: (H, W) z-depth in metres, NaN where the ray missed.
        points: (P, 3) hit points, object frame, metres, row-major pixel order.
        pixels: (P, 2) int (row, col) of each hit point.
    """

    camera: Camera
    depth: NDArray[np.float64]
    points: NDArray[np.float64]
    pixels: NDArray[np.int64]


def capture(mesh: trimesh.Trimesh, camera: Camera) -> Shot:
    """Ray-cast ``mesh`` (object frame) from ``camera``: depth image and hit points."""
    origins, dirs = camera.rays()
    locations, index_ray, _ = mesh.ray.intersects_location(origins, dirs, multiple_hits=False)
    f, _, _ = camera.basis
    order = np.argsort(index_ray, kind="stable")
    index_ray, locations = index_ray[order], np.asarray(locations, dtype=float)[order]
    depth = np.full(camera.height * camera.width, np.nan)
    depth[index_ray] = (locations - np.asarray(camera.position)) @ f
    pixels = np.stack(np.unravel_index(index_ray, (camera.height, camera.width)), axis=1)
    return Shot(
        camera, depth.reshape(camera.height, camera.width), locations, pixels.astype(np.int64)
    )


def voxelise_shot(shot: Shot, grid: Grid) -> DepthView:
    """What a shot says about the voxels of ``grid``: seen occupied, seen free."""
    occupied = np.zeros(grid.shape, dtype=bool)
    # nudge each hit a hair into the surface so a hit on a voxel face lands in the solid's voxel
    rays = shot.points - np.asarray(shot.camera.position)
    rays /= np.maximum(np.linalg.norm(rays, axis=1, keepdims=True), 1e-300)
    idx = grid.points_to_indices(shot.points + 1e-4 * grid.pitch * rays)
    idx = idx[grid.contains(idx)]
    occupied[idx[:, 0], idx[:, 1], idx[:, 2]] = True
    free = free_in_front(grid, shot.camera, shot.depth) & ~occupied
    return DepthView(shot.camera, shot.depth, shot.points, occupied, free, shot.pixels)


def render_depth_view(mesh: trimesh.Trimesh, grid: Grid, camera: Camera | None = None) -> DepthView:
    """Ray-cast ``mesh`` (trimesh, object frame) from ``camera`` and voxelise the view on ``grid``.

    ``camera`` defaults to :func:`default_camera` of the mesh's bounds.
    """
    cam = camera if camera is not None else default_camera(mesh.bounds)
    return voxelise_shot(capture(mesh, cam), grid)


# ---------------------------------------------------------------------- view-only placement
def _table_to_object(rest_pose: ArrayLike) -> NDArray[np.float64]:
    """The 4x4 transform from the table frame to the object frame (inverse rest pose)."""
    return np.linalg.inv(np.asarray(rest_pose, dtype=float).reshape(4, 4))


def _camera_from(
    target_table: NDArray[np.float64],
    distance: float,
    fov_deg: float,
    size: int,
    rest_pose: ArrayLike,
    elevation_deg: float = DEFAULT_ELEVATION_DEG,
    azimuth_deg: float = -90.0,
) -> Camera:
    """A camera at (azimuth, elevation, distance) from a table-frame target, in the object frame."""
    el, az = np.deg2rad(elevation_deg), np.deg2rad(azimuth_deg)
    direction = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    inv = _table_to_object(rest_pose)
    position = inv[:3, :3] @ (target_table + distance * direction) + inv[:3, 3]
    target = inv[:3, :3] @ target_table + inv[:3, 3]
    up = inv[:3, :3] @ np.array([0.0, 0.0, 1.0])
    return Camera(tuple(position), tuple(target), tuple(up), fov_deg, size, size)


def survey_camera(rest_pose: ArrayLike = IDENTITY_POSE) -> Camera:
    """The fixed wide camera that first finds the object (table frame, object-frame result).

    It looks at ``SURVEY_TARGET`` on the table from ``SURVEY_DISTANCE`` metres,
    from the -y side and 30 degrees above, with a ``SURVEY_FOV_DEG`` field of
    view (about a metre across at the target) and ``SURVEY_IMAGE`` pixels.
    """
    return _camera_from(
        np.asarray(SURVEY_TARGET, dtype=float),
        SURVEY_DISTANCE,
        SURVEY_FOV_DEG,
        SURVEY_IMAGE,
        rest_pose,
    )


def aimed_camera(
    points: ArrayLike, rest_pose: ArrayLike = IDENTITY_POSE, size: int = DEFAULT_IMAGE
) -> Camera:
    """A camera aimed at what a first view saw (never at the object's full bounds).

    It looks at the centre of the seen points' bounding box from the same side
    as :func:`survey_camera`, from 2.5 times their largest extent, with a field
    of view that fits their bounding sphere with a 30 % margin.
    """
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    if p.shape[0] == 0:
        raise ConfigError("the camera saw nothing of the object: cannot aim the view")
    pose = np.asarray(rest_pose, dtype=float).reshape(4, 4)
    table = p @ pose[:3, :3].T + pose[:3, 3]
    lo, hi = table.min(axis=0), table.max(axis=0)
    extent = max(float((hi - lo).max()), 1e-3)
    dist = DEFAULT_DISTANCE_FACTOR * extent
    radius = 0.5 * float(np.linalg.norm(hi - lo))
    fov = 2 * np.degrees(np.arctan(AIM_MARGIN * max(radius, 1e-3) / dist))
    return _camera_from((lo + hi) / 2, dist, fov, size, pose)


def view_bounds(shot: Shot, rest_pose: ArrayLike = IDENTITY_POSE) -> NDArray[np.float64]:
    """Bounds (2, 3), object frame, for a grid fitted to what ``shot`` saw.

    The seen points' bounding box, extended down to the table (z = 0 in the
    table frame) and away from the camera, horizontally, by ``HIDDEN_DEPTH``
    (one half) of the seen horizontal width: the part hidden behind the
    silhouette is taken to be about as deep as a round object of that width
    would be. Only the view enters; the hidden side's extent never does.
    """
    p = np.asarray(shot.points, dtype=float)
    if p.shape[0] == 0:
        raise ConfigError("the camera saw nothing of the object: cannot fit a grid to the view")
    pose = np.asarray(rest_pose, dtype=float).reshape(4, 4)
    table = p @ pose[:3, :3].T + pose[:3, 3]
    lo, hi = table.min(axis=0), table.max(axis=0)
    lo[2] = min(lo[2], 0.0)
    f, _, _ = shot.camera.basis
    f_table = pose[:3, :3] @ f
    ahead = np.array([f_table[0], f_table[1], 0.0])
    if np.linalg.norm(ahead) > 1e-9:
        ahead /= np.linalg.norm(ahead)
        width = HIDDEN_DEPTH * float((hi - lo)[:2].max())
        lo, hi = np.minimum(lo, lo + width * ahead), np.maximum(hi, hi + width * ahead)
    corners = np.array(np.meshgrid(*zip(lo, hi, strict=True), indexing="ij")).reshape(3, -1).T
    inv = _table_to_object(pose)
    obj = corners @ inv[:3, :3].T + inv[:3, 3]
    return np.stack([obj.min(axis=0), obj.max(axis=0)])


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
