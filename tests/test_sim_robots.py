"""Real robot arms carrying the fingertip (robots extra: gymnasium-robotics, dm_control)."""

from __future__ import annotations

import importlib.util

import mujoco
import numpy as np
import pytest
import trimesh

from core.errors import ConfigError
from core.grid import Grid
from core.objects import ObjectMesh
from core.observation import Outcome
from sim.decompose import decompose
from sim.drivers import make_driver
from sim.probe import PhysicalProbe
from sim.robots import ArmModel, arm_model
from sim.scene import ARM_PREFIX, build_scene
from tests.test_sim_probe import BOX_LINES, _line, swept_sphere_contact

PACKAGES = {"panda": "gymnasium_robotics", "jaco": "dm_control"}


def _need(arm: str) -> None:
    if importlib.util.find_spec(PACKAGES[arm]) is None:
        pytest.skip(f"the robots extra is not installed ({PACKAGES[arm]})")


@pytest.fixture(scope="module")
def box():
    mesh = trimesh.creation.box((0.08, 0.06, 0.10))
    obj = ObjectMesh.from_trimesh(mesh, name="box")
    return obj, Grid.fit(mesh.bounds, 40, 32), decompose(mesh)


@pytest.mark.parametrize("arm", ["panda", "jaco"])
def test_the_arm_is_assembled_with_the_fingertip_at_its_flange(box, arm):
    _need(arm)
    obj, _, dec = box
    model_arm = arm_model(arm)
    assert isinstance(model_arm, ArmModel) and model_arm.version != "unknown"
    scene = build_scene(obj, dec, arm=model_arm)
    m = scene.model
    assert len(scene.arm_qpos) == len(model_arm.joints) == (7 if arm == "panda" else 6)
    assert m.nu == len(model_arm.joints)  # one position servo per arm joint, nothing else
    assert {m.joint(i).name for i in range(m.njnt)} == {
        ARM_PREFIX + j for j in model_arm.joints
    } | {"tip_slide"}
    assert m.sensor("tip_touch").type == mujoco.mjtSensor.mjSENS_TOUCH
    robot = [g for g in range(m.ngeom) if m.body(int(m.geom_bodyid[g])).name.startswith(ARM_PREFIX)]
    colliding = [g for g in robot if m.geom_contype[g] or m.geom_conaffinity[g]]
    assert colliding and all(
        m.geom_contype[g] == 2 and m.geom_conaffinity[g] == 1 for g in colliding
    )
    arm_bodies = [b for b in range(m.nbody) if m.body(b).name.startswith(ARM_PREFIX)]
    assert all(m.body_gravcomp[b] == 1.0 for b in arm_bodies)
    driver = make_driver(scene)  # solves the home pose: fingertip over the object, stylus down
    pe, ae = driver.ik.errors(scene.home_q, scene.home_tip, np.array([0.0, 0.0, -1.0]))
    assert pe < 1e-3 and ae < 0.01
    driver.park()
    for _ in range(500):  # one second under gravity: the servos and gravity compensation hold it
        mujoco.mj_step(m, scene.data)
    assert np.linalg.norm(scene.tip_position() - scene.home_tip) < 2e-3


@pytest.mark.parametrize("arm", ["panda", "jaco"])
def test_contact_points_within_1mm_of_exact(box, arm):
    _need(arm)
    obj, grid, dec = box
    probe = PhysicalProbe(obj, grid, fingertip="arm", arm=arm, decomposition=dec)
    info = probe.arm_info()
    assert info is not None and info["name"] == arm and info["wrist"]["points_m_m_rad"]
    errors = []
    for target, approach in BOX_LINES:
        a = np.asarray(approach, float) / np.linalg.norm(approach)
        obs = probe.touch(np.array(target), a, None)
        if obs.outcome == Outcome.UNREACHABLE:
            continue
        assert obs.outcome == Outcome.CONTACT, (target, obs.outcome, obs.extras.get("reason"))
        start, d = _line(grid, target, a)
        ref, _ = swept_sphere_contact(obj.mesh, start - 0.03 * d, d, probe.tip_radius, 0.2)
        cp = np.asarray(obs.extras["contact_point"])
        errors.append(float(np.linalg.norm(cp - ref)))
        # oblique lines: the touch's tangential force deflects the longer arm's fingertip
        # sideways a little more than the built-in arm's (within half a voxel either way)
        tol = 1e-3 if abs(a).max() == 1.0 else 1.5e-3
        assert np.linalg.norm(cp - ref) < tol, (target, cp, ref)
    # low horizontal lines facing the base are beyond these arms here (the built-in one
    # reaches 6 of the 7): the far side, and the near side or a low side for the Panda's wrist
    assert len(errors) >= 4, errors


def test_an_unlimited_joint_is_not_clipped():
    _need("jaco")
    scene_arm = arm_model("jaco")
    assert scene_arm is not None
    mesh = trimesh.creation.box((0.05, 0.05, 0.05))
    scene = build_scene(ObjectMesh.from_trimesh(mesh, name="b"), decompose(mesh), arm=scene_arm)
    driver = make_driver(scene)
    assert np.isinf(driver.ik.lower[0]) and np.isinf(driver.ik.upper[0])  # Jaco's joint_1
    assert np.isfinite(driver.ik.lower[1])  # joint_2 has limits


def test_an_arm_mjcf_of_ones_own(tmp_path):
    _need("jaco")
    path = arm_model("jaco").source.split(":", 1)[1]  # type: ignore[union-attr]
    root = importlib.util.find_spec("dm_control").submodule_search_locations[0]  # type: ignore[union-attr,index]
    own = arm_model("builtin", mjcf=f"{root}/{path}")
    assert own is not None and own.name == "mjcf:jaco_arm" and len(own.joints) == 6
    assert own.flange == "b_6" and own.version.startswith("sha256:")
    with pytest.raises(ConfigError, match="no such file"):
        arm_model("builtin", mjcf=tmp_path / "none.xml")
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body><geom size='0.1'/></body></worldbody></mujoco>")
    with pytest.raises(ConfigError, match="0 hinge joints, expected an arm"):
        arm_model("builtin", mjcf=bad)


def test_an_arm_mjcf_with_a_pose_that_is_not_finite_is_one_line(tmp_path):
    # six hinged links, one of them placed at nan: it loaded, and the reach check then
    # failed inside numpy (a zero-size minimum); without the nan it loads as an arm
    links = "".join(
        f'<body name="l{i}" pos="0 0 0.1"><joint name="j{i}" axis="0 {i % 2} {1 - i % 2}"/>'
        '<geom type="capsule" size="0.02" fromto="0 0 0 0 0 0.1"/>'
        for i in range(6)
    )
    text = f"<mujoco><worldbody>{links}{'</body>' * 6}</worldbody></mujoco>"
    arm = tmp_path / "arm.xml"
    arm.write_text(text)
    assert len(arm_model("builtin", mjcf=arm).joints) == 6  # type: ignore[union-attr]
    arm.write_text(text.replace('pos="0 0 0.1"', 'pos="nan 0 0.1"', 1))
    with pytest.raises(ConfigError, match=r"arm.xml: its bodies' poses are not finite"):
        arm_model("builtin", mjcf=arm)


def test_unknown_arm_and_missing_extra_are_one_line(monkeypatch):
    with pytest.raises(ConfigError, match="unknown arm 'ur5'"):
        arm_model("ur5")
    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda n, *a: None if n in PACKAGES.values() else real(n, *a)
    )
    for arm, dist in (("panda", "gymnasium-robotics"), ("jaco", "dm-control")):
        with pytest.raises(
            ConfigError,
            match=rf"--arm {arm} needs the {dist} package: pip install 'tactile-glances\[robots\]'",
        ):
            arm_model(arm)
    assert arm_model("builtin") is None


def test_the_wrist_pre_check_comes_from_the_model(box):
    _need("panda")
    obj, grid, dec = box
    probe = PhysicalProbe(obj, grid, fingertip="arm", arm="panda", decomposition=dec)
    behind = [b for b, _, _ in probe.wrist.points]
    assert min(behind) > 0.0 and max(behind) > 0.1  # the flange and wrist links behind the tip
    # a horizontal line onto the box's lowest voxel row puts the wrist into the table
    low = probe.feasible(np.array([[3, 18, 0]]), np.array([[1.0, 0.0, 0.0]]))
    high = probe.feasible(np.array([[20, 20, 36]]), np.array([[0.0, 0.0, -1.0]]))
    assert not low[0] and high[0]


def test_wrist_margin_takes_the_best_roll():
    from sim.reach import Wrist, roll_frame

    one = Wrist(((0.1, 0.05, 0.0),), 0.005)  # a point 0.1 m behind, 5 cm off the axis
    h, roll = one.margin(np.array([0.03]), np.array([0.0]))  # a horizontal line, tip 3 cm up
    assert h[0] == pytest.approx(0.08) and roll[0] == pytest.approx(0.0)  # rolled to the top
    two = Wrist(((0.1, 0.05, 0.0), (0.1, 0.05, np.pi)), 0.005)  # opposite sides
    h, roll = two.margin(np.array([0.03]), np.array([0.0]))
    assert h[0] == pytest.approx(0.03, abs=1e-9)  # both sideways: level with the tip
    assert np.cos(roll[0]) == pytest.approx(0.0, abs=1e-9)
    h, _ = one.margin(np.array([0.03]), np.array([-1.0]))  # straight down: 0.1 m above the tip
    assert h[0] == pytest.approx(0.13)
    r = roll_frame(np.array([1.0, 0.0, 0.0]), 0.0)
    assert r is not None
    np.testing.assert_allclose(r, [[0, 0, 1], [0, -1, 0], [1, 0, 0]], atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0)
    assert roll_frame(np.array([0.0, 0.0, -1.0]), 0.3) is None
