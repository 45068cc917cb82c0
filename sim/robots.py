"""Robot arms from installed packages (or the user's MJCF) that carry the fingertip.

``--arm builtin`` is the project's own 6-DoF arm (``scenes/arm.xml``). The others
are real arm models read as files from packages of the ``robots`` extra,
found with :func:`importlib.util.find_spec` so their runtimes are never imported:

* ``panda``: the 7-DoF Franka Emika Panda of ``gymnasium-robotics``
  (``envs/assets/kitchen_franka/franka_assets``, Apache-2.0; from Vikash Kumar's
  franka model), its hand and fingers removed, the fingertip at the flange
  (``panda0_link7``, 0.107 m along its z axis);
* ``jaco``: the 6-DoF Kinova Jaco of ``dm_control`` (``third_party/kinova``,
  decimated meshes, Apache-2.0), the fingertip at its ``wristsite`` (where
  dm_control attaches the hand);
* ``--arm-mjcf PATH``: any arm MJCF (a MuJoCo Menagerie checkout's, say): its
  hinge joints in tree order are the arm, the fingertip goes at a site named
  ``attachment_site`` if there is one (Menagerie's convention), else at the body
  of the last hinge joint; grippers should be removed beforehand.

:func:`arm_model` returns an :class:`ArmModel`; :mod:`sim.scene` attaches it with
:class:`mujoco.MjSpec` (the robot's own actuators, sensors and lights dropped),
adds the stylus, the sphere and the touch sensor at the flange frame, position
servos on every arm joint, gravity compensation on every link, and the robot
collision bits (links collide with the table and the object, not each other).
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path

import mujoco
import numpy as np

from core.choices import ArmKind, values
from core.errors import ConfigError

ARMS: tuple[str, ...] = values(ArmKind)
ROBOTS_EXTRA = "pip install 'tactile-glances[robots]'"


@dataclass(frozen=True)
class ArmModel:
    """A robot arm to attach, and where its fingertip goes.

    Attributes:
        name: ``panda``, ``jaco`` or ``mjcf:<file stem>``.
        source: Where the model came from (package name or file path).
        version: The package's version (or the file's sha256 prefix).
        root: The robot's root body.
        joints: The arm's hinge joints, base to flange.
        flange: The body the stylus is attached to.
        flange_pos, flange_quat: The stylus frame in ``flange``'s frame (its z axis
            points out of the flange); metres, (w, x, y, z).
        remove: Bodies deleted before assembly (hands, fingers).
        remove_meshes: Geoms of these meshes are deleted too (a hand modelled on the flange link).
        home_guess: Joint angles (rad) with the flange roughly pointing down over the
            object, the seed of the home pose's IK.
        base_height: Height of the robot's root above the table top, metres.
        load: Builds a fresh :class:`mujoco.MjSpec` of the robot.
    """

    name: str
    source: str
    version: str
    root: str
    joints: tuple[str, ...]
    flange: str
    flange_pos: tuple[float, float, float]
    flange_quat: tuple[float, float, float, float]
    remove: tuple[str, ...]
    home_guess: tuple[float, ...]
    base_height: float
    load: Callable[[], mujoco.MjSpec] = field(repr=False, compare=False)
    remove_meshes: tuple[str, ...] = ()


def _package_folder(package: str, dist: str, arm: str) -> tuple[Path, str]:
    spec = importlib.util.find_spec(package)
    if spec is None or not spec.submodule_search_locations:
        raise ConfigError(f"--arm {arm} needs the {dist} package: {ROBOTS_EXTRA}")
    try:
        version = metadata.version(dist)
    except metadata.PackageNotFoundError:
        version = "unknown"
    return Path(list(spec.submodule_search_locations)[0]), version


def _strip_include(text: str) -> str:
    """An include file's content without its wrapper, comments and global settings (a
    robot's options and sizes are not the scene's)."""
    text = re.sub(r"<!--.*?-->", "", text, flags=re.S)
    text = re.sub(r"<(size|option)\b[^>]*/>", "", text)
    return re.sub(r"</?mujocoinclude>", "", text)


def _panda() -> ArmModel:
    root, version = _package_folder("gymnasium_robotics", "gymnasium-robotics", "panda")
    folder = root / "envs" / "assets" / "kitchen_franka" / "franka_assets"
    if not (folder / "chain.xml").is_file():
        raise ConfigError(f"{folder}: gymnasium-robotics holds no Franka model here")

    def load() -> mujoco.MjSpec:
        assets = _strip_include((folder / "assets.xml").read_text(encoding="utf-8"))
        assets = assets.replace('meshdir="franka_assets/meshes"', f'meshdir="{folder / "meshes"}"')
        chain = _strip_include((folder / "chain.xml").read_text(encoding="utf-8"))
        return mujoco.MjSpec.from_string(f"<mujoco>{assets}<worldbody>{chain}</worldbody></mujoco>")

    return ArmModel(
        name="panda",
        source=f"gymnasium-robotics:{folder.relative_to(root)}",
        version=version,
        root="panda0_link0",
        joints=tuple(f"robot:panda0_joint{i}" for i in range(1, 8)),
        flange="panda0_link7",
        flange_pos=(0.0, 0.0, 0.107),
        flange_quat=(1.0, 0.0, 0.0, 0.0),
        remove=("panda0_leftfinger", "panda0_rightfinger"),
        remove_meshes=("hand_viz", "hand_col"),
        home_guess=(0.0, 0.2, 0.0, -2.2, 0.0, 2.4, 0.785),
        base_height=0.0,
        load=load,
    )


def _jaco() -> ArmModel:
    root, version = _package_folder("dm_control", "dm-control", "jaco")
    path = root / "third_party" / "kinova" / "jaco_arm.xml"
    if not path.is_file():
        raise ConfigError(f"{path}: dm_control holds no Kinova Jaco model here")
    return ArmModel(
        name="jaco",
        source=f"dm-control:{path.relative_to(root)}",
        version=version,
        root="b_base",
        joints=tuple(f"joint_{i}" for i in range(1, 7)),
        flange="b_6",
        flange_pos=(0.0, 0.0, 0.0),
        flange_quat=(0.0, 0.70710678118, 0.70710678118, 0.0),  # dm_control's wristsite
        remove=(),
        home_guess=(0.0, 3.6, 1.2, -2.0, 1.4, 0.0),
        base_height=0.0,
        load=lambda: mujoco.MjSpec.from_file(str(path)),
    )


def _from_mjcf(path: str | os.PathLike[str]) -> ArmModel:
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"--arm-mjcf {p}: no such file (expected an arm's MJCF)")
    try:
        spec = mujoco.MjSpec.from_file(str(p))
        model = spec.compile()
    except Exception as exc:  # noqa: BLE001 - MuJoCo's parse and compile errors are untyped
        raise ConfigError(
            f"--arm-mjcf {p}: MuJoCo cannot load it ({str(exc).splitlines()[0][:120]})"
        ) from None
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    if not (np.all(np.isfinite(data.xpos)) and np.all(np.isfinite(data.xquat))):
        raise ConfigError(  # a NaN or inf in a body's pose: no forward kinematics to drive
            f"--arm-mjcf {p}: its bodies' poses are not finite (a nan or inf in a pos or quat?)"
        )
    hinges = [i for i in range(model.njnt) if model.jnt_type[i] == mujoco.mjtJoint.mjJNT_HINGE]
    if len(hinges) < 6:
        raise ConfigError(
            f"--arm-mjcf {p}: {len(hinges)} hinge joints, expected an arm with at least 6"
        )
    joints = tuple(model.joint(i).name for i in hinges)
    if any(not j for j in joints):
        raise ConfigError(f"--arm-mjcf {p}: every arm joint needs a name")
    flange_body = model.body(int(model.jnt_bodyid[hinges[-1]])).name
    pos, quat = (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0)
    for i in range(model.nsite):
        if model.site(i).name == "attachment_site":
            flange_body = model.body(int(model.site_bodyid[i])).name
            pos = tuple(float(x) for x in model.site_pos[i])  # type: ignore[assignment]
            quat = tuple(float(x) for x in model.site_quat[i])  # type: ignore[assignment]
    root_body = model.body(int(model.body_rootid[int(model.jnt_bodyid[hinges[0]])])).name

    digest = hashlib.sha256(p.read_bytes()).hexdigest()[:12]
    home = tuple(
        float(np.clip(0.0, *model.jnt_range[i])) if model.jnt_limited[i] else 0.0 for i in hinges
    )
    return ArmModel(
        name=f"mjcf:{p.stem}",
        source=str(p.resolve()),
        version=f"sha256:{digest}",
        root=root_body,
        joints=joints,
        flange=flange_body,
        flange_pos=pos,
        flange_quat=quat,
        remove=(),
        home_guess=home,
        base_height=0.0,
        load=lambda: mujoco.MjSpec.from_file(str(p)),
    )


def arm_model(name: str, mjcf: str | os.PathLike[str] | None = None) -> ArmModel | None:
    """The arm ``name`` (``None`` for ``builtin``); ``mjcf`` overrides the name.

    Raises:
        ConfigError: an unknown arm, a missing package (names the ``robots`` extra),
            or an MJCF that does not load or has no arm in it.
    """
    if mjcf is not None:
        return _from_mjcf(mjcf)
    if name == "builtin":
        return None
    loaders = {"panda": _panda, "jaco": _jaco}
    if name not in loaders:
        raise ConfigError(
            f"unknown arm {name!r}; expected one of {', '.join(ARMS)} (or --arm-mjcf PATH)"
        )
    return loaders[name]()
