"""core.patch (contact patches), core.mesh_ray (the ideal probe's mesh hit), and how a
patch observation enters the partial truth."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import trimesh

from core.errors import ConfigError, GridError
from core.grid import Grid
from core.mesh_ray import MeshRay
from core.observation import Observation, Outcome
from core.patch import PatchingProbe, contact_patch
from core.probe import IdealProbe
from core.truth import PartialTruth
from core.voxelize import ground_truth_voxels

SHAPE = (12, 12, 12)


def test_flat_patch_hand_computed():
    # contact at the centre of voxel (5, 5, 5), normal +z, radius 1 voxel:
    # the plane z = 5.5 passes through layer 5 only; the slab in front is layer 6
    p = contact_patch([5.5, 5.5, 5.5], [0, 0, 2.0], 1.0, SHAPE)
    cross = {(5, 5), (4, 5), (6, 5), (5, 4), (5, 6)}
    assert {tuple(v) for v in p.occupied} == {(i, j, 5) for i, j in cross}
    assert {tuple(v) for v in p.free} == {(i, j, 6) for i, j in cross}
    # a plane on a voxel boundary marks the voxel behind it, the one in front is free
    p = contact_patch([5.5, 5.5, 6.0], [0, 0, 1], 0.4, SHAPE)
    assert [tuple(v) for v in p.occupied] == [(5, 5, 5)]
    assert [tuple(v) for v in p.free] == [(5, 5, 6)]
    # slab 2 voxels: two layers in front
    p = contact_patch([5.5, 5.5, 5.5], [0, 0, -1], 0.4, SHAPE, slab=2.0)
    assert sorted(tuple(v) for v in p.free) == [(5, 5, 3), (5, 5, 4)]
    # clipped at the grid's edge
    p = contact_patch([0.5, 0.5, 0.5], [0, 0, 1], 1.0, SHAPE)
    assert {tuple(v) for v in p.occupied} == {(0, 0, 0), (1, 0, 0), (0, 1, 0)}


def _corners(vox):
    offs = np.array(list(itertools.product((0.0, 1.0), repeat=3)))
    return vox[:, None, :] + offs[None]


@pytest.mark.parametrize("normal", [(1, 2, 3), (-0.3, 0.9, 0.1), (1, 1, 1), (0, -1, 0.2)])
def test_tilted_patch_against_brute_force(normal):
    rng = np.random.default_rng(1)
    point = np.array([6.0, 6.0, 6.0]) + rng.uniform(-0.5, 0.5, 3)
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    radius = 2.5
    p = contact_patch(point, normal, radius, SHAPE)
    assert len(p.occupied) and len(p.free)
    assert not ({tuple(v) for v in p.occupied} & {tuple(v) for v in p.free})
    # every occupied voxel's cube meets the plane; every free voxel lies in front of it
    h_occ = (_corners(p.occupied) - point) @ n
    assert np.all(h_occ.min(axis=1) <= 1e-9) and np.all(h_occ.max(axis=1) >= -1e-9)
    h_free = (_corners(p.free) - point) @ n
    assert np.all(h_free.min(axis=1) >= -1e-9) and np.all(h_free.min(axis=1) <= 1.0 + 1e-9)
    # no holes: every point of the disc (inside radius - 0.9) lies in an occupied voxel
    u = np.cross(n, [1.0, 0, 0] if abs(n[0]) < 0.9 else [0, 1.0, 0])
    u /= np.linalg.norm(u)
    w = np.cross(n, u)
    s, t = np.meshgrid(np.linspace(-1, 1, 41), np.linspace(-1, 1, 41))
    keep = s**2 + t**2 <= 1
    disc = point + (radius - 0.9) * (s[keep, None] * u + t[keep, None] * w)
    occ = {tuple(v) for v in p.occupied}
    assert all(tuple(v) in occ for v in np.floor(disc).astype(int))


def test_bad_patch_input():
    with pytest.raises(GridError, match="non-zero normal"):
        contact_patch([1, 1, 1], [0, 0, 0], 1.0, SHAPE)
    with pytest.raises(GridError, match=">= 0 voxels"):
        contact_patch([1, 1, 1], [0, 0, 1], -1.0, SHAPE)


def test_truth_order_path_beats_patch_contact_beats_all():
    truth = PartialTruth(SHAPE)
    obs = Observation(
        path_voxels=[[1, 1, 1], [2, 2, 2]],
        contact_voxel=[3, 3, 3],
        outcome=Outcome.CONTACT,
        patch_voxels=[[2, 2, 2], [3, 3, 3], [4, 4, 4]],
        free_voxels=[[3, 3, 3], [5, 5, 5], [4, 4, 4]],
    )
    assert truth.add(obs) == 0
    state = truth.state.reshape(SHAPE)
    assert state[1, 1, 1] == 0 and state[2, 2, 2] == 0  # path wins over the patch
    assert state[3, 3, 3] == 1  # the contact wins over the slab
    assert state[4, 4, 4] == 1 and state[5, 5, 5] == 0  # patch over slab; slab alone free
    assert len(truth) == 5


@pytest.fixture(scope="module")
def box_setup():
    mesh = trimesh.creation.box((0.08, 0.06, 0.10))
    mesh.apply_translation([0.003, -0.002, 0.001])  # faces not on voxel boundaries
    grid = Grid.fit(mesh.bounds, 30, 26)
    return mesh, grid, ground_truth_voxels(mesh, grid)


def test_mesh_ray_first_hit_is_exact(box_setup):
    mesh, grid, _ = box_setup
    ray = MeshRay(mesh, grid)
    hit = ray.first_hit([0.01, 0.0, 0.5], [0, 0, -1])
    assert hit is not None
    np.testing.assert_allclose(hit.point, [0.01, 0.0, 0.051], atol=1e-12)
    np.testing.assert_allclose(hit.normal, [0, 0, 1], atol=1e-12)
    assert hit.distance == pytest.approx(0.449)
    # from inside, the first hit is the exit face; its normal is turned to face the line
    hit = ray.first_hit([0.0, 0.0, 0.0], [1, 0, 0])
    assert hit is not None and hit.point[0] == pytest.approx(0.043)
    np.testing.assert_allclose(hit.normal, [-1, 0, 0], atol=1e-12)
    assert ray.first_hit([0.5, 0.5, 0.5], [0, 0, 1]) is None
    np.testing.assert_allclose(ray.face_normals_at([[0.043, 0.0, 0.0]]), [[1, 0, 0]], atol=1e-12)


def test_mesh_rays_of_one_geometry_share_their_ray_tree(box_setup):
    from trimesh.ray.ray_triangle import RayMeshIntersector

    from core.mesh_ray import intersector

    mesh, grid, _ = box_setup
    same = trimesh.Trimesh(mesh.vertices.copy(), mesh.faces.copy(), process=False)
    assert intersector(mesh) is intersector(same)  # one tree per geometry in a process
    moved = same.copy()
    moved.apply_translation([0.01, 0.0, 0.0])
    assert intersector(moved) is not intersector(mesh)
    # the shared tree answers as a fresh intersector of the mesh does
    rng = np.random.default_rng(0)
    o = rng.uniform(-0.2, 0.2, size=(50, 3)) + [0, 0, 0.5]
    d = np.tile([0.0, 0.0, -1.0], (50, 1)) + rng.normal(scale=0.2, size=(50, 3))
    fresh = RayMeshIntersector(mesh).intersects_location(o, d, multiple_hits=True)
    shared = intersector(same).intersects_location(o, d, multiple_hits=True)
    for a, b in zip(fresh, shared, strict=True):
        np.testing.assert_array_equal(a, b)
    for k in range(10):
        a, b = MeshRay(mesh, grid).first_hit(o[k], d[k]), MeshRay(same, grid).first_hit(o[k], d[k])
        assert (a is None and b is None) or (a.point.tolist() == b.point.tolist())


def test_ideal_patch_on_a_box_face_is_true_evidence(box_setup):
    mesh, grid, gt = box_setup
    ideal = IdealProbe(gt, MeshRay(mesh, grid))
    radius_m = 0.008
    probe = PatchingProbe(ideal, grid, radius_m)
    target = np.array([13, 13, 29])
    obs = probe.touch(target, np.array([0.0, 0.0, -1.0]), target)
    assert obs.outcome == Outcome.CONTACT
    np.testing.assert_allclose(obs.extras["contact_normal"], [0, 0, 1], atol=1e-12)
    r_vox = radius_m / grid.pitch
    assert obs.extras["patch_occupied"] == len(obs.patch_voxels) >= int(np.pi * (r_vox - 1) ** 2)
    # the slab lies outside the box, the disc on its top layer of voxels
    assert not gt[tuple(obs.free_voxels.T)].any()
    top = np.flatnonzero(gt.any(axis=(0, 1))).max()
    assert set(obs.patch_voxels[:, 2].tolist()) == {top}
    assert gt[tuple(obs.patch_voxels.T)].mean() > 0.9
    # a miss gets no patch; a point probe's observation is unchanged by the wrapper
    miss = probe.touch(np.array([0, 0, 29]), np.array([0.0, 0.0, -1.0]), np.array([0, 0, 29]))
    assert miss.outcome == Outcome.MISS and len(miss.patch_voxels) == 0
    with pytest.raises(ConfigError, match="patch radius"):
        PatchingProbe(ideal, grid, 0.0)
