"""Depth view: camera geometry, exact depths, and the view masks."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from core.errors import ConfigError
from core.grid import Grid
from core.view import Camera, default_camera, render_depth_view
from core.voxelize import ground_truth_voxels


def test_rays_and_project_agree():
    cam = Camera((0.3, -0.5, 0.4), (0.0, 0.0, 0.05), (0, 0, 1), 40.0, 16, 12)
    o, d = cam.rays()
    assert o.shape == d.shape == (16 * 12, 3)
    assert np.allclose(np.linalg.norm(d, axis=1), 1.0)
    pix, z = cam.project(o + 0.7 * d)
    rows, cols = np.meshgrid(np.arange(12) + 0.5, np.arange(16) + 0.5, indexing="ij")
    assert np.allclose(pix[:, 0], rows.reshape(-1))
    assert np.allclose(pix[:, 1], cols.reshape(-1))
    f, _, _ = cam.basis
    assert np.allclose(z, 0.7 * (d @ f))


def test_default_camera_front_and_above():
    bounds = np.array([[-0.05, -0.02, 0.0], [0.05, 0.02, 0.2]])
    cam = default_camera(bounds)
    centre = bounds.mean(axis=0)
    v = np.asarray(cam.position) - centre
    assert np.linalg.norm(v) == pytest.approx(2.5 * 0.2)
    assert np.degrees(np.arcsin(v[2] / np.linalg.norm(v))) == pytest.approx(30.0)
    assert v[1] < 0 and abs(v[0]) < 1e-12  # from the front (-y)
    assert np.allclose(cam.target, centre)
    # all 8 corners of the bounds are in the image
    corners = np.array(
        [[x, y, z] for x in bounds[:, 0] for y in bounds[:, 1] for z in bounds[:, 2]]
    )
    pix, depth = cam.project(corners)
    assert (depth > 0).all()
    assert (pix >= 0).all() and (pix[:, 0] < cam.height).all() and (pix[:, 1] < cam.width).all()


def test_bad_cameras():
    with pytest.raises(ConfigError, match="fov"):
        Camera((0, -1, 0), (0, 0, 0), fov_deg=0)
    with pytest.raises(ConfigError, match="parallel"):
        Camera((0, 0, 1), (0, 0, 0), up=(0, 0, 1))
    with pytest.raises(ConfigError, match="coincide"):
        Camera((0, 0, 0), (0, 0, 0))
    with pytest.raises(ConfigError, match="position"):
        Camera((0, np.nan, 0), (0, 0, 0))


def test_depth_of_a_box_face_is_exact():
    box = trimesh.creation.box(bounds=[[-0.04, -0.03, 0.0], [0.04, 0.03, 0.05]])
    g = Grid.fit(box.bounds, resolution=20, span=16)
    cam = Camera((0.0, -0.5, 0.025), (0.0, 0.0, 0.025), (0, 0, 1), 20.0, 32, 32)
    view = render_depth_view(box, g, cam)
    hit = np.isfinite(view.depth)
    assert hit.sum() > 100
    # the camera looks along +y at the face y = -0.03: z-depth 0.47 everywhere on it
    assert np.allclose(view.depth[hit], 0.47, atol=1e-9)
    assert np.allclose(view.points[:, 1], -0.03, atol=1e-9)
    assert len(view.points) == hit.sum() == len(view.pixels)
    assert np.all(np.isfinite(view.depth[view.pixels[:, 0], view.pixels[:, 1]]))


def test_view_masks_agree_with_the_ground_truth():
    # a box aligned with the voxel faces: no voxel is both free and occupied in truth
    g = Grid.cube(20, (0.005, 0.005, 0.005), 0.01)
    box = trimesh.creation.box(bounds=[[0.05, 0.06, 0.03], [0.15, 0.13, 0.12]])
    gt = ground_truth_voxels(box, g)
    view = render_depth_view(box, g)
    assert view.view_occupied.any() and view.view_free.any()
    assert not (view.view_occupied & view.view_free).any()
    assert not (view.view_occupied & ~gt).any()
    assert not (view.view_free & gt).any()
    # the seen side: the front face (y = 0.06 -> j = 6) and the top (z = 0.12 -> k = 11)
    occ = np.argwhere(view.view_occupied)
    assert set(np.unique(np.where(occ[:, 1] == 6, 6, np.where(occ[:, 2] == 11, 11, -1)))) <= {6, 11}
    # the back of the box is not seen, and most of the grid in front of it is free
    assert not view.view_occupied[:, 12, :11].any()
    assert view.view_occupied[5:15, 6:13, 11].mean() > 0.9  # the top is seen
    # (conservative free space: the voxels right in front of the face stay unknown at the rim)
    assert view.view_free[5:15, 2:5, 3:12].mean() > 0.85
    # unknown = shadow: the inside of the box is unknown
    assert view.view_unknown[6:14, 8:12, 4:10].all()


def test_thin_and_scanned_objects(shared_objects):
    from core.objects import load_mesh

    mug = load_mesh(shared_objects / "025_mug.obj").mesh
    g = Grid.fit(mug.bounds, resolution=24, span=20)
    gt = ground_truth_voxels(mug, g)
    view = render_depth_view(mug, g)
    assert (view.view_occupied & ~gt).sum() <= 0.01 * view.view_occupied.sum()
    assert not (view.view_free & gt).any()


def _free_centres_inside(mesh, resolution=40):
    g = Grid.fit(mesh.bounds, resolution=resolution, span=32)
    view = render_depth_view(mesh, g)
    free = np.argwhere(view.view_free)
    return int(mesh.contains(g.indices_to_points(free)).sum()), len(free)


def test_no_free_voxel_has_its_centre_inside_a_bundled_object():
    from core.objects import list_objects, load_object

    for name in list_objects():
        inside, free = _free_centres_inside(load_object(name).mesh)
        assert inside == 0 and free > 0, name


def test_no_free_voxel_has_its_centre_inside_a_scan(shared_objects):
    from core.objects import load_mesh

    for path in sorted(shared_objects.glob("*.obj")):
        inside, free = _free_centres_inside(load_mesh(path).mesh)
        assert inside == 0 and free > 0, path.name
