"""Assemble a MuJoCo scene: table, object (convex parts + visual mesh), arm or floating fingertip.

The MJCF in ``scenes/`` (``arm.xml``, ``floating.xml``, both including
``table.xml``) is loaded with :class:`mujoco.MjSpec` and the object is added
programmatically:

* one collision mesh geom per convex part of the decomposition (MuJoCo
  collides a mesh geom as its convex hull, which is why the parts must be
  convex), class ``env`` with the object's friction;
* the full ground-truth mesh as a visual-only geom (``contype = conaffinity = 0``,
  group 2), so renders show the real shape;
* the object body at ``obj.rest_pose`` on the table (table top z = 0, object
  centred over x = y = 0). ``fixed``: a static body. ``free``: a free joint,
  mass = mesh volume x density, inertia of the full mesh (not of the
  overlapping parts), and it settles under gravity before the first touch.

The arm's base sits ``base_distance`` metres from the object's centre along
-x (default 0.5 m), facing it; the arm parks at a home pose above the object.

Simulation settings (``scenes/table.xml``), chosen for stable contact of a
millimetre-sized sphere against convex meshes:

* timestep 2 ms, ``implicitfast`` integrator (the servos' damping is
  integrated implicitly), Newton solver;
* the object's parts have geom ``priority`` 1, so MuJoCo uses the object's own
  friction in its contacts with the fingertip and the table (with equal
  priorities it would take the larger of the two, the fingertip's 0.8);
* elliptic friction cones with impratio 10 (no creeping while pressing),
  condim 3, friction 0.8;
* contact ``solref = 0.004 1`` (time constant 2 x timestep, the stiffest the
  step resolves) and ``solimp = 0.95 0.99 0.0005``: a 5 mm fingertip sinks
  well under 0.1 mm at the 0.5 N detection threshold; margin 0, so contacts
  exist only when geoms touch;
* arm links gravity-compensated (``gravcomp = 1``), position servos kp 2000 /
  400 N m/rad critically damped, joint armature and damping for stability.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib.resources import files
from typing import Any

import mujoco
import numpy as np
import trimesh
from numpy.typing import NDArray

from core.choices import Fingertip, ObjectMode
from core.errors import ConfigError
from core.objects import ObjectMesh
from sim.decompose import Decomposition
from sim.robots import ArmModel

#: geom priority of the object's collision parts (higher than the fingertip's and the table's 0)
OBJECT_PRIORITY = 1
ARM_JOINTS = ("j1", "j2", "j3", "j4", "j5", "j6")
#: Fingertip centre of the unmodified arm, along the last link's z axis (m).
TIP_OFFSET = 0.17
#: Where the stylus starts on the last link (m, along z).
STYLUS_START = 0.075
#: Name prefix of an attached robot's bodies, joints and geoms.
ARM_PREFIX = "arm/"


def scene_file(name: str) -> str:
    """Path of an MJCF file shipped in the ``scenes`` package."""
    return str(files("scenes") / name)


@dataclass
class Scene:
    """A compiled scene and the ids the probe needs.

    Attributes:
        model, data: The simulation.
        fingertip: "arm" or "floating".
        object_mode: "fixed" or "free".
        tip_radius: Fingertip sphere radius, metres.
        ik_model: Arm-only kinematic model for IK (``None`` for the floating fingertip).
        tip_geom, tip_site, object_body, table_geom: ids.
        robot_geom: Bool mask (ngeom,) of geoms belonging to the arm / fingertip.
        object_geom: Bool mask (ngeom,) of the object's collision geoms.
        arm_qpos, arm_dof: qpos / dof addresses of the arm joints (empty if floating).
        object_qpos, object_dof: addresses of the object's free joint (-1 if fixed).
        mocap: Mocap index of the floating fingertip's target (-1 for the arm).
        tip_free_qpos, tip_free_dof: addresses of the floating fingertip's free joint (arm:
            of the fingertip's spring slide joint).
        touch_adr: sensordata address of the fingertip touch sensor.
        home_q: The arm's parking joint angles (rad); home_tip: fingertip park position (world).
        rest_pose: 4x4 object->world pose at assembly.
        decomposition: The parts used for the collision geoms.
        arm: The attached robot arm (``None``: the built-in arm, or the floating fingertip).
        home_guess: Seed (rad) of the arm's home-pose IK.
        base_position: The arm base's position in the world, metres.
    """

    model: mujoco.MjModel
    data: mujoco.MjData
    fingertip: Fingertip
    object_mode: ObjectMode
    tip_radius: float
    ik_model: mujoco.MjModel | None
    tip_geom: int
    tip_site: int
    object_body: int
    table_geom: int
    robot_geom: NDArray[np.bool_]
    object_geom: NDArray[np.bool_]
    arm_qpos: NDArray[np.int64]
    arm_dof: NDArray[np.int64]
    object_qpos: int
    object_dof: int
    mocap: int
    tip_free_qpos: int
    tip_free_dof: int
    touch_adr: int
    home_q: NDArray[np.float64]
    home_tip: NDArray[np.float64]
    rest_pose: NDArray[np.float64]
    decomposition: Decomposition
    info: dict[str, Any] = field(default_factory=dict)
    arm: ArmModel | None = None
    home_guess: NDArray[np.float64] = field(default_factory=lambda: default_home_guess())
    base_position: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))

    def object_pose(self) -> NDArray[np.float64]:
        """Current 4x4 object->world pose."""
        t = np.eye(4)
        t[:3, :3] = self.data.xmat[self.object_body].reshape(3, 3)
        t[:3, 3] = self.data.xpos[self.object_body]
        return t

    def tip_position(self) -> NDArray[np.float64]:
        """Current fingertip centre in the world, metres."""
        return self.data.site_xpos[self.tip_site].copy()


def _apply_tip(spec: mujoco.MjSpec, fingertip: Fingertip, tip_radius: float) -> None:
    spec.geom("tip").size[0] = tip_radius
    spec.site("tip_site").size[0] = 1.1 * tip_radius
    if fingertip == Fingertip.ARM:
        stylus = spec.geom("stylus")
        stylus.size[0] = min(0.003, 0.6 * tip_radius)
        stylus.fromto = [0.0, 0.0, STYLUS_START, 0.0, 0.0, TIP_OFFSET - tip_radius]


def _arm_spec(
    tip_radius: float, base_pos: NDArray[np.float64], base_yaw: float, kinematic: bool = False
) -> mujoco.MjSpec:
    spec = mujoco.MjSpec.from_file(scene_file("arm.xml"))
    if kinematic:  # the IK model: no passive fingertip spring
        spec.delete(spec.joint("tip_slide"))
    spec.compiler.degree = False
    _apply_tip(spec, Fingertip.ARM, tip_radius)
    base = spec.body("arm_base")
    base.pos = np.asarray(base_pos, dtype=float)
    base.quat = [np.cos(base_yaw / 2), 0.0, 0.0, np.sin(base_yaw / 2)]
    return spec


def _robot_spec(
    arm: ArmModel,
    tip_radius: float,
    base_pos: NDArray[np.float64],
    base_yaw: float,
    kinematic: bool = False,
) -> mujoco.MjSpec:
    """The table scene with ``arm`` attached at the base and the fingertip at its flange.

    The robot's own actuators, sensors, tendons and equalities are dropped and its
    ``remove`` bodies deleted; its collision geoms get the robot bits (contype 2,
    conaffinity 1: they meet the table and the object, not each other), every link
    is gravity-compensated, and each arm joint gets the built-in arm's joint dynamics
    (armature 0.1 / 0.02, damping 5 / 1, no friction loss) and position servo (kp 2000
    N m/rad on the shoulder and elbow joints, 400 on the last three, critically damped).
    Names are prefixed ``arm/`` except the fingertip's (``tip``, ``tip_site``,
    ``tip_slide``, ``tip_touch``), which the probe finds by name.
    """
    spec = mujoco.MjSpec.from_file(scene_file("table.xml"))
    spec.compiler.degree = False
    robot = arm.load()
    robot.compiler.degree = False
    for name in arm.remove:
        body = robot.body(name)
        if body is not None:
            robot.delete(body)
    for geom in list(robot.geoms):
        if geom.meshname in arm.remove_meshes:
            robot.delete(geom)
    for items in (robot.actuators, robot.sensors, robot.tendons, robot.equalities):
        for item in list(items):
            robot.delete(item)
    for geom in robot.geoms:
        if geom.contype or geom.conaffinity:
            geom.contype, geom.conaffinity = 2, 1
    for body in robot.bodies:
        body.gravcomp = 1.0
    root = robot.body(arm.root)
    if root is None:
        raise ConfigError(f"arm {arm.name}: no body {arm.root!r} in its model")
    quat = [np.cos(base_yaw / 2), 0.0, 0.0, np.sin(base_yaw / 2)]
    frame = spec.worldbody.add_frame(
        pos=[float(base_pos[0]), float(base_pos[1]), float(base_pos[2]) + arm.base_height],
        quat=quat,
    )
    frame.attach_body(root, ARM_PREFIX, "")
    flange = spec.body(ARM_PREFIX + arm.flange)
    if flange is None:
        raise ConfigError(f"arm {arm.name}: no flange body {arm.flange!r} in its model")
    mount = flange.add_body(
        name="stylus_mount", pos=list(arm.flange_pos), quat=list(arm.flange_quat)
    )
    mount.gravcomp = 1.0
    length = TIP_OFFSET - STYLUS_START
    robot_class = spec.find_default("robot")
    mount.add_geom(
        robot_class,
        name="stylus",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[0.0, 0.0, 0.0, 0.0, 0.0, length - tip_radius],
        size=[min(0.003, 0.6 * tip_radius), 0.0, 0.0],
        mass=0.02,
        rgba=[0.3, 0.3, 0.3, 1.0],
    )
    tip = mount.add_body(name="fingertip", pos=[0.0, 0.0, length])
    tip.gravcomp = 1.0
    if not kinematic:
        tip.add_joint(
            name="tip_slide",
            type=mujoco.mjtJoint.mjJNT_SLIDE,
            axis=[0.0, 0.0, 1.0],
            stiffness=300.0,
            damping=2.5,
            armature=0.001,
            range=[-0.006, 0.002],
            springref=0.0,
        )
    tip.add_geom(
        robot_class,
        name="tip",
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[tip_radius, 0.0, 0.0],
        mass=0.005,
        rgba=[0.9, 0.2, 0.2, 1.0],
    )
    tip.add_site(name="tip_site", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[1.1 * tip_radius, 0, 0])
    spec.add_sensor(
        name="tip_touch",
        type=mujoco.mjtSensor.mjSENS_TOUCH,
        objtype=mujoco.mjtObj.mjOBJ_SITE,
        objname="tip_site",
    )
    n = len(arm.joints)
    for i, name in enumerate(arm.joints):
        joint = spec.joint(ARM_PREFIX + name)
        if joint is None:
            raise ConfigError(f"arm {arm.name}: no joint {name!r} in its model")
        wrist = i >= n - 3
        # the built-in arm's joint dynamics, which the servo gains are tuned for (a Panda
        # model's damping of 100 N m s/rad, a Jaco's armature of 4 kg m^2 made them lag)
        joint.damping[0] = 1.0 if wrist else 5.0
        joint.armature = 0.02 if wrist else 0.1
        joint.frictionloss = 0.0
        act = spec.add_actuator(
            name=f"a{i + 1}",
            target=ARM_PREFIX + name,
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
            forcerange=[-40.0, 40.0] if wrist else [-150.0, 150.0],
            forcelimited=mujoco.mjtLimited.mjLIMITED_TRUE,
        )
        act.set_to_position(kp=400.0 if wrist else 2000.0, dampratio=1.0)
        if joint.limited == mujoco.mjtLimited.mjLIMITED_TRUE or (
            joint.limited == mujoco.mjtLimited.mjLIMITED_AUTO and joint.range[1] > joint.range[0]
        ):
            act.ctrlrange = [float(joint.range[0]), float(joint.range[1])]
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    return spec


def _mat2quat(r: NDArray[np.float64]) -> NDArray[np.float64]:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(r, dtype=float).reshape(9))
    return q


def build_scene(
    obj: ObjectMesh,
    decomposition: Decomposition,
    *,
    fingertip: Fingertip | str = Fingertip.ARM,
    object_mode: ObjectMode | str = ObjectMode.FIXED,
    tip_radius: float = 0.005,
    base_distance: float = 0.5,
    base_yaw: float = 0.0,
    settle_s: float = 0.6,
    arm: ArmModel | None = None,
) -> Scene:
    """Build and compile the scene for one object.

    Args:
        obj: The object; its ``rest_pose`` puts it on the table (z = 0).
        decomposition: Convex parts (object frame) from :func:`sim.decompose.decompose`.
        fingertip: "arm" (6-DoF arm with stylus) or "floating" (free sphere on a mocap weld).
        object_mode: "fixed" (static) or "free" (free joint; settles, can be pushed).
        tip_radius: Fingertip sphere radius, metres (1-20 mm).
        base_distance: Horizontal distance of the arm base from the object centre, metres.
        base_yaw: Angle (rad) of the base position around the object, from -x.
        settle_s: Simulated seconds a free object is left to settle.
        arm: A robot arm (:func:`sim.robots.arm_model`) instead of the built-in one.

    Raises:
        ConfigError: an unknown ``fingertip`` / ``object_mode`` or a radius out of range.
    """
    try:
        tip_kind = Fingertip(fingertip)
    except ValueError:
        raise ConfigError(f"fingertip must be 'arm' or 'floating', got {fingertip!r}") from None
    try:
        mode = ObjectMode(object_mode)
    except ValueError:
        raise ConfigError(f"object_mode must be 'fixed' or 'free', got {object_mode!r}") from None
    if not 0.001 <= float(tip_radius) <= 0.02:
        raise ConfigError(f"tip_radius must be between 0.001 and 0.02 m, got {tip_radius!r}")
    tip_radius = float(tip_radius)
    base_pos = -base_distance * np.array([np.cos(base_yaw), np.sin(base_yaw), 0.0])

    ik_model: mujoco.MjModel | None
    if tip_kind == Fingertip.ARM and arm is not None:
        spec = _robot_spec(arm, tip_radius, base_pos, base_yaw)
        ik_model = _robot_spec(arm, tip_radius, base_pos, base_yaw, kinematic=True).compile()
    elif tip_kind == Fingertip.ARM:
        spec = _arm_spec(tip_radius, base_pos, base_yaw)
        ik_model = _arm_spec(tip_radius, base_pos, base_yaw, kinematic=True).compile()
    else:
        spec = mujoco.MjSpec.from_file(scene_file("floating.xml"))
        spec.compiler.degree = False
        _apply_tip(spec, Fingertip.FLOATING, tip_radius)
        ik_model = None

    env = spec.find_default("env")
    visual = spec.find_default("visual")
    pose = np.asarray(obj.rest_pose, dtype=float)
    body = spec.worldbody.add_body(name="object", pos=pose[:3, 3], quat=_mat2quat(pose[:3, :3]))
    mesh = obj.mesh
    volume = float(abs(mesh.volume)) if mesh.is_volume else float(mesh.convex_hull.volume)
    mass = max(volume * float(obj.density), 1e-4)
    com = np.asarray(mesh.center_mass if mesh.is_volume else mesh.convex_hull.center_mass)
    base_inertia = mesh.moment_inertia if mesh.is_volume else mesh.convex_hull.moment_inertia
    inertia = np.asarray(base_inertia) * (mass / max(volume * float(mesh.density), 1e-12))
    inertia = inertia + np.eye(3) * 1e-9
    body.explicitinertial = True
    body.mass = mass
    body.ipos = com
    body.fullinertia = [
        inertia[0, 0],
        inertia[1, 1],
        inertia[2, 2],
        inertia[0, 1],
        inertia[0, 2],
        inertia[1, 2],
    ]
    if mode == ObjectMode.FREE:
        body.add_freejoint(name="object_free")
    for i, part in enumerate(decomposition.parts):
        name = f"object_part{i}"
        spec.add_mesh(
            name=name,
            uservert=np.asarray(part.vertices, dtype=np.float32).ravel(),
            userface=np.asarray(part.faces, dtype=np.int32).ravel(),
        )
        body.add_geom(
            env,
            name=name,
            type=mujoco.mjtGeom.mjGEOM_MESH,
            meshname=name,
            friction=[float(obj.friction), 0.005, 0.0001],
            priority=OBJECT_PRIORITY,  # its friction wins over the fingertip's and the table's
            rgba=[0.3, 0.6, 0.9, 0.4],
            group=3,
        )
    spec.add_mesh(
        name="object_visual",
        uservert=np.asarray(mesh.vertices, dtype=np.float32).ravel(),
        userface=np.asarray(mesh.faces, dtype=np.int32).ravel(),
    )
    body.add_geom(
        visual,
        name="object_visual",
        type=mujoco.mjtGeom.mjGEOM_MESH,
        meshname="object_visual",
        rgba=[0.85, 0.7, 0.3, 1.0],
    )
    model = spec.compile()
    data = mujoco.MjData(model)

    robot_geom = np.zeros(model.ngeom, dtype=bool)
    robot_geom[(model.geom_contype & 2) > 0] = True
    object_body = model.body("object").id
    object_geom = (model.geom_bodyid == object_body) & (model.geom_contype > 0)
    joints = ARM_JOINTS if arm is None else tuple(ARM_PREFIX + j for j in arm.joints)
    if tip_kind == Fingertip.ARM:
        arm_qpos = np.array([model.joint(j).qposadr[0] for j in joints], dtype=np.int64)
        arm_dof = np.array([model.joint(j).dofadr[0] for j in joints], dtype=np.int64)
        mocap = -1
        tip_free_qpos = int(model.joint("tip_slide").qposadr[0])
        tip_free_dof = int(model.joint("tip_slide").dofadr[0])
    else:
        arm_qpos = arm_dof = np.zeros(0, dtype=np.int64)
        mocap = int(model.body("tip_target").mocapid[0])
        tip_free_qpos = int(model.joint("tip_free").qposadr[0])
        tip_free_dof = int(model.joint("tip_free").dofadr[0])
    if mode == ObjectMode.FREE:
        object_qpos = int(model.joint("object_free").qposadr[0])
        object_dof = int(model.joint("object_free").dofadr[0])
    else:
        object_qpos = object_dof = -1

    top = float((trimesh.transform_points(mesh.vertices, pose))[:, 2].max())
    home_tip = np.array([0.0, 0.0, top + 0.15])
    scene = Scene(
        model=model,
        data=data,
        fingertip=tip_kind,
        object_mode=mode,
        tip_radius=tip_radius,
        ik_model=ik_model,
        tip_geom=model.geom("tip").id,
        tip_site=model.site("tip_site").id,
        object_body=object_body,
        table_geom=model.geom("table").id,
        robot_geom=robot_geom,
        object_geom=object_geom,
        arm_qpos=arm_qpos,
        arm_dof=arm_dof,
        object_qpos=object_qpos,
        object_dof=object_dof,
        mocap=mocap,
        tip_free_qpos=tip_free_qpos,
        tip_free_dof=tip_free_dof,
        touch_adr=int(model.sensor_adr[model.sensor("tip_touch").id]),
        home_q=np.zeros(len(arm_qpos)),
        home_tip=home_tip,
        rest_pose=pose,
        decomposition=decomposition,
        info={"object_mass_kg": mass, "n_parts": len(decomposition.parts)},
        arm=arm if tip_kind == Fingertip.ARM else None,
        home_guess=(
            np.asarray(arm.home_guess, dtype=float)
            if arm is not None and tip_kind == Fingertip.ARM
            else default_home_guess()
        ),
        base_position=np.asarray(base_pos, dtype=float),
    )
    return scene


def default_home_guess() -> NDArray[np.float64]:
    """A joint configuration with the stylus pointing down over the object (rad)."""
    return np.array([0.0, 0.35, 1.75, 0.0, 1.05, 0.0])
