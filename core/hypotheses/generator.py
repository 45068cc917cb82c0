"""Shape hypotheses: the view-conditioned generator and its priors.

The generator stands in for the thesis's shape-completion network: it gets one
:class:`core.view.DepthView` (the seen surface, the free space in front of it and
the camera; never the mesh) and samples N completions of the hidden side from a
mixture of priors that shape-completion work uses:

* ``extrude``: the seen surface extruded along the viewing rays by a sampled,
  smoothly varying thickness (log-uniform from about one voxel, a shell, to the
  seen width, a solid);
* ``mirror``: mirror symmetry about a vertical plane behind the seen points (the
  solid is what lies behind the seen surface *and* behind its mirror image);
* ``revolve``: rotational symmetry about a vertical axis behind the seen points
  (what lies behind the seen surface from the camera rotated about the axis to
  6 angles with a random phase);
* ``ellipsoid``: a blob fitted to the seen extents with a sampled depth, cut to
  the region behind the seen surface;
* ``column``: a 2.5-D completion for things on a table: each vertical column
  under a seen point is solid from the support up to that point, and the
  footprint reaches a sampled distance further back along the view.

Family weights are 0.2 / 0.25 / 0.2 / 0.15 / 0.2 in that order. Each sample is also bounded below by a support plane a sampled distance under the
lowest seen point (the camera's up vector gives the vertical), hollowed into a
shell of 1.5-3.5 voxels with probability 0.2 (cups, bowls and boxes are),
perturbed by a smooth random field (a squared-exponential Gaussian random field
with a random length scale and amplitude, filtered white noise; its amplitude
ramps from 25 % at the seen surface to full 4 voxels behind it, so samples agree
near what was seen and differ further back), and softened with a logistic of a
random temperature into [0, 1]. Finally the view is imposed: every hypothesis is exactly
1 on ``view_occupied`` and exactly 0 on ``view_free``, so the seen side is the
same in all of them and only the hidden side differs.

Signed fields are in voxel units (positive inside). Everything is vectorised over
voxels and hypotheses (hypotheses in chunks to bound memory).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import fft as sfft

from core.errors import HypothesisError
from core.grid import Grid
from core.view import DepthView

GENERATOR_VERSION = 1
FAMILIES = ("extrude", "mirror", "revolve", "ellipsoid", "column")
FAMILY_WEIGHTS = (0.2, 0.25, 0.2, 0.15, 0.2)
_OUT = -1.0e3  # signed value (voxels) of "certainly outside"
_REVOLVE_ANGLES = 6
_CHUNK = 25

# Sampling ranges of the priors (documented in the module docstring; part of the cache key).
PARAMS: dict[str, Any] = {
    "family_weights": dict(zip(FAMILIES, FAMILY_WEIGHTS, strict=True)),
    "thickness_voxels_min": 1.5,
    "thickness_of_width": (0.15, 1.1),  # extrude: max thickness as a fraction of the seen width
    "mirror_offset_of_width": (-0.1, 0.45),
    "mirror_tilt_deg": 12.0,
    "axis_offset_of_width": (-0.05, 0.35),
    "column_reach_of_width": (0.0, 0.8),
    "ellipsoid_depth_of_width": (0.3, 1.1),
    "floor_drop_of_height": (0.0, 0.4),
    "noise_amplitude_voxels": (0.8, 2.2),
    "noise_ramp_voxels": 4.0,  # noise grows from 25 % at the seen surface to full at this depth
    "noise_length_voxels": (2.5, 8.0),
    "temperature_voxels": (0.25, 0.7),
    "hollow_probability": 0.2,  # any family's solid may be a shell (mugs, bowls, boxes)
    "wall_voxels": (1.5, 3.5),
}


def _range(key: str) -> tuple[float, float]:
    """The sampling range ``PARAMS[key]`` as two floats."""
    lo, hi = PARAMS[key]
    return float(lo), float(hi)


# ----------------------------------------------------------------------------- generator
def generate_hypotheses(
    view: DepthView,
    grid: Grid,
    n: int = 100,
    seed: int | np.random.Generator = 0,
    families: tuple[str, ...] | None = None,
) -> NDArray[np.float32]:
    """Sample ``n`` hypotheses (n, R, R, R) float32 in [0, 1] from one depth view.

    Args:
        view: The depth view (its masks must be on ``grid``).
        grid: The run's grid.
        n: Number of hypotheses.
        seed: Seed or ``numpy.random.Generator``; the same seed gives the same set.
        families: Restrict the prior mixture to these families (default: all, see
            :data:`FAMILIES`); useful for tests and ablations.

    Raises:
        HypothesisError: ``n < 1``, an empty view (nothing seen), or unknown family.
    """
    if int(n) < 1:
        raise HypothesisError(f"number of hypotheses must be at least 1, got {n}")
    grid.check_array(view.view_occupied, "view_occupied")
    grid.check_array(view.view_free, "view_free")
    if len(view.points) == 0 or not view.view_occupied.any():
        raise HypothesisError("the depth view saw nothing of the object inside the grid")
    fams = tuple(families) if families is not None else FAMILIES
    bad = [f for f in fams if f not in FAMILIES]
    if bad:
        raise HypothesisError(f"unknown hypothesis family {bad[0]!r}; expected some of {FAMILIES}")
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    n = int(n)
    ctx = _Context(view, grid)
    weights = np.array([PARAMS["family_weights"][f] for f in fams], dtype=float)
    choice = rng.choice(len(fams), size=n, p=weights / weights.sum())
    out = np.empty((n, ctx.m), dtype=np.float32)
    noise = _smooth_fields(grid.shape, n, rng)  # (n, M), voxels
    temp = rng.uniform(*_range("temperature_voxels"), size=n)
    floor = ctx.floor_field(rng.uniform(*_range("floor_drop_of_height"), size=n))  # (n, M)
    hollow = rng.random(n) < PARAMS["hollow_probability"]
    wall = np.where(hollow, rng.uniform(*_range("wall_voxels"), size=n), np.inf)
    for fam_index, fam in enumerate(fams):
        rows = np.nonzero(choice == fam_index)[0]
        for s in range(0, len(rows), _CHUNK):
            r = rows[s : s + _CHUNK]
            g = getattr(ctx, f"field_{fam}")(len(r), rng)  # (k, M)
            g = np.minimum(g, floor[r])
            g = np.minimum(g, wall[r, None] - g)  # a shell of the given wall where hollow
            g = g + noise[r] * ctx.noise_ramp[None, :]
            out[r] = _sigmoid(g / temp[r, None]).astype(np.float32)
    occ = view.view_occupied.reshape(-1)
    free = view.view_free.reshape(-1)
    out[:, occ] = 1.0
    out[:, free] = 0.0
    return out.reshape((n, *grid.shape))


class _Context:
    """What every family needs from the view: the voxel centres and a 'behind the surface' test."""

    def __init__(self, view: DepthView, grid: Grid) -> None:
        self.view, self.grid, self.cam = view, grid, view.camera
        self.centres = grid.voxel_centres().reshape(-1, 3)
        self.coords = (self.centres - grid.origin_array) / grid.pitch  # voxel units, (M, 3)
        self.m = len(self.centres)
        f, _, _ = self.cam.basis
        up = np.asarray(self.cam.up, dtype=float)
        self.up = up / np.linalg.norm(up)
        fh = f - (f @ self.up) * self.up
        self.fh = fh / np.linalg.norm(fh)  # horizontal viewing direction
        self.side = np.cross(self.fh, self.up)
        pts = np.asarray(view.points, dtype=float)
        self.centroid = pts.mean(axis=0)
        self.width = float(np.ptp(pts @ self.side))
        along = pts @ self.fh
        lo, hi = np.percentile(along, [2, 98])
        self.depth_spread = float(hi - lo)
        # a point half-way through the seen depth range, at the seen centroid's side/height
        self.middle = self.centroid + (0.5 * (lo + hi) - float(self.centroid @ self.fh)) * self.fh
        heights = pts @ self.up
        self.z_low, self.z_high = float(heights.min()), float(heights.max())
        self.height = max(self.z_high - self.z_low, grid.pitch)
        self.size = max(self.width, self.depth_spread, grid.pitch)
        self.depth_img = np.asarray(view.depth, dtype=np.float32)
        self.cam_f, self.cam_r, self.cam_u = (v.astype(np.float32) for v in self.cam.basis)
        self.tan_x, self.tan_y = self.cam.tan_half
        self.s0 = self.behind(self.centres)  # (M,) signed depth behind the seen surface
        ramp = PARAMS["noise_ramp_voxels"]
        self.noise_ramp = np.clip(self.s0 / ramp, 0.25, 1.0)
        self._heights: NDArray[np.float64] | None = None

    # -- the seen surface: signed depth behind it, voxels (positive behind, _OUT off the object)
    def behind(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        p = np.asarray(points) - np.asarray(self.cam.position, dtype=np.asarray(points).dtype)
        return self.behind_camera(p @ self.cam_r, p @ self.cam_u, p @ self.cam_f)

    def behind_camera(
        self,
        xr: NDArray[np.floating[Any]],
        yu: NDArray[np.floating[Any]],
        zf: NDArray[np.floating[Any]],
    ) -> NDArray[np.float64]:
        """Same, from camera-frame coordinates (right, up, forward), metres."""
        h, w = self.depth_img.shape
        zs = np.where(zf > 1e-12, zf, 1e-12)
        col = np.floor((xr / zs / self.tan_x + 1) * (0.5 * w)).astype(np.int64)
        row = np.floor((1 - yu / zs / self.tan_y) * (0.5 * h)).astype(np.int64)
        ok = (row >= 0) & (row < h) & (col >= 0) & (col < w) & (zf > 0)
        front = np.full(zf.shape, np.nan, dtype=np.float32)
        front[ok] = self.depth_img[row[ok], col[ok]]
        s = (zf - front) * (1.0 / self.grid.pitch)
        return np.where(np.isfinite(s), s, _OUT)

    def floor_field(self, drop_of_height: NDArray[np.float64]) -> NDArray[np.float64]:
        z = self.centres @ self.up
        z_floor = self.z_low - drop_of_height * self.height
        return (z[None, :] - z_floor[:, None]) / self.grid.pitch

    def _reflect(
        self, normals: NDArray[np.float64], points_on: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Reflect all voxel centres about k planes -> (k, M, 3)."""
        x = self.centres[None]
        d = np.einsum("kmd,kd->km", x - points_on[:, None, :], normals)
        return x - 2 * d[..., None] * normals[:, None, :]

    def _rotate_about_up(self, k: int, rng: np.random.Generator) -> NDArray[np.float64]:
        tilt = np.deg2rad(PARAMS["mirror_tilt_deg"]) * rng.standard_normal(k)
        c, s = np.cos(tilt), np.sin(tilt)
        return c[:, None] * self.fh[None] + s[:, None] * self.side[None]

    # -- families: each returns (k, M) signed fields in voxels
    def field_extrude(self, k: int, rng: np.random.Generator) -> NDArray[np.float64]:
        lo = PARAMS["thickness_voxels_min"]
        frac = rng.uniform(*_range("thickness_of_width"), size=k)
        hi = np.maximum(frac * self.size / self.grid.pitch, lo * 1.01)
        thick = np.exp(rng.uniform(np.log(lo), np.log(hi)))
        s = self.s0[None, :]
        return np.minimum(s, thick[:, None] - s)

    def field_mirror(self, k: int, rng: np.random.Generator) -> NDArray[np.float64]:
        normals = self._rotate_about_up(k, rng)
        offset = rng.uniform(*_range("mirror_offset_of_width"), size=k) * self.size
        on = self.middle[None] + offset[:, None] * self.fh[None]
        mirrored = self._reflect(normals, on)
        s = self.s0[None, :]
        return np.minimum(s, self.behind(mirrored))

    def field_revolve(self, k: int, rng: np.random.Generator) -> NDArray[np.floating[Any]]:
        offset = rng.uniform(*_range("axis_offset_of_width"), size=k) * self.size
        axis = self.middle[None] + offset[:, None] * self.fh[None]  # (k, 3) point on the axis
        phase = rng.uniform(0, 2 * np.pi, size=k)
        g = np.full((k, self.m), np.inf, dtype=np.float32)
        rel = (self.centres[None] - axis[:, None, :]).astype(np.float32)  # (k, M, 3)
        a, b, h = (
            rel @ self.fh.astype(np.float32),
            rel @ self.side.astype(np.float32),
            rel @ self.up.astype(np.float32),
        )
        # camera coordinates are linear in (rotated a, rotated b, h): rows = camera r, u, f
        basis = np.stack([self.fh, self.side, self.up])  # (3, 3) object-frame axes of (a, b, h)
        cam = np.stack([self.cam_r, self.cam_u, self.cam_f]).astype(np.float64)  # (3, 3)
        lin = (cam @ basis.T).astype(np.float32)  # (3 camera, 3 local)
        off = ((axis - np.asarray(self.cam.position)) @ cam.T).astype(np.float32)  # (k, 3)
        for j in range(_REVOLVE_ANGLES):  # rotations, each vectorised over k x M
            t = phase + 2 * np.pi * j / _REVOLVE_ANGLES
            c, s = np.cos(t).astype(np.float32)[:, None], np.sin(t).astype(np.float32)[:, None]
            ra, rb = c * a - s * b, s * a + c * b
            xr, yu, zf = (
                off[:, i, None] + lin[i, 0] * ra + lin[i, 1] * rb + lin[i, 2] * h for i in range(3)
            )
            g = np.minimum(g, self.behind_camera(xr, yu, zf))
        return g

    def field_ellipsoid(self, k: int, rng: np.random.Generator) -> NDArray[np.float64]:
        depth = rng.uniform(*_range("ellipsoid_depth_of_width"), size=k) * self.size
        offset = rng.uniform(0.0, 0.5, size=k) * depth
        half_w = 0.5 * self.width * rng.uniform(0.9, 1.3, size=k)
        z_mid = 0.5 * (self.z_low + self.z_high)
        half_h = 0.5 * self.height * rng.uniform(1.0, 1.3, size=k)
        c0 = self.middle - ((self.middle @ self.up) - z_mid) * self.up
        centre = c0[None] + offset[:, None] * self.fh[None]
        rel = self.centres[None] - centre[:, None, :]
        q = np.sqrt(
            ((rel @ self.fh) / (0.5 * depth[:, None] + 1e-9)) ** 2
            + ((rel @ self.side) / (half_w[:, None] + 1e-9)) ** 2
            + ((rel @ self.up) / (half_h[:, None] + 1e-9)) ** 2
        )
        scale = np.minimum(np.minimum(0.5 * depth, half_w), half_h) / self.grid.pitch
        s = self.s0[None, :]
        return np.minimum(s, (1.0 - q) * scale[:, None])

    def field_column(self, k: int, rng: np.random.Generator) -> NDArray[np.float64]:
        """A 2.5-D completion: every seen point's column is solid from the support up to the
        highest seen point in it, and the footprint reaches a sampled distance further
        back along the horizontal viewing direction (the top's height carried along)."""
        tops = self._swept_tops()  # (T, M) top height (voxels) after sweeping t voxels back
        reach = rng.uniform(*_range("column_reach_of_width"), size=k) * self.size / self.grid.pitch
        t = np.clip(np.rint(reach).astype(np.int64), 0, len(tops) - 1)
        z = (self.centres @ self.up) / self.grid.pitch
        return np.minimum(self.s0[None, :], tops[t] + 0.5 - z[None, :])

    def _swept_tops(self) -> NDArray[np.float64]:
        """Height maps of the seen points (top per vertical voxel column, voxels above the
        frame's origin), swept back by 0..T voxels; computed once per view, (T+1, M)."""
        if self._heights is not None:
            return self._heights
        g = self.grid
        pts = np.asarray(self.view.points, dtype=float)
        # columns are indexed on the grid's axes orthogonal to the up axis (z-up grids: x, y)
        ax = int(np.argmax(np.abs(self.up)))
        keep = [d for d in range(3) if d != ax]
        idx = g.points_to_indices(pts)
        inside = g.contains(idx)
        idx, hz = idx[inside], (pts[inside] @ self.up) / g.pitch
        shape2 = (g.shape[keep[0]], g.shape[keep[1]])
        top = np.full(shape2, -np.inf)
        np.maximum.at(top, (idx[:, keep[0]], idx[:, keep[1]]), hz)
        step = self.fh[keep]
        steps = int(np.ceil(PARAMS["column_reach_of_width"][1] * self.size / g.pitch)) + 1
        ii, jj = np.meshgrid(np.arange(shape2[0]), np.arange(shape2[1]), indexing="ij")
        swept = np.empty((steps + 1, *shape2))
        swept[0] = top
        for t in range(1, steps + 1):  # one 2-D gather per voxel of reach (independent of N)
            si = np.rint(ii - t * step[0]).astype(np.int64)
            sj = np.rint(jj - t * step[1]).astype(np.int64)
            ok = (si >= 0) & (si < shape2[0]) & (sj >= 0) & (sj < shape2[1])
            shifted = np.full(shape2, -np.inf)
            shifted[ok] = top[si[ok], sj[ok]]
            swept[t] = np.maximum(swept[t - 1], shifted)
        cols = np.stack(np.unravel_index(np.arange(g.size), g.shape), axis=1)
        per_voxel = swept[:, cols[:, keep[0]], cols[:, keep[1]]]
        self._heights = np.where(np.isfinite(per_voxel), per_voxel, _OUT)
        return self._heights


def _smooth_fields(
    shape: tuple[int, int, int], n: int, rng: np.random.Generator
) -> NDArray[np.float64]:
    """n smooth random fields on the grid (n, M), voxels.

    Stationary Gaussian random fields with a squared-exponential covariance, each
    with its own length scale and amplitude: white noise filtered in the Fourier
    domain on a grid padded by 1.5 times the longest length scale (so opposite
    faces are barely correlated), cropped, and scaled to unit standard deviation.
    """
    lo, hi = PARAMS["noise_length_voxels"]
    length = np.exp(rng.uniform(np.log(lo), np.log(hi), size=n))
    amp = rng.uniform(*_range("noise_amplitude_voxels"), size=n)

    full = tuple(sfft.next_fast_len(int(s) + int(np.ceil(1.5 * hi)), real=True) for s in shape)
    k2: NDArray[np.float64] = sum(  # type: ignore[assignment]
        np.meshgrid(
            *(
                np.fft.fftfreq(f) ** 2 if d < 2 else np.fft.rfftfreq(f) ** 2
                for d, f in enumerate(full)
            ),
            indexing="ij",
        )
    )
    out = np.empty((n, int(np.prod(shape))))
    for i in range(0, n, _CHUNK):  # chunks of hypotheses, each chunk one vectorised FFT
        ls = length[i : i + _CHUNK]
        white = rng.standard_normal((len(ls), *full), dtype=np.float32)
        filt = np.exp(-2.0 * np.pi**2 * ls[:, None, None, None] ** 2 * k2[None]).astype(np.float32)
        field = sfft.irfftn(sfft.rfftn(white, axes=(1, 2, 3)) * filt, s=full, axes=(1, 2, 3))
        field = field[:, : shape[0], : shape[1], : shape[2]].reshape(len(ls), -1)
        field -= field.mean(axis=1, keepdims=True)
        field /= field.std(axis=1, keepdims=True) + 1e-12
        out[i : i + _CHUNK] = field
    return out * amp[:, None]


def _sigmoid(x: NDArray[np.float64]) -> NDArray[np.float64]:
    return 0.5 * (1.0 + np.tanh(0.5 * x))
