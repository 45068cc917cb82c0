"""Ground-truth voxels: known counts, a brute-force reference, thin walls."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from core.grid import Grid
from core.voxelize import ground_truth_voxels, inside_voxels, surface_voxels


def unit_grid(r=20):
    # voxel (i, j, k) spans [i, i+1) x [j, j+1) x [k, k+1) metres
    return Grid.cube(r, (0.5, 0.5, 0.5), 1.0)


def test_box_aligned_with_voxel_faces_is_exact():
    g = unit_grid()
    box = trimesh.creation.box(bounds=[[3, 4, 5], [10, 9, 15]])
    gt = ground_truth_voxels(box, g)
    expected = np.zeros(g.shape, bool)
    expected[3:10, 4:9, 5:15] = True
    assert gt.sum() == 7 * 5 * 10
    assert np.array_equal(gt, expected)
    assert np.array_equal(inside_voxels(box, g), expected)
    assert not (surface_voxels(box, g) & ~expected).any()


def test_box_off_the_voxel_faces_adds_the_partial_layers():
    g = unit_grid()
    box = trimesh.creation.box(bounds=[[3.6, 4.0, 5.0], [9.4, 9.0, 15.0]])
    gt = ground_truth_voxels(box, g)
    # x touches voxels 3..9 (partially at both ends): 7 x 5 x 10 voxels
    assert gt.sum() == 7 * 5 * 10
    # centres inside: x centres 4.5 ... 8.5 lie in [3.6, 9.4] -> 5 voxels
    assert inside_voxels(box, g).sum() == 5 * 5 * 10


def test_sphere_inside_count_matches_volume():
    g = unit_grid(24)
    s = trimesh.creation.icosphere(4, radius=8.3)
    s.apply_translation([12.1, 11.7, 12.2])
    inside = inside_voxels(s, g)
    assert inside.sum() == pytest.approx(s.volume, rel=0.02)
    gt = ground_truth_voxels(s, g)
    # the union adds the surface shell: bounded by the sphere grown by a voxel diagonal
    assert inside.sum() < gt.sum() < 4 / 3 * np.pi * (8.3 + np.sqrt(3) / 2) ** 3


def test_inside_matches_trimesh_contains_on_a_torus():
    g = Grid.cube(22, (-0.105, -0.1, -0.052), 0.01)
    m = trimesh.creation.torus(0.06, 0.025, major_sections=24, minor_sections=12)
    m.apply_transform(trimesh.transformations.rotation_matrix(0.4, [1, 1, 0]))
    ref = m.contains(g.voxel_centres().reshape(-1, 3)).reshape(g.shape)
    assert np.array_equal(inside_voxels(m, g), ref)
    assert ref.sum() > 100


def test_thin_plate_shows_up():
    g = unit_grid()
    plate = trimesh.creation.box(bounds=[[2.2, 3.3, 7.1], [15.6, 12.4, 7.15]])  # 0.05 voxel thick
    assert inside_voxels(plate, g).sum() == 0
    gt = ground_truth_voxels(plate, g)
    # exactly the one layer k = 7, covering x 2..15, y 3..12
    expected = np.zeros(g.shape, bool)
    expected[2:16, 3:13, 7] = True
    assert np.array_equal(gt, expected)


def test_mesh_partly_outside_the_grid_is_clipped():
    g = unit_grid(10)
    box = trimesh.creation.box(bounds=[[-5, -5, -5], [5, 5, 5]])
    gt = ground_truth_voxels(box, g)
    assert gt.sum() == 5 * 5 * 5


def test_a_mesh_a_million_times_the_grid_is_voxelised_inside_the_grid():
    # a box whose top face (z = 4.5, mid-layer 4) spans 2e6 voxels: sampling each face
    # whole needed a lattice of 1e13 points (it ran out of memory); split to the grid,
    # the known answer: layers 0-3 inside, layer 4 cut by the face, nothing above
    g = unit_grid(10)
    box = trimesh.creation.box(bounds=[[-1e6, -1e6, -1e6], [1e6, 1e6, 4.5]])
    expected = np.zeros(g.shape, bool)
    expected[:, :, :5] = True
    assert np.array_equal(ground_truth_voxels(box, g), expected)
    surface = np.zeros(g.shape, bool)
    surface[:, :, 4] = True
    assert np.array_equal(surface_voxels(box, g), surface)


def test_ycb_bowl_thin_walls(shared_objects):
    from core.objects import load_mesh

    bowl = load_mesh(shared_objects / "024_bowl.obj").mesh
    g = Grid.fit(bowl.bounds, resolution=24, span=20)
    inside = inside_voxels(bowl, g)
    gt = ground_truth_voxels(bowl, g)
    # walls of about 1 mm at a pitch of 8 mm: centres rarely fall inside, the surface keeps them
    assert inside.sum() < 0.2 * gt.sum()
    assert gt.sum() > 300
    # every vertex of the bowl lies in a ground-truth voxel or on a voxel face
    idx = g.points_to_indices(bowl.vertices)
    assert gt[idx[:, 0], idx[:, 1], idx[:, 2]].mean() > 0.99
