"""Ground-truth voxels of a watertight mesh on a :class:`core.Grid`.

A voxel is occupied when its centre is inside the mesh **or** the mesh surface
passes through the voxel's open interior. The second rule keeps walls thinner
than a voxel (the YCB bowl's are about 1 mm) in the ground truth.

* Inside test: exact ray parity along z columns. Every triangle is intersected
  with the vertical lines through the voxel-centre columns it covers (a 2-D
  barycentric test), and the signed crossings (entering through a downward
  face = +1, leaving through an upward face = -1) are summed from below; a
  centre is inside where the running sum is positive. The column lines are
  shifted by a tiny irrational offset (1e-6 voxel) so a line never runs
  exactly through a shared edge or vertex.
* Surface: every triangle is sampled on a barycentric lattice finer than a
  third of a voxel; each sample marks its voxel. Samples lying exactly on a
  voxel boundary (within 1e-6 voxel) mark nothing, so a face that coincides
  with a voxel boundary does not spill into the empty neighbour.

Everything works in continuous voxel coordinates ``u = (p - origin)/pitch + 0.5``
(voxel ``i`` spans ``[i, i+1)``, centre ``i + 0.5``).
"""

from __future__ import annotations

import numpy as np
import trimesh
from numpy.typing import NDArray

from core.grid import Grid

_COLUMN_JITTER = np.array([0.7548776662e-6, 0.5698402910e-6])  # voxels; irrational-ish, tiny
_BOUNDARY_EPS = 1e-6  # voxels
_SAMPLES_PER_VOXEL = 3.0  # surface samples per voxel edge (spacing < pitch / 3)
#: a triangle longer than this many grid widths is split (and its parts outside the grid
#: dropped) before it is sampled, so the work is bounded by the grid, not by the mesh
_SPLIT_GRID_WIDTHS = 8.0


def ground_truth_voxels(mesh, grid: Grid) -> NDArray[np.bool_]:
    """Occupied voxels (R, R, R) of a watertight ``trimesh.Trimesh`` (object frame, metres).

    The union of :func:`inside_voxels` and :func:`surface_voxels`.
    """
    tri = _triangles(mesh, grid)
    return _inside(tri, grid.shape) | _surface(tri, grid.shape)


def inside_voxels(mesh, grid: Grid) -> NDArray[np.bool_]:
    """Voxels (R, R, R) whose centre is inside the mesh (ray parity along z)."""
    return _inside(_triangles(mesh, grid), grid.shape)


def surface_voxels(mesh, grid: Grid) -> NDArray[np.bool_]:
    """Voxels (R, R, R) whose open interior the mesh surface passes through."""
    return _surface(_triangles(mesh, grid), grid.shape)


def _triangles(mesh, grid: Grid) -> NDArray[np.float64]:
    """Triangles (F, 3, 3) in continuous voxel coordinates."""
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64)
    return grid.to_voxel_coords(v)[f]


def _inside(tri: NDArray[np.float64], shape: tuple[int, int, int]) -> NDArray[np.bool_]:
    nx, ny, nz = shape
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    # signed double area of the xy projection: > 0 means the face normal points up (+z)
    area = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    keep = np.abs(area) > 1e-14
    a, b, c, area = a[keep], b[keep], c[keep], area[keep]
    xy = tri[keep][:, :, :2]
    # column centres are at (i + 0.5, j + 0.5) + jitter; candidate columns per triangle
    lo = np.ceil(xy.min(axis=1) - 0.5 - _COLUMN_JITTER).astype(np.int64)
    hi = np.floor(xy.max(axis=1) - 0.5 - _COLUMN_JITTER).astype(np.int64)
    lo = np.maximum(lo, 0)
    hi = np.minimum(hi, np.array([nx - 1, ny - 1]))
    counts_ij = np.maximum(hi - lo + 1, 0)
    counts = counts_ij[:, 0] * counts_ij[:, 1]
    delta = np.zeros((nx, ny, nz + 1), dtype=np.int32)
    if counts.sum() == 0:
        return np.zeros(shape, dtype=bool)
    t = np.repeat(np.arange(len(counts)), counts)
    start = np.repeat(np.cumsum(counts) - counts, counts)
    local = np.arange(len(t)) - start
    ci = lo[t, 0] + local // np.maximum(counts_ij[t, 1], 1)
    cj = lo[t, 1] + local % np.maximum(counts_ij[t, 1], 1)
    px = ci + 0.5 + _COLUMN_JITTER[0]
    py = cj + 0.5 + _COLUMN_JITTER[1]
    at, bt, ct, ar = a[t], b[t], c[t], area[t]
    # barycentric coordinates of (px, py) in the projected triangle
    w_a = ((bt[:, 0] - px) * (ct[:, 1] - py) - (bt[:, 1] - py) * (ct[:, 0] - px)) / ar
    w_b = ((ct[:, 0] - px) * (at[:, 1] - py) - (ct[:, 1] - py) * (at[:, 0] - px)) / ar
    w_c = 1.0 - w_a - w_b
    hit = (w_a >= 0) & (w_b >= 0) & (w_c >= 0)
    z = w_a * at[:, 2] + w_b * bt[:, 2] + w_c * ct[:, 2]
    sign = np.where(ar > 0, -1, 1).astype(np.int32)  # entering through a down-facing face: +1
    k0 = np.clip(np.ceil(z - 0.5), 0, nz).astype(np.int64)  # first centre above the crossing
    np.add.at(delta, (ci[hit], cj[hit], k0[hit]), sign[hit])
    return np.cumsum(delta, axis=2)[:, :, :nz] > 0


def _split_to_grid(tri: NDArray[np.float64], shape: tuple[int, int, int]) -> NDArray[np.float64]:
    """``tri`` (F, 3, 3) with every triangle longer than ``_SPLIT_GRID_WIDTHS`` grid widths
    split into four at its edge midpoints, repeatedly, and the parts whose bounding box
    misses the grid dropped: the same surface inside the grid, with at most a few hundred
    samples per edge whatever the mesh's size (a mesh in millimetres read as metres)."""
    limit = _SPLIT_GRID_WIDTHS * float(max(shape))
    upper = np.asarray(shape, dtype=np.float64)
    keep = []
    while tri.size:
        longest = np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2).max(axis=1)
        big = longest > limit
        keep.append(tri[~big])
        tri = tri[big]
        tri = tri[np.all((tri.min(axis=1) <= upper + 1.0) & (tri.max(axis=1) >= -1.0), axis=1)]
        a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
        ab, bc, ca = (a + b) / 2, (b + c) / 2, (c + a) / 2
        tri = np.concatenate(
            [np.stack(t, axis=1) for t in ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))]
        )
    return np.concatenate(keep)


def _surface(tri: NDArray[np.float64], shape: tuple[int, int, int]) -> NDArray[np.bool_]:
    out = np.zeros(shape, dtype=bool)
    tri = _split_to_grid(tri, shape)
    edges = np.stack([tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 1], tri[:, 0] - tri[:, 2]], axis=1)
    longest = np.linalg.norm(edges, axis=2).max(axis=1)
    subdiv = np.maximum(np.ceil(longest * _SAMPLES_PER_VOXEL).astype(np.int64), 1)
    upper = np.asarray(shape)
    for n in np.unique(subdiv):  # one vectorised pass per lattice size (a handful)
        sel = tri[subdiv == n]
        i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
        m = (i + j) <= n
        bary = np.stack([i[m], j[m], n - i[m] - j[m]], axis=1).astype(np.float64) / n  # (P, 3)
        pts = np.einsum("pk,fkd->fpd", bary, sel).reshape(-1, 3)
        frac = pts - np.round(pts)
        pts = pts[np.all(np.abs(frac) > _BOUNDARY_EPS, axis=1)]
        idx = np.floor(pts).astype(np.int64)
        ok = np.all((idx >= 0) & (idx < upper), axis=1)
        idx = idx[ok]
        out[idx[:, 0], idx[:, 1], idx[:, 2]] = True
    return out


def volume_outside(mesh: trimesh.Trimesh, grid: Grid) -> float | None:
    """Fraction of the (watertight) mesh's volume outside the grid's box, in [0, 1].

    Exact: the volume of the mesh intersected with the grid's box (manifold3d
    boolean). ``None`` if the boolean fails (a mesh that is not a volume).
    """
    lo, hi = grid.bounds
    box = trimesh.creation.box(bounds=np.stack([lo, hi]))
    try:
        inside = trimesh.boolean.intersection([mesh, box], engine="manifold")
    except (ValueError, RuntimeError):
        return None
    total = float(mesh.volume)
    if not total > 0:
        return None
    return float(np.clip(1.0 - float(inside.volume) / total, 0.0, 1.0))
