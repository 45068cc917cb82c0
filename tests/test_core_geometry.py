"""Geometry: surface, approach vector at walls, the touch line, DDA vs references."""

import numpy as np
import pytest
from conftest import box_voxels

from core import (
    approach_line,
    approach_vector,
    start_voxel,
    surface_voxels,
    traverse,
    traverse_many,
)
from core.geometry import DEFAULT_APPROACH, approach_vectors


def test_surface_voxels_of_a_box_voxels():
    p = box_voxels((10, 10, 10), (2, 2, 2), (7, 7, 7))  # 5^3 box
    s = surface_voxels(p)
    assert s.sum() == 5**3 - 3**3
    assert not s[4, 4, 4] and s[2, 4, 4] and s[6, 6, 6]
    # touching the grid border: outside counts as empty
    full = np.ones((3, 3, 3), bool)
    assert surface_voxels(full).sum() == 26


@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("side", [0, 1])
def test_approach_vector_at_flat_wall_is_inward_normal(axis, side):
    p = box_voxels((16, 16, 16), (3, 3, 3), (13, 13, 13))
    t = np.array([8, 8, 8])
    t[axis] = 3 if side == 0 else 12  # a face voxel, away from edges
    a = approach_vector(p, t)
    n = np.zeros(3)
    n[axis] = 1.0 if side == 0 else -1.0  # into the box
    assert np.allclose(a, n)


def test_approach_vector_at_an_edge_bisects():
    p = box_voxels((16, 16, 16), (3, 3, 3), (13, 13, 13))
    a = approach_vector(p, [3, 3, 8])
    assert np.allclose(a, [1 / np.sqrt(2), 1 / np.sqrt(2), 0.0])


def test_approach_vector_fallbacks():
    # a symmetric 5x5x5 neighbourhood: a = 0 -> direction to the centroid of P
    p = np.zeros((20, 20, 20), bool)
    p[1:6, 1:6, 1:6] = True  # target (3,3,3) sees a full symmetric block
    p[15, 15, 15] = True  # shifts the centroid away
    c = np.argwhere(p).mean(axis=0)
    a = approach_vector(p, [3, 3, 3])
    assert np.allclose(a, (c - 3) / np.linalg.norm(c - 3))
    # single voxel: a = 0, centroid = itself -> grid centre
    q = np.zeros((10, 10, 10), bool)
    q[2, 3, 4] = True
    d = np.array([4.5, 4.5, 4.5]) - [2, 3, 4]
    assert np.allclose(approach_vector(q, [2, 3, 4]), d / np.linalg.norm(d))
    # single voxel at the exact grid centre of an odd grid: the fixed default
    r = np.zeros((9, 9, 9), bool)
    r[4, 4, 4] = True
    assert np.allclose(approach_vector(r, [4, 4, 4]), DEFAULT_APPROACH)
    # batch equals single calls
    t = np.argwhere(surface_voxels(p))[:20]
    batch = approach_vectors(p, t)
    assert np.allclose(batch, [approach_vector(p, x) for x in t])


def test_approach_line_and_start_voxel():
    shape = (10, 10, 10)
    target = np.array([4, 5, 6])
    a = np.array([0.0, 0.0, -1.0])  # probe moves down: enters from the top face
    e, d = approach_line(shape, target, a)
    assert np.allclose(e, [4.5, 5.5, 10.0]) and np.allclose(d, a)
    assert np.array_equal(start_voxel(shape, target, a), [4, 5, 9])
    rng = np.random.default_rng(1)
    for _ in range(200):
        t = rng.integers(0, 10, 3)
        a = rng.normal(size=3)
        e, d = approach_line(shape, t, a)
        # on the box surface, and the line passes through the target centre
        assert np.all(e >= -1e-9) and np.all(e <= 10 + 1e-9)
        assert np.isclose(min(e.min(), 10 - e.max()), 0.0, atol=1e-9)
        s = np.dot(t + 0.5 - e, d)
        assert s >= 0 and np.allclose(e + s * d, t + 0.5)
        path = traverse(e, d, shape)
        assert np.array_equal(path[0], start_voxel(shape, t, a))
        assert np.any(np.all(path == t, axis=1))


def exact_reference(p0, d, shape):
    """Voxels of a line from plane crossings: sample at the midpoint of every
    interval between consecutive distinct crossings (exact)."""
    d = np.asarray(d, float) / np.linalg.norm(d)
    s = np.asarray(shape, float)
    if np.any((d == 0) & ((p0 < 0) | (p0 >= s))):
        return np.zeros((0, 3), int)
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (0 - p0) / d, (s - p0) / d
    lo = np.where(d == 0, -np.inf, np.minimum(t1, t2))
    hi = np.where(d == 0, np.inf, np.maximum(t1, t2))
    te, tx = max(lo.max(), 0.0), hi.min()
    if tx <= te + 1e-9:
        return np.zeros((0, 3), int)
    ts = [te, tx]
    for a in range(3):
        if d[a] != 0:
            m = np.arange(int(s[a]) + 1)
            t = (m - p0[a]) / d[a]
            ts.extend(t[(t > te) & (t < tx)])
    ts = np.unique(ts)
    ts = ts[np.concatenate([[True], np.diff(ts) > 1e-9])]
    mids = 0.5 * (ts[:-1] + ts[1:])
    return np.floor(p0 + mids[:, None] * d).astype(int)


def dense_reference(p0, d, shape, h=1e-3):
    """Voxels of a line by sampling it every ``h`` voxel lengths."""
    d = np.asarray(d, float) / np.linalg.norm(d)
    t = np.arange(0, np.linalg.norm(shape) + 2, h) + h / 2
    v = np.floor(p0 + t[:, None] * d).astype(int)
    v = v[np.all((v >= 0) & (v < np.asarray(shape)), axis=1)]
    keep = np.concatenate([[True], np.any(np.diff(v, axis=0) != 0, axis=1)])
    return v[keep]


def test_dda_matches_exact_reference_on_random_lines():
    rng = np.random.default_rng(0)
    shape = (8, 9, 7)
    s = np.asarray(shape)
    starts, dirs = [], []
    for i in range(1500):
        p0 = rng.uniform(0, 1, 3) * s
        face = rng.integers(3)
        p0[face] = rng.choice([0, s[face]])
        d = rng.normal(size=3)
        if i % 4 == 0:
            d[rng.integers(3)] = 0.0  # in a coordinate plane
        if i % 8 == 0:
            d = np.zeros(3)
            d[rng.integers(3)] = rng.choice([-1, 1])  # axis-aligned
        if i % 5 == 0:
            p0 = np.round(p0)  # start on voxel edges / corners
        if i % 7 == 0:
            p0 = np.round(p0)
            d = rng.integers(-2, 3, 3).astype(float)  # through lattice corners
            if not d.any():
                d[0] = 1.0
        starts.append(p0)
        dirs.append(d)
        assert np.array_equal(traverse(p0, d, shape), exact_reference(p0, d, shape))
    # the batched traversal gives the same lines
    vox, counts = traverse_many(np.array(starts), np.array(dirs), shape)
    for m in range(len(starts)):
        assert np.array_equal(vox[m, : counts[m]], exact_reference(starts[m], dirs[m], shape))


@pytest.mark.parametrize(
    "p0, d",
    [
        ((0.0, 2.5, 3.5), (1, 0, 0)),  # axis-aligned
        ((0.0, 0.0, 2.5), (1, 1, 0)),  # through voxel edges (2-D diagonal)
        ((0.0, 0.0, 0.0), (1, 1, 1)),  # through voxel corners
        ((8.0, 3.0, 0.0), (-1, 2, 1)),  # corners, negative direction
        ((0.0, 1.3, 4.0), (0.7, 0.2, -0.4)),  # generic
    ],
)
def test_dda_matches_dense_sampling(p0, d):
    shape = (8, 8, 8)
    p0 = np.asarray(p0, float)
    assert np.array_equal(traverse(p0, d, shape), dense_reference(p0, d, shape))


def test_dda_edges_and_corners_step_together():
    v = traverse([0.0, 0.0, 0.0], [1, 1, 1], (4, 4, 4))
    assert v.tolist() == [[0, 0, 0], [1, 1, 1], [2, 2, 2], [3, 3, 3]]
    # a line in the top face plane lies outside the half-open grid
    assert traverse([0.0, 2.5, 4.0], [1, 0, 0], (4, 4, 4)).shape == (0, 3)
    # a line that misses the box
    assert traverse([-1.0, 5.0, 0.5], [1, 0, 0], (4, 4, 4)).shape == (0, 3)


def step_by_step_reference(starts, directions, shape, stop=None):
    """The traversal one step at a time, every line recomputed at every step (the
    implementation before the working-set loop): the voxels it must reproduce bit for bit."""
    from core.geometry import _TIE, _entry_voxels, _shape3, _unit

    s = _shape3(shape)
    sf = s.astype(float)
    p0 = np.asarray(starts, dtype=float).reshape(-1, 3)
    d = _unit(np.asarray(directions, dtype=float).reshape(-1, 3))
    m = p0.shape[0]
    zero = d == 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (0.0 - p0) / d, (sf - p0) / d
    inside0 = (p0 >= 0.0) & (p0 < sf)
    tlo = np.where(zero, np.where(inside0, -np.inf, np.inf), np.minimum(t1, t2))
    thi = np.where(zero, np.where(inside0, np.inf, -np.inf), np.maximum(t1, t2))
    t_enter, t_exit = np.maximum(tlo.max(axis=1), 0.0), thi.min(axis=1)
    active = t_exit > t_enter + _TIE
    cur = _entry_voxels(p0 + np.where(np.isfinite(t_enter), t_enter, 0.0)[:, None] * d, d, s)
    step = np.sign(d).astype(np.int64)
    out = [[tuple(cur[i])] if active[i] else [] for i in range(m)]
    strides = np.array([s[1] * s[2], s[2], 1])
    flat_stop = None if stop is None else np.asarray(stop, bool).reshape(-1)
    for i in np.flatnonzero(active):
        c = cur[i].copy()
        if flat_stop is not None and flat_stop[c @ strides]:
            continue
        while True:
            nb = np.where(d[i] > 0, c + 1, c).astype(float)
            with np.errstate(divide="ignore", invalid="ignore"):
                tn = np.where(zero[i], np.inf, (nb - p0[i]) / d[i])
            tmin = tn.min()
            if not tmin < t_exit[i] - _TIE:
                break
            c = c + np.where(tn <= tmin + _TIE * max(1.0, abs(tmin)), step[i], 0)
            if np.any((c < 0) | (c >= s)):
                break
            out[i].append(tuple(c))
            if flat_stop is not None and flat_stop[c @ strides]:
                break
    return out


def test_traverse_many_reproduces_the_step_by_step_traversal_bit_for_bit():
    from core.geometry import traverse_many_flat

    empty, empty_counts = traverse_many_flat(np.zeros((0, 3)), np.ones((0, 3)), (4, 4, 4))
    assert empty.shape == (0, 0) and empty_counts.shape == (0,)
    assert traverse_many(np.zeros((0, 3)), np.ones((0, 3)), (4, 4, 4))[0].shape == (0, 0, 3)
    rng = np.random.default_rng(7)
    for trial in range(60):
        n = int(rng.integers(1, 120))
        shape = tuple(int(x) for x in rng.integers(1, 14, 3))
        starts = rng.uniform(-3, 17, (n, 3))
        if trial % 3 == 0:
            starts = np.round(starts * 2) / 2  # on voxel planes, edges and corners
        dirs = rng.normal(size=(n, 3))
        if trial % 2 == 0:
            dirs = np.round(dirs)  # axis-aligned and lattice diagonals
        if trial % 5 == 0:
            dirs[rng.random(n) < 0.4, int(rng.integers(3))] = -0.0
        dirs[np.all(dirs == 0, axis=1)] = [1.0, 0.0, 0.0]
        stop = rng.random(shape) < rng.choice([0.0, 0.05, 0.3]) if trial % 4 else None
        expected = step_by_step_reference(starts, dirs, shape, stop)
        vox, counts = traverse_many(starts, dirs, shape, stop=stop)
        flats, flat_counts = traverse_many_flat(starts, dirs, shape, stop=stop)
        assert counts.tolist() == [len(e) for e in expected] == flat_counts.tolist()
        assert vox.shape == (n, max(counts.max(), 0), 3) == flats.shape + (3,)
        for i, e in enumerate(expected):
            assert [tuple(v) for v in vox[i, : counts[i]]] == e
            assert np.all(vox[i, counts[i] :] == -1) and np.all(flats[i, counts[i] :] == 0)
            if e:
                assert (
                    flats[i, : counts[i]].tolist()
                    == np.ravel_multi_index(np.array(e).T, shape).tolist()
                )


def test_approach_vectors_of_many_targets_equal_the_gathered_sums():
    # over 64 targets the sums come from a separable filter on the box around them; a blob
    # off-centre and against the grid's border, so that the box is a strict part of the grid
    rng = np.random.default_rng(5)
    p = np.zeros((20, 18, 16), bool)
    p[0:9, 3:12, 5:16] = rng.random((9, 9, 11)) < 0.7
    targets = np.argwhere(surface_voxels(p))
    assert len(targets) > 64
    many = approach_vectors(p, targets)
    few = np.concatenate(
        [approach_vectors(p, targets[i : i + 50]) for i in range(0, len(targets), 50)]
    )
    assert np.array_equal(many, few)
