"""Voxel geometry: surface voxels, approach vectors, the touch line, 3-D DDA.

Coordinates: integer voxel indices ``(i, j, k)``; continuous voxel coordinates
``u`` in which voxel ``i`` spans ``[i, i + 1)`` (its centre is ``i + 0.5``) and the
grid box is ``[0, R]^3``. Directions are unit vectors in voxel coordinates (the
object frame's axes, the grid being axis-aligned and isotropic).

The touch line (shared by the ideal and the physical probe, so that both
measure the same line): it passes through the **centre** of the target voxel
with direction ``a``; the probe enters it where the half-line
``target_centre - t a`` (t >= 0) leaves the box ``[0, R]^3`` and moves along
``+a`` (:func:`approach_line`). That entry point lies in the start voxel.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from core.errors import ConfigError, GridError

#: Neighbourhood radius (Chebyshev) of the approach vector (thesis section 3.3.1).
APPROACH_RADIUS = 2

#: Direction used when the approach vector and both fallbacks vanish (a single
#: voxel at the exact grid centre): straight down, -z, as from above the table.
DEFAULT_APPROACH = np.array([0.0, 0.0, -1.0])

_SNAP = 1e-9  # coordinates this close to an integer are treated as on the plane
_TIE = 1e-9  # boundary crossings closer than this (in voxel lengths) are simultaneous

_OFFSETS = np.stack(
    np.meshgrid(*[np.arange(-APPROACH_RADIUS, APPROACH_RADIUS + 1)] * 3, indexing="ij"), axis=-1
).reshape(-1, 3)


def _check_grid(projected: ArrayLike, name: str = "projected") -> NDArray[np.bool_]:
    p = np.asarray(projected)
    if p.ndim != 3:
        raise GridError(f"{name} must be a 3-d voxel array (R, R, R), got shape {p.shape}")
    return p.astype(bool, copy=False)


def _shape3(shape: ArrayLike) -> NDArray[np.int64]:
    s = np.asarray(shape, dtype=np.int64).reshape(-1)
    if s.shape != (3,) or np.any(s < 1):
        raise GridError(f"grid shape must be three positive integers, got {shape!r}")
    return s


def _unit(v: ArrayLike, name: str = "direction") -> NDArray[np.float64]:
    d = np.asarray(v, dtype=float).reshape(-1, 3)
    n = np.linalg.norm(d, axis=1, keepdims=True)
    if not np.all(np.isfinite(d)) or np.any(n < 1e-12):
        raise ConfigError(f"{name} must be finite and non-zero, got {np.asarray(v).tolist()}")
    return d / n


# ---------------------------------------------------------------------- surface
def surface_voxels(projected: ArrayLike) -> NDArray[np.bool_]:
    """Voxels with ``P = 1`` and at least one 6-neighbour ``P = 0`` (outside counts 0)."""
    p = _check_grid(projected)
    q = np.pad(p, 1, constant_values=False)
    interior = (
        q[:-2, 1:-1, 1:-1]
        & q[2:, 1:-1, 1:-1]
        & q[1:-1, :-2, 1:-1]
        & q[1:-1, 2:, 1:-1]
        & q[1:-1, 1:-1, :-2]
        & q[1:-1, 1:-1, 2:]
    )
    return p & ~interior


# ---------------------------------------------------------------------- approach
def approach_vectors(projected: ArrayLike, targets: ArrayLike) -> NDArray[np.float64]:
    """Unit approach vectors (M, 3) for targets (M, 3) on the projected shape.

    ``a = sum over voxels v with P(v) = 1, |v - v_t|_inf <= 2, of (v - v_t)``: it
    points from the target into the occupied mass, so the probe moves along
    ``+a``. Fallbacks when ``a = 0``: the direction from ``v_t`` to the centroid of
    ``P``; then to the grid centre; then :data:`DEFAULT_APPROACH` (-z).
    """
    p = _check_grid(projected)
    shape = np.asarray(p.shape)
    t = np.asarray(targets, dtype=np.int64).reshape(-1, 3)
    if t.shape[0] > 64:  # many targets: the sums over every voxel at once (separable)
        # a target's sums read only its cube of side 5: the box around the targets suffices
        lo = np.maximum(t.min(axis=0) - APPROACH_RADIUS, 0)
        hi = np.minimum(t.max(axis=0) + APPROACH_RADIUS + 1, shape)
        box = tuple(slice(int(a), int(b)) for a, b in zip(lo, hi, strict=True))
        u = t - lo
        a = _approach_field(p[box])[u[:, 0], u[:, 1], u[:, 2]]
    else:
        q = t[:, None, :] + _OFFSETS[None, :, :]  # (M, 125, 3)
        inside = np.all((q >= 0) & (q < shape), axis=-1)
        qc = np.clip(q, 0, shape - 1)
        occ = p[qc[..., 0], qc[..., 1], qc[..., 2]] & inside
        a = occ.astype(float) @ _OFFSETS.astype(float)  # (M, 3), exact integers
    zero = ~np.any(a != 0.0, axis=1)
    if np.any(zero) and p.any():
        centroid = np.argwhere(p).mean(axis=0)
        fb = centroid[None, :] - t[zero]
        ok = np.linalg.norm(fb, axis=1) > 1e-9
        idx = np.flatnonzero(zero)
        a[idx[ok]] = fb[ok]
        zero[idx[ok]] = False
    if np.any(zero):
        centre = 0.5 * (shape - 1)
        fb = centre[None, :] - t[zero]
        ok = np.linalg.norm(fb, axis=1) > 1e-9
        idx = np.flatnonzero(zero)
        a[idx[ok]] = fb[ok]
        zero[idx[ok]] = False
    a[zero] = DEFAULT_APPROACH
    return a / np.linalg.norm(a, axis=1, keepdims=True)


def _approach_field(p: NDArray[np.bool_]) -> NDArray[np.float64]:
    """``sum over |v - u|_inf <= 2, P(v)`` of ``(v - u)`` at every voxel ``u``, (R, R, R, 3):
    per axis a correlation with ``[-2 .. 2]`` along it and box sums along the others
    (outside the grid counts as empty). Small integers in float64: exactly the sums of
    :func:`approach_vectors`' gather."""
    f = p.astype(np.float64)
    ramp = np.arange(-APPROACH_RADIUS, APPROACH_RADIUS + 1, dtype=np.float64)
    box = np.ones(2 * APPROACH_RADIUS + 1)
    out = np.empty((*p.shape, 3))
    for axis in range(3):
        g = f
        for b in range(3):
            g = ndimage.correlate1d(g, ramp if b == axis else box, axis=b, mode="constant")
        out[..., axis] = g
    return out


def approach_vector(projected: ArrayLike, target: ArrayLike) -> NDArray[np.float64]:
    """Unit approach vector (3,) at one target voxel (see :func:`approach_vectors`)."""
    return approach_vectors(projected, np.asarray(target).reshape(1, 3))[0]


# ---------------------------------------------------------------------- the touch line
def approach_lines(
    shape: ArrayLike, targets: ArrayLike, approaches: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Entry points (M, 3) and unit directions (M, 3) of the touch lines.

    The line passes through the target voxel's centre ``v_t + 0.5`` with
    direction ``a``; the entry point is where ``v_t + 0.5 - t a`` (t >= 0) leaves
    the box ``[0, R]^3``, in continuous voxel coordinates.
    """
    s = _shape3(shape).astype(float)
    t = np.asarray(targets, dtype=float).reshape(-1, 3)
    a = _unit(np.asarray(approaches, dtype=float).reshape(-1, 3), "approach")
    c = t + 0.5
    with np.errstate(divide="ignore", invalid="ignore"):
        # moving along -a: axis i reaches face 0 if a_i > 0, face R if a_i < 0
        ti = np.where(a > 0, c / a, np.where(a < 0, (c - s) / a, np.inf))
    tt = ti.min(axis=1)
    entry = np.clip(c - tt[:, None] * a, 0.0, s)
    return entry, a


def approach_line(
    shape: ArrayLike, target: ArrayLike, approach: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Entry point (3,) and unit direction (3,) of one touch line (:func:`approach_lines`)."""
    e, a = approach_lines(
        shape, np.asarray(target).reshape(1, 3), np.asarray(approach).reshape(1, 3)
    )
    return e[0], a[0]


def start_voxel(shape: ArrayLike, target: ArrayLike, approach: ArrayLike) -> NDArray[np.int64]:
    """Start voxel v_s (3,): where the half-line ``v_t - t a`` leaves the grid.

    It is the voxel containing the touch line's entry point (the first voxel the
    probe enters moving along ``+a``).
    """
    entry, a = approach_line(shape, target, approach)
    return _entry_voxels(entry[None], a[None], _shape3(shape))[0]


def start_voxels(shape: ArrayLike, targets: ArrayLike, approaches: ArrayLike) -> NDArray[np.int64]:
    """Start voxels (M, 3) for many targets (see :func:`start_voxel`)."""
    entry, a = approach_lines(shape, targets, approaches)
    return _entry_voxels(entry, a, _shape3(shape))


# ---------------------------------------------------------------------- DDA
def _entry_voxels(
    p: NDArray[np.float64], d: NDArray[np.float64], shape: NDArray[np.int64]
) -> NDArray[np.int64]:
    """The voxel a line at point ``p`` moving along ``d`` is in (points on a plane
    belong to the voxel on the side the line moves to), clipped to the grid."""
    r = np.round(p)
    p = np.where(np.abs(p - r) < _SNAP, r, p)
    idx = np.floor(p)
    idx = np.where((d < 0) & (p == idx), idx - 1, idx)
    return np.clip(idx, 0, shape - 1).astype(np.int64)


def traverse_many_flat(
    starts: ArrayLike,
    directions: ArrayLike,
    shape: ArrayLike,
    stop: NDArray[np.bool_] | None = None,
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """:func:`traverse_many` as flat voxel indices: ``flats`` (M, K) int64, padded with 0,
    and ``counts`` (M,); line ``m`` enters ``flats[m, :counts[m]]`` in order.

    The loop is over steps (at most ``sum(shape)``), vectorised over lines. Each step
    works on the lines still moving plus those that stopped since the working set was
    last compacted (it is compacted when fewer than half of it still move); the voxel
    indices are kept as floats (exact integers), so every crossing time is the same
    ``(plane - start) / d`` to the last bit and the voxels are exactly those of a
    step-by-step traversal (tests: against one on random lines and lattice corners).
    """
    s = _shape3(shape)
    sf = s.astype(float)
    p0 = np.asarray(starts, dtype=float).reshape(-1, 3)
    d = _unit(np.asarray(directions, dtype=float).reshape(-1, 3))
    m = p0.shape[0]
    zero = d == 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (0.0 - p0) / d
        t2 = (sf - p0) / d
    inside0 = (p0 >= 0.0) & (p0 < sf)
    tlo = np.where(zero, np.where(inside0, -np.inf, np.inf), np.minimum(t1, t2))
    thi = np.where(zero, np.where(inside0, np.inf, -np.inf), np.maximum(t1, t2))
    t_enter = np.maximum(tlo.max(axis=1), 0.0)
    t_exit = thi.min(axis=1)
    active = t_exit > t_enter + _TIE
    cur0 = _entry_voxels(p0 + np.where(np.isfinite(t_enter), t_enter, 0.0)[:, None] * d, d, s)
    strides = np.array([s[1] * s[2], s[2], 1], dtype=np.int64)
    flat0 = cur0 @ strides
    counts = active.astype(np.int64)
    stop_flat = None if stop is None else np.asarray(stop, dtype=bool).reshape(-1)
    w = np.flatnonzero(active)  # the working set (indices of lines)
    if stop_flat is not None and w.size:
        w = w[~stop_flat[flat0[w]]]
    cur = cur0[w].astype(float)
    ahead = (d[w] > 0).astype(float)  # the next plane: cur + 1 moving up, cur moving down
    # a zero component's crossing is (plane + inf) / +0 = +inf, without a select per step
    pz = np.where(zero[w], -np.inf, p0[w])
    dz = np.where(zero[w], 0.0, d[w])
    step = np.sign(dz)
    beyond = np.where(step > 0, sf, np.where(step < 0, -1.0, -2.0))  # the index past the grid
    t_last = t_exit[w] - _TIE
    alive = np.ones(w.size, dtype=bool)
    cnt = np.ones(w.size, dtype=np.int64)  # voxels each working line has entered so far
    stf = strides.astype(float)
    blocks: list[tuple[NDArray[np.int64], int, NDArray[np.float64]]] = []
    rec: list[NDArray[np.float64]] = []
    k0, k = 1, 0
    with np.errstate(divide="ignore", invalid="ignore"):  # once, not per step
        for k in range(1, int(s.sum()) + 4):
            if w.size == 0:
                break
            tn = (cur + ahead - pz) / dz
            tmin = np.minimum(np.minimum(tn[:, 0], tn[:, 1]), tn[:, 2])
            go = alive & (tmin < t_last)
            # every axis crossing at the same time steps together (edges, corners)
            cur = cur + (tn <= (tmin + _TIE * np.maximum(1.0, np.abs(tmin)))[:, None]) * step
            out = cur == beyond
            go &= ~(out[:, 0] | out[:, 1] | out[:, 2])
            flat = cur @ stf
            rec.append(flat)  # stopped lines record garbage here; their count masks it
            cnt += go  # a stop voxel is entered (counted), then the line ends
            if stop_flat is not None:
                # a stopped line's index may lie off the grid: wrapped, and masked by go
                go &= ~stop_flat.take(flat.astype(np.int64), mode="wrap")
            alive = go
            n_alive = int(np.count_nonzero(alive))
            if 2 * n_alive < w.size:
                blocks.append((w, k0, np.stack(rec, axis=1)))
                counts[w] = cnt
                rec, k0 = [], k + 1
                keep = np.flatnonzero(alive)
                w, cur, ahead, pz, dz, step, beyond, t_last, cnt = (
                    w[keep], cur[keep], ahead[keep], pz[keep], dz[keep], step[keep],
                    beyond[keep], t_last[keep], cnt[keep],
                )  # fmt: skip
                alive = np.ones(w.size, dtype=bool)
    if rec:
        blocks.append((w, k0, np.stack(rec, axis=1)))
        counts[w] = cnt
    width = int(counts.max()) if m else 0
    flats = np.zeros((m, width), dtype=np.int64)
    if width:
        flats[:, 0] = np.where(active, flat0, 0)
    for rows, ka, block in blocks:
        kb = min(ka + block.shape[1], width)
        if kb > ka:
            valid = (ka + np.arange(kb - ka))[None, :] < counts[rows][:, None]
            flats[rows, ka:kb] = np.where(valid, block[:, : kb - ka], 0.0).astype(np.int64)
    return flats, counts


def traverse_many(
    starts: ArrayLike,
    directions: ArrayLike,
    shape: ArrayLike,
    stop: NDArray[np.bool_] | None = None,
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Amanatides-Woo traversal of many lines at once.

    Args:
        starts: (M, 3) points in continuous voxel coordinates (inside the box,
            on its surface, or outside: the line is clipped to ``[0, R]^3``).
        directions: (M, 3) directions (normalised here).
        shape: grid shape.
        stop: optional bool grid (``shape``): a line ends at the first voxel it
            enters that is True there (that voxel included); the voxels before are
            exactly those of the full traversal.

    Returns:
        ``voxels`` (M, K, 3) int64 padded with -1 and ``counts`` (M,): line ``m``
        enters ``voxels[m, :counts[m]]`` in order, every voxel it passes through
        with positive length, from the start point along ``+d`` until it leaves
        the grid. Where the line crosses several voxel planes at once (through
        an edge or a corner) all those axes step together, so voxels the line
        only touches in a point or an edge are not listed (matching dense
        sampling of the line). See :func:`traverse_many_flat` for the loop.
    """
    s = _shape3(shape)
    flats, counts = traverse_many_flat(starts, directions, s, stop=stop)
    valid = np.arange(flats.shape[1])[None, :] < counts[:, None]
    vox = np.stack(np.unravel_index(flats, tuple(int(x) for x in s)), axis=-1).astype(np.int64)
    return np.where(valid[:, :, None], vox, -1), counts


def traverse(start_coords: ArrayLike, direction: ArrayLike, shape: ArrayLike) -> NDArray[np.int64]:
    """Voxels (K, 3) one line enters, in order (Amanatides-Woo 3-D DDA).

    ``start_coords`` is a point in continuous voxel coordinates (typically the
    entry point from :func:`approach_line`), ``direction`` the direction of
    travel. See :func:`traverse_many` for the exact rules.
    """
    vox, counts = traverse_many(
        np.asarray(start_coords).reshape(1, 3), np.asarray(direction).reshape(1, 3), shape
    )
    return vox[0, : counts[0]]


def traverse_segments(
    starts: ArrayLike, ends: ArrayLike
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Voxels (unclipped) many segments ``starts[m] -> ends[m]`` pass through, in order.

    The rules are those of the sampled-path voxelisation of the physical
    probe, kept exactly (its results files depend on them). They differ from
    :func:`traverse_many` in three ways:

    * a crossing of voxel planes is located by its segment parameter
      ``t`` in ``[0, 1]`` rounded to 12 decimals, so two crossings are
      simultaneous (the axes step together) only when their rounded ``t`` are
      equal. A line through a voxel edge or corner in exact arithmetic is, in
      floating point, usually a few ulps off, and then the voxels touching
      only that edge or corner are listed too (:func:`traverse_many` merges
      crossings within ``1e-9`` voxel lengths);
    * both end points' voxels (``floor``) are included, so a segment ending
      exactly on a plane includes the voxel beyond it; crossings within
      ``1e-9`` (in ``t``) of either end are ignored;
    * nothing is clipped to a grid (no ``shape``): the caller drops voxels
      outside it.

    Args:
        starts: (M, 3) segment start points in continuous voxel coordinates.
        ends: (M, 3) segment end points.

    Returns:
        ``voxels`` (M, K, 3) int64 padded with -1 and ``counts`` (M,):
        segment ``m`` passes through ``voxels[m, :counts[m]]`` in order (no
        voxel twice in a row).
    """
    u0 = np.asarray(starts, dtype=float).reshape(-1, 3)
    u1 = np.asarray(ends, dtype=float).reshape(-1, 3)
    m = u0.shape[0]
    d = u1 - u0
    v0 = np.floor(u0).astype(np.int64)
    v1 = np.floor(u1).astype(np.int64)
    n_ax = np.abs(v1 - v0)  # planes crossed per axis
    kmax = int(n_ax.max()) if m else 0
    j = np.arange(kmax, dtype=np.int64)
    # plane j (0-based) crossed along each axis: v0 + 1 + j moving up, v0 - j moving down
    planes = np.where((d > 0)[:, :, None], v0[:, :, None] + 1 + j, v0[:, :, None] - j).astype(
        float
    )  # (M, 3, kmax)
    valid = j[None, None, :] < n_ax[:, :, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        tc = (planes - u0[:, :, None]) / d[:, :, None]
    tc = np.where(valid, np.round(tc, 12), np.inf).reshape(m, 3 * kmax)
    tc = np.sort(tc, axis=1)
    dup = np.zeros_like(tc, dtype=bool)
    dup[:, 1:] = tc[:, 1:] == tc[:, :-1]
    eps = 1e-9
    inner = ~dup & (tc > eps) & (tc < 1.0 - eps)
    tc = np.sort(np.where(inner, tc, np.inf), axis=1)
    nt = inner.sum(axis=1)
    kt = int(nt.max()) if m else 0
    # interval bounds 0, t_1 .. t_n, 1 and the voxel of each interval's midpoint
    bounds = np.concatenate([np.zeros((m, 1)), tc[:, :kt], np.full((m, 1), np.inf)], axis=1)
    bounds[np.arange(m), nt + 1] = 1.0
    mids = 0.5 * (bounds[:, :-1] + bounds[:, 1:])  # (M, kt + 1)
    ok = np.arange(kt + 1)[None, :] <= nt[:, None]
    with np.errstate(invalid="ignore"):
        pts = u0[:, None, :] + np.where(ok, mids, 0.0)[:, :, None] * d[:, None, :]
    vox = np.floor(pts).astype(np.int64)
    same = np.all(v0 == v1, axis=1)
    vox[same, 0] = v0[same]
    ok[same, 1:] = False
    keep = ok.copy()
    keep[:, 1:] &= np.any(vox[:, 1:] != vox[:, :-1], axis=2)
    # then the end point's voxel, if the last listed one is not it
    last = np.take_along_axis(vox, (nt[:, None, None] * ~same[:, None, None]), axis=1)[:, 0]
    add_end = np.any(last != v1, axis=1)
    vox = np.concatenate([vox, v1[:, None, :]], axis=1)
    keep = np.concatenate([keep, add_end[:, None]], axis=1)
    counts = keep.sum(axis=1).astype(np.int64)
    k = int(counts.max()) if m else 0
    order = np.argsort(~keep, axis=1, kind="stable")[:, :k]
    out = np.take_along_axis(vox, order[:, :, None], axis=1)
    out[~(np.arange(k)[None, :] < counts[:, None])] = -1
    return out, counts
