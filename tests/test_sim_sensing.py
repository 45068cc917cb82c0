"""sim.sensing: imperfect sensing on purpose (detection source, noise, CUSUM, latency, FK
error), and the contact normals the physical probe reports."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from core.errors import ConfigError
from core.grid import Grid
from core.mesh_ray import MeshRay
from core.objects import ObjectMesh
from core.observation import Outcome
from sim.decompose import decompose
from sim.probe import PhysicalProbe
from sim.sensing import SensingModel

TOP = (np.array([20, 20, 36]), np.array([0.0, 0.0, -1.0]))
SIDE = (np.array([3, 18, 24]), np.array([1.0, 0.0, 0.0]))


@pytest.fixture(scope="module")
def box():
    mesh = trimesh.creation.box((0.08, 0.06, 0.10))
    obj = ObjectMesh.from_trimesh(mesh, name="box")
    return obj, Grid.fit(mesh.bounds, 40, 32), decompose(mesh)


def _probe(box, fingertip="floating", **sensing):
    obj, grid, dec = box
    return PhysicalProbe(
        obj, grid, fingertip=fingertip, decomposition=dec, sensing=SensingModel(**sensing)
    )


def _touch(probe, line):
    probe.begin_touch(1, 1)
    return probe.touch(line[0], line[1], None)


def test_defaults_are_exact_and_recorded(box):
    assert SensingModel().exact and SensingModel(seed=4).exact
    assert not SensingModel(latency_steps=1).exact
    p = _probe(box)
    assert p.info["sensing"]["source"] == "contact" and p.info["sensing"]["force_noise"] == 0.0


def test_wrench_sensing_finds_the_contact_from_the_force_alone(box):
    exact = _touch(_probe(box), TOP)
    wrench = _touch(_probe(box, source="wrench"), TOP)
    assert exact.outcome == wrench.outcome == Outcome.CONTACT
    # the point is the sphere's front facing the force: within 0.5 mm of MuJoCo's contact
    d = np.linalg.norm(np.subtract(wrench.extras["contact_point"], exact.extras["contact_point"]))
    assert d < 5e-4
    np.testing.assert_allclose(wrench.extras["contact_normal"], [0, 0, 1], atol=0.02)


def test_joint_torques_estimate_the_tip_force(box):
    probe = _probe(box, fingertip="arm", source="joint-torque")
    obs = _touch(probe, SIDE)
    assert obs.outcome == Outcome.CONTACT, obs.extras.get("reason")
    # the estimated force pushes the fingertip back along -approach (the side face's
    # normal), tilted by friction and the servos (measured: 8 deg)
    angle = np.degrees(np.arccos(-obs.extras["contact_normal"][0]))
    assert angle < 15.0
    exact = _touch(_probe(box, fingertip="arm"), SIDE)
    d = np.linalg.norm(np.subtract(obs.extras["contact_point"], exact.extras["contact_point"]))
    assert d < 1.5e-3
    with pytest.raises(ConfigError, match="needs --fingertip arm"):
        _probe(box, source="joint-torque")
    with pytest.raises(ConfigError, match="needs --fingertip arm"):
        _probe(box, encoder_noise_deg=0.1)


def test_latency_pushes_further_and_harder(box):
    prompt = _touch(_probe(box), TOP)
    late = _touch(_probe(box, latency_steps=40), TOP)
    assert late.outcome == Outcome.CONTACT
    assert late.extras["max_tip_force_N"] > 2 * prompt.extras["max_tip_force_N"]
    assert late.extras["sim_time_s"] > prompt.extras["sim_time_s"]


def test_cusum_waits_for_evidence_and_noise_can_fake_a_contact(box):
    # noise of 0.3 N against a 0.5 N threshold: a bare threshold fires in free space,
    # a CUSUM with a 0.5 N drift waits for the real contact
    threshold = _touch(_probe(box, force_noise=0.3), TOP)
    cusum = _touch(_probe(box, force_noise=0.3, detector="cusum", cusum_drift=0.5), TOP)
    assert threshold.extras.get("false_alarm") is True and cusum.outcome == Outcome.CONTACT
    if threshold.outcome != Outcome.CONTACT:  # it fired before the line entered the grid
        assert (
            threshold.outcome == Outcome.OBSTRUCTED and "false alarm" in threshold.extras["reason"]
        )
    assert "false_alarm" not in cusum.extras and cusum.extras["max_tip_force_N"] > 0.5
    # noise far above the threshold fires in free space: a false contact the robot cannot tell
    fake = _touch(_probe(box, force_noise=2.0), TOP)
    assert fake.extras.get("false_alarm") is True
    assert fake.extras["max_tip_force_N"] == 0.0
    # a moving average over 25 steps (noise / 5) keeps the threshold detector honest
    filtered = _touch(_probe(box, force_noise=0.3, filter_steps=25), TOP)
    assert filtered.outcome == Outcome.CONTACT and "false_alarm" not in filtered.extras
    # the same seed gives the same touch
    again = _touch(_probe(box, force_noise=2.0), TOP)
    assert again.extras["contact_point"] == fake.extras["contact_point"]


def test_fk_offset_moves_the_evidence_by_the_offset(box):
    exact = _touch(_probe(box), TOP)
    model = SensingModel(fk_offset_mm=3.0, seed=7)
    off = _touch(_probe(box, fk_offset_mm=3.0, seed=7), TOP)
    shift = np.subtract(off.extras["contact_point"], exact.extras["contact_point"])
    np.testing.assert_allclose(shift, model.offset(), atol=1e-9)  # the box sits unrotated
    assert np.linalg.norm(shift) == pytest.approx(3e-3)
    assert not np.array_equal(off.path_voxels, exact.path_voxels)


@pytest.mark.parametrize("fingertip", ["floating", "arm"])
def test_contact_normals_match_the_mesh(box, fingertip):
    obj, grid, _ = box
    probe = _probe(box, fingertip=fingertip)
    ray = MeshRay(obj.mesh, grid)
    angles = []
    lines = [TOP, SIDE, (np.array([20, 3, 25]), np.array([0.0, 1.0, 0.0]))]
    lines += [(np.array([24, 20, 36]), np.array([0.3, 0.2, -1.0]) / np.linalg.norm([0.3, 0.2, 1]))]
    for line in lines:
        obs = _touch(probe, line)
        if obs.outcome != Outcome.CONTACT:
            continue
        ref = ray.face_normals_at(np.asarray(obs.extras["contact_point"])[None])[0]
        cos = float(np.clip(ref @ np.asarray(obs.extras["contact_normal"]), -1, 1))
        angles.append(np.degrees(np.arccos(cos)))
    assert len(angles) >= 3
    assert np.median(angles) <= 15.0 and max(angles) < 5.0


def test_a_detector_too_late_gives_no_false_free_space(box):
    # with a latency of 4 s the fingertip is driven through the box before anything is
    # detected: the touch must not report the swept voxels inside the box as free
    from core.voxelize import ground_truth_voxels

    obj, grid, _ = box
    inside = ground_truth_voxels(obj.mesh, grid)
    for line in (TOP, SIDE):
        obs = _touch(_probe(box, latency_steps=2000), line)
        assert obs.outcome in (Outcome.UNSTABLE, Outcome.CONTACT), obs.extras.get("reason")
        path = obs.path_voxels
        assert not inside[tuple(path.T)].any(), f"{int(inside[tuple(path.T)].sum())} inside"
        if obs.outcome == Outcome.UNSTABLE:
            assert obs.contact_voxel is None and "met the object" in obs.extras["reason"]
    # exact sensing is unchanged: a contact, no voxel of its path inside
    exact = _touch(_probe(box), TOP)
    assert exact.outcome == Outcome.CONTACT and not inside[tuple(exact.path_voxels.T)].any()


def test_path_filter_brings_back_free_space_under_encoder_noise(box):
    # 0.5 deg of noise on each joint reading makes the arm's sampled fingertip jump by more
    # than its radius every step: the conservative voxelisation keeps no free voxel. The
    # trailing mean of 100 samples keeps some, and none of them lies inside the box
    from core.voxelize import ground_truth_voxels

    obj, grid, _ = box
    inside = ground_truth_voxels(obj.mesh, grid)
    assert SensingModel(path_filter_steps=100).exact  # how readings are used, not an error
    with pytest.raises(ConfigError, match="path-filter-steps"):
        SensingModel(path_filter_steps=0)
    noisy = _touch(_probe(box, fingertip="arm", encoder_noise_deg=0.5, seed=1), TOP)
    assert noisy.outcome == Outcome.CONTACT and len(noisy.path_voxels) == 0
    model = {"fingertip": "arm", "encoder_noise_deg": 0.5, "seed": 1, "path_filter_steps": 100}
    filtered = _touch(_probe(box, **model), TOP)
    assert filtered.outcome == Outcome.CONTACT and len(filtered.path_voxels) >= 1
    assert not inside[tuple(filtered.path_voxels.T)].any()
    # with exact readings the filter only shrinks what is kept, never adds to it
    exact = {tuple(v) for v in _touch(_probe(box, fingertip="arm"), TOP).path_voxels}
    smooth = _touch(_probe(box, fingertip="arm", path_filter_steps=100), TOP).path_voxels
    assert 0 < len(smooth) and {tuple(v) for v in smooth} <= exact
