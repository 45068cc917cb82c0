"""sim.probe.PhysicalProbe: contact points, voxels, outcomes (fixed/free objects, arm/floating)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from core.geometry import approach_line
from core.grid import Grid
from core.objects import ObjectMesh
from core.observation import Outcome, Probe
from sim.decompose import decompose
from sim.probe import PhysicalProbe


def swept_sphere_contact(mesh, start, direction, radius, length):
    """Exact first contact of a sphere of ``radius`` whose centre moves from ``start``
    along ``direction``: scan then bisect dist(centre, mesh) = radius.
    Returns (contact point on the mesh, ray-mesh intersection of the centre line)."""
    ts = np.arange(0.0, length, 2e-4)
    c = start[None] + ts[:, None] * direction[None]
    dist = np.abs(trimesh.proximity.signed_distance(mesh, c))
    k = int(np.argmax(dist <= radius))
    assert dist[k] <= radius, "reference sphere never touches"
    lo, hi = ts[max(k - 1, 0)], ts[k]
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        dm = abs(trimesh.proximity.signed_distance(mesh, (start + mid * direction)[None])[0])
        lo, hi = (mid, hi) if dm > radius else (lo, mid)
    centre = start + hi * direction
    cp, _, _ = trimesh.proximity.closest_point(mesh, centre[None])
    hits, _, _ = mesh.ray.intersects_location([start], [direction])
    ray_hit = hits[np.argmin(np.linalg.norm(hits - start, axis=1))] if len(hits) else None
    return cp[0], ray_hit


def _line(grid, target, approach):
    entry, a = approach_line(grid.shape, target, approach)
    return grid.from_voxel_coords(entry), a


@pytest.fixture(scope="module")
def box():
    mesh = trimesh.creation.box((0.08, 0.06, 0.10))
    obj = ObjectMesh.from_trimesh(mesh, name="box")
    return obj, Grid.fit(mesh.bounds, 40, 32), decompose(mesh)


@pytest.fixture(scope="module")
def sphere():
    mesh = trimesh.creation.icosphere(subdivisions=3, radius=0.04)
    obj = ObjectMesh.from_trimesh(mesh, name="sphere")
    return obj, Grid.fit(mesh.bounds, 40, 32), decompose(mesh)


BOX_LINES = [
    ((20, 20, 36), (0, 0, -1)),  # top
    ((36, 20, 20), (-1, 0, 0)),  # far side (may be unreachable for the arm)
    ((3, 18, 24), (1, 0, 0)),  # near side, facing the arm
    ((20, 3, 25), (0, 1, 0)),  # side
    ((15, 36, 28), (0, -1, 0)),  # other side
    ((24, 20, 36), (0.3, 0.2, -1.0)),  # oblique onto the top
    ((26, 30, 31), (0.0, -1.0, -1.0)),  # onto the top edge (the sphere touches the edge)
]


@pytest.mark.parametrize("fingertip", ["floating", "arm"])
def test_fixed_box_contact_points_within_1mm_of_exact(box, fingertip):
    obj, grid, dec = box
    probe = PhysicalProbe(obj, grid, fingertip=fingertip, decomposition=dec)
    assert isinstance(probe, Probe) and probe.name == "physical"
    errors = []
    for target, approach in BOX_LINES:
        a = np.asarray(approach, float) / np.linalg.norm(approach)
        obs = probe.touch(np.array(target), a, None)
        if fingertip == "arm" and obs.outcome == Outcome.UNREACHABLE:
            continue
        assert obs.outcome == Outcome.CONTACT, (target, obs.outcome, obs.extras.get("reason"))
        start, d = _line(grid, target, a)
        ref, ray_hit = swept_sphere_contact(obj.mesh, start - 0.03 * d, d, probe.tip_radius, 0.2)
        cp = np.asarray(obs.extras["contact_point"])
        errors.append(np.linalg.norm(cp - ref))
        assert np.linalg.norm(cp - ref) < 1e-3, (target, cp, ref)
        if abs(a).max() == 1.0:  # face-normal lines: the surface point is the ray hit itself
            assert np.linalg.norm(cp - ray_hit) < 1e-3
        assert 0.5 <= obs.extras["force"] < 3.0
        np.testing.assert_array_equal(obs.contact_voxel, grid.points_to_indices(cp))
        assert obs.extras["retract_ok"]
    assert len(errors) >= 5
    print(f"{fingertip} box contact errors mm: {np.round(1000 * np.array(errors), 3).tolist()}")


@pytest.mark.parametrize("fingertip", ["floating", "arm"])
def test_fixed_sphere_contact_points_within_1mm_of_exact(sphere, fingertip):
    obj, grid, dec = sphere
    probe = PhysicalProbe(obj, grid, fingertip=fingertip, decomposition=dec)
    centre = np.array([19, 19, 19])
    errs = []
    for approach in [
        (0, 0, -1),
        (1, 0, 0),
        (0, 1, 0),
        (0, -1, 0),
        (1, 1, -1),
        (0.2, -0.5, -1),
        (1, 0, -0.3),
    ]:
        a = np.asarray(approach, float) / np.linalg.norm(approach)
        obs = probe.touch(centre, a, None)
        assert obs.outcome == Outcome.CONTACT, (approach, obs.outcome, obs.extras.get("reason"))
        start, d = _line(grid, centre, a)
        ref, _ = swept_sphere_contact(obj.mesh, start - 0.03 * d, d, probe.tip_radius, 0.2)
        cp = np.asarray(obs.extras["contact_point"])
        errs.append(np.linalg.norm(cp - ref))
        assert np.linalg.norm(cp - ref) < 1e-3
        # the reported point is on the surface, not at the fingertip's centre
        assert abs(np.linalg.norm(cp - obj.mesh.centroid) - 0.04) < 1e-3
    print(f"{fingertip} sphere contact errors mm: {np.round(1000 * np.array(errs), 3).tolist()}")


def test_path_voxels_are_empty_and_end_before_the_contact(box):
    obj, grid, dec = box
    from core.voxelize import ground_truth_voxels

    gt = ground_truth_voxels(obj.mesh, grid)
    probe = PhysicalProbe(obj, grid, fingertip="floating", decomposition=dec)
    for target, approach in BOX_LINES:
        obs = probe.touch(
            np.array(target), np.asarray(approach, float) / np.linalg.norm(approach), None
        )
        assert obs.outcome == Outcome.CONTACT
        pv = obs.path_voxels
        assert len(pv) > 0
        assert not gt[tuple(pv.T)].any()  # the fingertip passed through empty space only
        assert not np.any(np.all(pv == obs.contact_voxel, axis=1))
        assert gt[tuple(obs.contact_voxel)]  # the contact voxel is on the object
    # a line that misses the object: a miss whose path crosses the whole grid
    obs = probe.touch(np.array([0, 0, 39]), np.array([1.0, 0.0, 0.0]), None)
    assert obs.outcome == Outcome.MISS and obs.contact_voxel is None
    np.testing.assert_array_equal(obs.path_voxels[:, 0], np.arange(40))


def test_arm_reaches_sides_and_top_and_not_from_under_the_table(box):
    obj, grid, dec = box
    probe = PhysicalProbe(obj, grid, fingertip="arm", decomposition=dec)
    for target, approach in [
        ((20, 20, 36), (0, 0, -1)),
        ((3, 18, 24), (1, 0, 0)),
        ((20, 3, 25), (0, 1, 0)),
        ((15, 36, 28), (0, -1, 0)),
    ]:
        obs = probe.touch(np.array(target), np.array(approach, float), None)
        assert obs.outcome == Outcome.CONTACT, (target, obs.extras)
        assert obs.extras["ik_position_error_mm"] < 2.5
    obs = probe.touch(np.array([20, 20, 3]), np.array([0.0, 0.0, 1.0]), None)
    assert obs.outcome in (Outcome.UNREACHABLE, Outcome.OBSTRUCTED)
    ok = probe.feasible(
        np.array([[20, 20, 3], [20, 20, 36]]), np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]])
    )
    np.testing.assert_array_equal(ok, [False, True])
    assert obs.contact_voxel is None and len(obs.path_voxels) == 0
    assert obs.extras["reason"]
    # the probe still works afterwards
    assert (
        probe.touch(np.array([20, 20, 36]), np.array([0.0, 0.0, -1.0]), None).outcome
        == Outcome.CONTACT
    )
    # the far side, horizontally towards the base, needs the wrist folded back 180 degrees:
    # unreachable from this base; with the base on the other side it is reachable (and the
    # near side is not)
    far = (np.array([36, 20, 20]), np.array([-1.0, 0.0, 0.0]))
    assert probe.touch(*far, None).outcome == Outcome.UNREACHABLE
    other = PhysicalProbe(obj, grid, fingertip="arm", decomposition=dec, base_yaw=np.pi)
    assert other.touch(*far, None).outcome == Outcome.CONTACT
    near = (np.array([3, 18, 24]), np.array([1.0, 0.0, 0.0]))
    assert other.touch(*near, None).outcome == Outcome.UNREACHABLE


@pytest.mark.parametrize("fingertip", ["floating", "arm"])
def test_table_in_the_way(box, fingertip):
    obj, grid, dec = box
    probe = PhysicalProbe(obj, grid, fingertip=fingertip, decomposition=dec)
    # a horizontal line ~1.5 mm above the table: the fingertip cannot be put on it
    z = int(grid.points_to_indices(np.array([0, 0, obj.mesh.bounds[0, 2] + 0.0015]))[2])
    obs = probe.touch(np.array([3, 20, z]), np.array([1.0, 0.0, 0.0]), None)
    assert obs.outcome == Outcome.UNREACHABLE
    assert "table" in obs.extras["reason"]
    # a line descending onto the table just in front of the object: the fingertip
    # gets there, and on the way in touches the table first
    a = np.array([1.0, 0.0, -0.5]) / np.linalg.norm([1.0, 0.0, -0.5])
    obs = probe.touch(np.array([6, 20, 4]), a, None)
    assert obs.outcome == Outcome.OBSTRUCTED
    assert obs.extras["reason"] == "tip touched table"
    # the way down to the table was free: those voxels are observed empty
    assert obs.contact_voxel is None and len(obs.path_voxels) > 0
    from core.voxelize import ground_truth_voxels

    gt = ground_truth_voxels(obj.mesh, grid)
    assert not gt[tuple(obs.path_voxels.T)].any()


@pytest.mark.parametrize("fingertip", ["floating", "arm"])
def test_diverging_simulation_is_unstable_not_a_crash(box, fingertip):
    obj, grid, dec = box
    probe = PhysicalProbe(obj, grid, fingertip=fingertip, decomposition=dec)
    saved = probe.model.opt.timestep
    probe.model.opt.timestep = 5.0  # absurd: the servos / weld blow up
    obs = probe.touch(np.array([20, 20, 36]), np.array([0.0, 0.0, -1.0]), None)
    assert obs.outcome == Outcome.UNSTABLE
    assert obs.contact_voxel is None and len(obs.path_voxels) == 0
    probe.model.opt.timestep = saved
    assert (
        probe.touch(np.array([20, 20, 36]), np.array([0.0, 0.0, -1.0]), None).outcome
        == Outcome.CONTACT
    )


def test_free_object_settles_is_pushed_and_reports_displacement():
    mesh = trimesh.creation.box((0.05, 0.05, 0.05))
    obj = ObjectMesh.from_trimesh(mesh, name="block", density=1000.0, friction=0.8)
    grid = Grid.fit(mesh.bounds, 40, 32)
    probe = PhysicalProbe(obj, grid, fingertip="floating", object_mode="free")
    # settled on the table: bottom at z = 0 (within the contact softness)
    assert abs(probe.grid_pose[2, 3] - obj.rest_pose[2, 3]) < 5e-4
    assert probe.scene.info["object_mass_kg"] == pytest.approx(0.05**3 * 1000.0)
    obs = probe.touch(np.array([3, 20, 20]), np.array([1.0, 0.0, 0.0]), None)
    assert obs.outcome == Outcome.CONTACT  # 125 g at friction 0.8 resists the 0.5 N threshold
    assert obs.extras["object_displacement_mm"] < 1.0
    assert obs.extras["object_rotation_deg"] >= 0.0
    # shove it far with a huge force threshold: the grid (not tracking) no longer matches
    probe.force_threshold = 1e6
    push = probe.touch(np.array([3, 20, 20]), np.array([1.0, 0.0, 0.0]), None)
    assert push.extras["object_displacement_mm"] > 5.0
    assert push.extras["object_drift_mm"] > 5.0
    tracked = PhysicalProbe(obj, grid, fingertip="floating", object_mode="free", track_object=True)
    assert tracked.track_object


def test_snapshot_at_contact(box, tmp_path):
    obj, grid, dec = box
    from core.errors import ProbeError

    try:
        probe = PhysicalProbe(obj, grid, fingertip="arm", decomposition=dec, snapshot_dir=tmp_path)
    except ProbeError as exc:
        pytest.skip(f"no offscreen GL here: {exc}")
    obs = probe.touch(np.array([20, 20, 36]), np.array([0.0, 0.0, -1.0]), None)
    assert obs.outcome == Outcome.CONTACT
    from PIL import Image

    img = np.asarray(Image.open(obs.extras["snapshot"]))
    assert img.shape == (480, 640, 3) and img.std() > 5
    probe.close()


def test_rotated_rest_pose_contacts_are_in_the_object_frame():
    """The grid is in the object frame: a rest pose rotated about z (and shifted)
    must not change the contact points measured in the object frame."""
    mesh = trimesh.creation.box((0.08, 0.05, 0.06))
    pose = trimesh.transformations.rotation_matrix(np.radians(30.0), [0, 0, 1])
    pose[:3, 3] = [0.01, -0.02, -mesh.bounds[0, 2]]
    obj = ObjectMesh.from_trimesh(mesh, name="turned", rest_pose=pose)
    grid = Grid.fit(mesh.bounds, 40, 32)
    probe = PhysicalProbe(obj, grid, fingertip="floating")
    for target, approach in [
        ((20, 20, 36), (0, 0, -1)),
        ((3, 20, 20), (1, 0, 0)),
        ((20, 36, 22), (0, -1, 0)),
    ]:
        a = np.asarray(approach, float)
        obs = probe.touch(np.array(target), a, None)
        assert obs.outcome == Outcome.CONTACT, obs.extras
        start, d = _line(grid, target, a)
        ref, _ = swept_sphere_contact(obj.mesh, start - 0.03 * d, d, probe.tip_radius, 0.2)
        assert np.linalg.norm(np.asarray(obs.extras["contact_point"]) - ref) < 1e-3
        world = pose[:3, :3] @ ref + pose[:3, 3]
        assert np.linalg.norm(np.asarray(obs.extras["contact_point_world"]) - world) < 1e-3


def test_pushed_object_is_put_back_or_tracked():
    mesh = trimesh.creation.box((0.05, 0.05, 0.05))
    obj = ObjectMesh.from_trimesh(mesh, name="block", density=1000.0, friction=0.8)
    grid = Grid.fit(mesh.bounds, 40, 32)
    probe = PhysicalProbe(obj, grid, fingertip="floating", object_mode="free")
    side = (np.array([3, 20, 20]), np.array([1.0, 0.0, 0.0]))
    before = probe.touch(*side, None)
    assert before.outcome == Outcome.CONTACT
    probe.force_threshold = 8.0  # press hard: the block slides along +x
    push = probe.touch(np.array([3, 24, 20]), np.array([1.0, 0.0, 0.0]), None)
    assert push.outcome == Outcome.MOVED and push.extras["object_displacement_mm"] > 2.0
    # not tracking: the object is put back, so the next touch observes where the grid is
    assert "moved" in push.extras["reset"] and probe.resets == 1
    probe.force_threshold = 0.5
    again = probe.touch(*side, None)
    assert again.outcome == Outcome.CONTACT and again.extras["object_drift_mm"] < 0.5
    np.testing.assert_array_equal(again.contact_voxel, before.contact_voxel)
    # tracking: a pushed object stays where it went, and the grid follows it
    probe.track_object = True
    probe.force_threshold = 8.0
    push = probe.touch(np.array([3, 24, 20]), np.array([1.0, 0.0, 0.0]), None)
    assert "reset" not in push.extras and probe.resets == 1
    probe.force_threshold = 0.5
    tracked = probe.touch(*side, None)
    assert tracked.outcome == Outcome.CONTACT
    assert tracked.extras["object_drift_mm"] > 2 * 1000 * grid.pitch
    assert np.abs(tracked.contact_voxel - before.contact_voxel).max() <= 1


def test_bad_configuration_and_input_raise(box):
    from core.errors import TactileGlancesError

    obj, grid, dec = box
    with pytest.raises(TactileGlancesError, match="fingertip"):
        PhysicalProbe(obj, grid, fingertip="hand", decomposition=dec)
    with pytest.raises(TactileGlancesError, match="object_mode"):
        PhysicalProbe(obj, grid, object_mode="glued", decomposition=dec)
    with pytest.raises(TactileGlancesError, match="tip_radius"):
        PhysicalProbe(obj, grid, tip_radius=0.5, decomposition=dec)
    with pytest.raises(TactileGlancesError, match="force_threshold"):
        PhysicalProbe(obj, grid, force_threshold=0.0, decomposition=dec)
    probe = PhysicalProbe(obj, grid, fingertip="floating", decomposition=dec)
    with pytest.raises(TactileGlancesError):
        probe.touch(np.array([20, 20, 20]), np.zeros(3), None)


def test_object_friction_really_applies():
    # the object's own friction (0.3) governs its contacts, not the max with the table's 0.8
    import mujoco

    mesh = trimesh.creation.box((0.05, 0.05, 0.05))
    obj = ObjectMesh.from_trimesh(mesh, name="slippery", density=500.0, friction=0.3)
    probe = PhysicalProbe(obj, Grid.fit(mesh.bounds, 20, 16), fingertip="floating",
                          object_mode="free")  # fmt: skip
    d, m, s = probe.data, probe.model, probe.scene
    mujoco.mj_forward(m, d)
    frictions = [
        d.contact[i].friction[0]
        for i in range(d.ncon)
        if s.object_geom[d.contact[i].geom1] or s.object_geom[d.contact[i].geom2]
    ]
    assert frictions and np.allclose(frictions, 0.3)
    assert probe.settled and 0.0 < probe.settle_s < 3.0  # it came to rest, and we know when


def test_a_tipped_free_object_gives_moved_and_no_false_free_space():
    # a tall light box pushed near its top at 4 N tips over: the touch is `moved`, the
    # evidence after the motion began is dropped, the scene is reset to the settled pose
    from core.voxelize import ground_truth_voxels

    mesh = trimesh.creation.box((0.03, 0.03, 0.16))
    obj = ObjectMesh.from_trimesh(mesh, name="tall", density=300.0, friction=0.8)
    grid = Grid.fit(mesh.bounds, 32, 26)
    gt = ground_truth_voxels(mesh, grid)
    probe = PhysicalProbe(obj, grid, fingertip="floating", object_mode="free", force_threshold=4.0)
    target = np.array([int(np.argwhere(gt[:, 16, 28]).min()), 16, 28])  # left face, near the top
    obs = probe.touch(target, np.array([1.0, 0.0, 0.0]), None)
    assert obs.outcome == Outcome.MOVED
    assert obs.contact_voxel is None
    assert obs.extras["object_displacement_mm"] > 2.0 or obs.extras["object_rotation_deg"] > 2.0
    inside = gt[tuple(obs.path_voxels.T)] if len(obs.path_voxels) else np.zeros(0, bool)
    assert inside.mean() <= 0.01 if inside.size else True
    if "reset" in obs.extras:
        assert probe.resets == 1
        np.testing.assert_allclose(probe.scene.object_pose(), probe.grid_pose, atol=1e-6)
    # a fixed object never moves: the same touch is a contact and no path voxel is inside
    fixed = PhysicalProbe(obj, grid, fingertip="floating", object_mode="fixed", force_threshold=4.0)
    obs = fixed.touch(target, np.array([1.0, 0.0, 0.0]), None)
    assert obs.outcome == Outcome.CONTACT
    assert not gt[tuple(obs.path_voxels.T)].any()


def test_video_has_a_frame_per_touch_and_snapshots_are_named_by_touch(tmp_path):
    from PIL import Image

    from core.cli import main

    out = tmp_path / "film"
    args = ["run", "--object", "box", "--probe", "physical", "--fingertip", "floating",
            "--resolution", "16", "--n", "6", "--touches", "2", "--video", "--snapshots",
            "--no-plots", "--quiet", "--out", str(out)]  # fmt: skip
    assert main(args) == 0
    film = Image.open(out / "touches.gif")
    assert film.n_frames >= 2 and film.size == (640, 480)
    pictures = sorted(p.name for p in (out / "snapshots").glob("*.png"))
    assert pictures and all(p.startswith("touch_000") and "_a" in p for p in pictures)


def test_arm_pre_check_rules_out_lines_that_put_the_wrist_in_the_table():
    # a flat 2 cm slab: from the side, low over the table, the wrist would hit the table;
    # from above it is fine; the floating fingertip has no wrist
    mesh = trimesh.creation.box((0.12, 0.08, 0.02))
    obj = ObjectMesh.from_trimesh(mesh, name="slab")
    grid = Grid.fit(mesh.bounds, 24, 20)
    dec = decompose(mesh)
    side, down = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, -1.0])
    target = np.array([12, 12, 12])
    arm = PhysicalProbe(obj, grid, fingertip="arm", decomposition=dec)
    assert arm.feasible(np.stack([target, target]), np.stack([side, down])).tolist() == [
        False,
        True,
    ]
    touch = arm.touch(target, side, None)  # and indeed it fails when tried
    assert touch.outcome in (Outcome.UNREACHABLE, Outcome.OBSTRUCTED)
    floating = PhysicalProbe(obj, grid, fingertip="floating", decomposition=dec)
    assert floating.feasible(target[None], side[None]).tolist() == [True]
