"""Hypotheses conditioned on a contact: every hypothesis's surface nudged toward it.

The thesis re-weights a fixed set of hypotheses; a touch can only move weight between
them. Where the contact lies a voxel in front of or behind where a hypothesis has its
surface, that hypothesis is wrong there whatever its weight, and so is every combination
of such hypotheses. :func:`warp_to_contact` moves each hypothesis's surface near the
contact toward it by a smooth, local displacement along the approach, the way a deformable
model is fitted to a measured point:

    h_i'(x) = h_i(x + delta_i g(x) a),    g(x) = exp(-|x - p|^2 / (2 sigma^2))

* ``p``: the contact voxel (voxel index coordinates: a voxel's value sits at its index);
* ``a``: the unit approach direction (voxel frame), the way the probe moved;
* ``delta_i``: where hypothesis i first reaches 0.5 along the line through ``p`` along
  ``a`` (its predicted contact), minus where the contact is (voxels along ``a``):
  positive where the hypothesis is too small there (its surface lies deeper), negative
  where it is too large; a hypothesis with nothing on the line counts as too small;
  clipped to ``[-cap, cap]`` (:func:`surface_offsets`);
* ``sigma`` (voxels): the size of the patch that moves with the contact.

At ``p`` the warped hypothesis takes its own surface value, ``h_i(p + delta_i a)``, so
(within the cap) its surface passes through the contact, and the surface around it
moves with it, less the farther away. The map ``x -> x + delta_i g(x) a`` is one-to-one
(the surface is moved, not folded) while ``|delta_i| < sigma sqrt(e)``; the cap keeps
it there (:func:`check_warp`). Values are sampled trilinearly. Voxels in ``keep`` (the
view's seen voxels, which every generated hypothesis has exactly) are left as they were.

The weights are not touched: the update re-weights the hypotheses first, with the
evidence as it came; the warp then conditions them for the touches that follow. A warped
run's Jaccard can therefore exceed the oracle bound of the prior's hypotheses.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Iterator, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from core.errors import ConfigError
from core.geometry import approach_line, traverse_many

#: the largest ``cap / sigma`` for which the displacement cannot fold the surface
#: (``|delta| max |g'| < 1``, ``max |g'| = 1 / (sigma sqrt(e))``)
MAX_CAP_RATIO = float(np.sqrt(np.e))
#: the patch reaches this many sigmas from the contact (beyond it, g < 1.2e-4)
REACH_SIGMAS = 3.0


def check_warp(sigma: float, cap: float) -> tuple[float, float]:
    """``(sigma, cap)`` as floats, else a one-line :class:`ConfigError`: ``sigma >= 0``
    (0: no warp) and ``0 < cap < sigma sqrt(e)`` (no fold) when ``sigma > 0``."""
    s, c = float(sigma), float(cap)
    if not (np.isfinite(s) and s >= 0.0):
        raise ConfigError(f"--warp {sigma!r} must be a finite number of voxels >= 0 (0: off)")
    if s > 0.0 and not (np.isfinite(c) and 0.0 < c < MAX_CAP_RATIO * s):
        raise ConfigError(
            f"--warp-cap {cap!r} must lie in (0, {MAX_CAP_RATIO * s:.4g}) voxels at --warp {s:g} "
            "(a larger shift would fold the surface)"
        )
    return s, c


def surface_offsets(
    hypotheses: NDArray[np.floating],
    contact_voxel: ArrayLike,
    approach: ArrayLike,
    cap: float,
) -> NDArray[np.float64]:
    """``delta_i`` (N,), voxels: hypothesis i's first voxel >= 0.5 on the line through the
    contact voxel's centre along ``approach`` (from where that line enters the grid), minus
    the contact voxel, measured along the approach between voxel centres; a hypothesis with
    nothing on the line gets ``+cap``; all clipped to ``[-cap, cap]``.

    Args:
        hypotheses: (N, R, R, R) values in [0, 1].
        contact_voxel: (3,) int voxel index of the contact.
        approach: (3,) direction the probe moved (voxel frame; normalised here).
        cap: Largest shift (voxels), > 0.
    """
    h = np.asarray(hypotheses)
    shape = h.shape[1:]
    p = np.asarray(contact_voxel, dtype=np.int64).reshape(3)
    entry, a = approach_line(shape, p, approach)
    vox, counts = traverse_many(entry.reshape(1, 3), a.reshape(1, 3), shape)
    line = vox[0, : int(counts[0])]
    at = np.flatnonzero((line == p).all(axis=1))
    if at.size == 0:  # pragma: no cover - the line is cast through p's centre
        raise ConfigError(f"contact voxel {p.tolist()} is not on its own approach line")
    f = int(at[0])
    pos = (line + 0.5 - entry) @ a  # each line voxel's centre along the line (voxels)
    on = h[:, line[:, 0], line[:, 1], line[:, 2]] >= 0.5  # (N, L)
    has = on.any(axis=1)
    first = on.argmax(axis=1)
    delta = np.where(has, pos[first] - pos[f], float(cap))
    return np.clip(delta, -float(cap), float(cap))


def warp_to_contact(
    hypotheses: NDArray[np.float32],
    contact_voxel: ArrayLike,
    approach: ArrayLike,
    sigma: float,
    cap: float,
    keep: NDArray[np.bool_] | None = None,
) -> NDArray[np.float32]:
    """The hypotheses (N, R, R, R) with every surface near the contact moved toward it
    (module docstring); a new array, the input is not changed.

    Args:
        hypotheses: (N, R, R, R) float32 values in [0, 1].
        contact_voxel: (3,) int voxel index of the contact.
        approach: (3,) direction the probe moved (voxel frame; normalised here).
        sigma: Patch size (voxels) > 0 (0: an unchanged copy).
        cap: Largest shift (voxels), in (0, sigma sqrt(e)).
        keep: (R, R, R) bool voxels left as they are (e.g. the view's seen voxels).

    Raises:
        ConfigError: ``sigma`` or ``cap`` out of range (:func:`check_warp`).
    """
    sigma, cap = check_warp(sigma, cap)
    h = np.asarray(hypotheses, dtype=np.float32)
    if sigma == 0.0:
        return h.copy()
    delta = surface_offsets(h, contact_voxel, approach, cap)
    return shift_toward(h, contact_voxel, approach, delta, sigma, keep=keep)


def shift_toward(
    hypotheses: NDArray[np.float32],
    contact_voxel: ArrayLike,
    approach: ArrayLike,
    delta: NDArray[np.float64],
    sigma: float,
    keep: NDArray[np.bool_] | None = None,
) -> NDArray[np.float32]:
    """``h_i(x + delta_i g(x) a)`` for every hypothesis (a new array): the shift of
    :func:`warp_to_contact` with the offsets ``delta`` (N,) given (voxels along ``approach``;
    :func:`surface_offsets` gives them). Vectorised over hypotheses and the patch's voxels:
    one :func:`trilinear` pass per distinct offset, over every hypothesis with it."""
    h = np.asarray(hypotheses, dtype=np.float32)
    out = h.copy()
    delta = np.asarray(delta, dtype=np.float64).reshape(-1)
    if delta.shape[0] != h.shape[0]:
        raise ConfigError(
            f"warp offsets: got {delta.shape[0]}, expected one per hypothesis ({h.shape[0]})"
        )
    moved = np.flatnonzero(np.abs(delta) > 0.0)
    if moved.size == 0 or float(sigma) <= 0.0:
        return out
    shape = np.asarray(h.shape[1:])
    p = np.asarray(contact_voxel, dtype=np.int64).reshape(3)
    a = np.asarray(approach, dtype=np.float64).reshape(3)
    a = a / np.linalg.norm(a)
    reach = int(np.ceil(REACH_SIGMAS * float(sigma)))
    lo = np.maximum(p - reach, 0)
    hi = np.minimum(p + reach + 1, shape)
    # the box the samples can come from: the patch grown by the largest shift, plus one for
    # trilinear
    grow = int(np.ceil(float(np.abs(delta).max()))) + 1
    src_lo = np.maximum(lo - grow, 0)
    src_hi = np.minimum(hi + grow, shape)
    axes = [np.arange(lo[d], hi[d], dtype=np.float64) for d in range(3)]
    x = np.stack(np.meshgrid(*axes, indexing="ij"), axis=0)  # (3, bx, by, bz) voxel coords
    rel = x - p.reshape(3, 1, 1, 1)
    g = np.exp(-(rel**2).sum(axis=0) / (2.0 * float(sigma) ** 2))  # (bx, by, bz)
    at = x - src_lo.reshape(3, 1, 1, 1)  # the patch in the source box's coordinates
    ag = a.reshape(3, 1, 1, 1) * g[None]
    # hypotheses with the same offset sample the same points (the offsets take a few values:
    # clipped at +-cap, or a step along the line): one trilinear pass per distinct offset
    values, group = np.unique(delta[moved], return_inverse=True)
    warped = np.empty((moved.size, *g.shape), dtype=np.float32)
    for j, d in enumerate(values):
        rows = np.flatnonzero(group == j)
        # slice the box first, then take the hypotheses: no copy of whole hypotheses
        src = h[:, src_lo[0]:src_hi[0], src_lo[1]:src_hi[1], src_lo[2]:src_hi[2]][moved[rows]]  # fmt: skip
        warped[rows] = trilinear(src, at + d * ag)
    block = out[:, lo[0] : hi[0], lo[1] : hi[1], lo[2] : hi[2]]  # fmt: skip  (a view of out)
    if keep is not None:
        kb = np.asarray(keep, dtype=bool)[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]]  # fmt: skip
        warped = np.where(kb[None], block[moved], warped)
    block[moved] = np.clip(warped, 0.0, 1.0)
    return out


def trilinear(src: NDArray[np.float32], pos: NDArray[np.float64]) -> NDArray[np.float32]:
    """Every volume of ``src`` (K, X, Y, Z) sampled at the same points ``pos`` (3, ...) (voxel
    index coordinates of ``src``): (K, ...) float32, bit for bit what
    ``scipy.ndimage.map_coordinates(src[k], pos, order=1, mode="nearest")`` gives for each k
    (the test checks it). ndimage's order-1 interpolation sums its corners in order, each
    value times its weight along x, then y, then z, in float64, beyond the edges repeating
    them; this sums the same products in the same order, vectorised over the volumes, so K
    volumes at the same points cost one pass where ndimage over a (K, X, Y, Z) array would
    weigh 16 corners for each (its k axis is interpolated too)."""
    k = src.shape[0]
    dims = src.shape[1:]
    flat = np.ascontiguousarray(src).reshape(k, -1)
    corner_index: list[tuple[NDArray[np.int64], NDArray[np.int64]]] = []
    weights: list[tuple[NDArray[np.float64], NDArray[np.float64]]] = []
    for d in range(3):
        f = np.floor(pos[d])
        t = pos[d] - f
        i0 = f.astype(np.int64)
        n = int(dims[d])
        corner_index.append((np.clip(i0, 0, n - 1), np.clip(i0 + 1, 0, n - 1)))
        weights.append((1.0 - t, t))
    sy, sx = int(dims[2]), int(dims[1] * dims[2])
    out = np.zeros((k, *pos.shape[1:]), dtype=np.float64)
    for cx, cy, cz in itertools.product((0, 1), repeat=3):
        idx = corner_index[0][cx] * sx + corner_index[1][cy] * sy + corner_index[2][cz]
        term = np.take(flat, idx, axis=1).astype(np.float64)
        term *= weights[0][cx]
        term *= weights[1][cy]
        term *= weights[2][cz]
        out += term
    return out.astype(np.float32)


def replay_warps(
    hypotheses: NDArray[np.float32],
    contacts: Sequence[ArrayLike | None],
    approaches: Sequence[ArrayLike],
    warped: Sequence[bool],
    sigma: float,
    cap: float,
    keep: NDArray[np.bool_] | None = None,
) -> NDArray[np.float32]:
    """The hypotheses a warped run ended with, from the prior's and its touches, in order:
    each touch's contact voxel (``None``: no contact), approach, and whether it warped
    (``touches.csv``: ``contact_voxel``, ``approach``, ``warped_hypotheses`` not empty), with
    the run's ``--warp`` / ``--warp-cap`` and the view's voxels as ``keep``. The same array
    the run's belief held, bit for bit (the same calls in the same order)."""
    if not (len(contacts) == len(approaches) == len(warped)):
        raise ConfigError(
            f"replay_warps: {len(contacts)} contacts, {len(approaches)} approaches and "
            f"{len(warped)} warp flags, expected one of each per touch"
        )
    h = np.asarray(hypotheses, dtype=np.float32)
    touches = list(zip(contacts, approaches, warped, strict=True))
    for after, _ in warps_touch_by_touch(h, touches, sigma, cap, keep):
        h = after
    return h


def warps_touch_by_touch(
    hypotheses: NDArray[np.float32],
    touches: Iterable[tuple[ArrayLike | None, ArrayLike, bool]],
    sigma: float,
    cap: float,
    keep: NDArray[np.bool_] | None = None,
) -> Iterator[tuple[NDArray[np.float32], bool]]:
    """:func:`replay_warps` one touch at a time. ``touches``: per touch, its contact voxel
    (``None``: no contact), approach and whether it warped. Yields, after each touch, the
    hypotheses the run held then and whether that touch warped them (when not, the same
    array as before it)."""
    h = np.asarray(hypotheses, dtype=np.float32)
    for contact, approach, did in touches:
        if did and contact is not None:
            h = warp_to_contact(h, contact, approach, sigma, cap, keep=keep)
            yield h, True
        else:
            yield h, False


__all__ = [
    "MAX_CAP_RATIO",
    "check_warp",
    "replay_warps",
    "shift_toward",
    "surface_offsets",
    "trilinear",
    "warp_to_contact",
    "warps_touch_by_touch",
]
