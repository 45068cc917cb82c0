"""What the fingertip touches, and whether the simulation can still be trusted.

* :func:`read_contacts`: the fingertip-object normal force, contact point and
  normal (from ``mj_contactForce``), and the worst other contact of the robot
  (another link on the object, anything of the robot on the table);
* :func:`penetration`: a robot geom sunk into the environment (a pose in collision);
* :func:`step`: one physics step that raises :class:`Unstable` when MuJoCo
  reports NaN/Inf/huge accelerations, the velocities diverge, or MuJoCo itself
  fails; :func:`warning_count` / :func:`check_warnings` for the other warnings
  (bad qpos/qvel, contact or constraint buffer full).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from sim.scene import Scene

_BAD_QACC = int(mujoco.mjtWarning.mjWARN_BADQACC)
#: Warnings that make a touch's result untrustworthy (checked once per waypoint).
_OTHER_WARNINGS = tuple(
    int(w)
    for w in (
        mujoco.mjtWarning.mjWARN_BADQPOS,
        mujoco.mjtWarning.mjWARN_BADQVEL,
        mujoco.mjtWarning.mjWARN_CONTACTFULL,
        mujoco.mjtWarning.mjWARN_CNSTRFULL,
    )
)
_MAX_QVEL = 1e3  # rad/s or m/s: anything above is a diverging simulation


class Unstable(Exception):
    """The simulation diverged during a touch (the touch's outcome is ``unstable``).

    Not a :class:`core.errors.TactileGlancesError`: it never leaves the probe.
    """


@dataclass(frozen=True)
class ContactReading:
    """The robot's contacts after one physics step.

    Attributes:
        tip_force: Summed fingertip-object normal force, N (0 if none).
        point: Force-weighted mean fingertip-object contact position (world), or None.
        normal: Force-weighted mean contact normal pointing out of the object (unit), or None.
        obstruction_force: Largest normal force of any other robot contact, N.
        obstruction: Which geoms that was ("<robot geom> touched <other geom>"), or "".
    """

    tip_force: float
    point: NDArray[np.float64] | None
    normal: NDArray[np.float64] | None
    obstruction_force: float
    obstruction: str


_NONE = ContactReading(0.0, None, None, 0.0, "")


def read_contacts(scene: Scene) -> ContactReading:
    """The fingertip-object contact and the worst obstruction in ``scene``'s current state."""
    model, d = scene.model, scene.data
    n = d.ncon
    if n == 0:
        return _NONE
    geoms = d.contact.geom[:n]
    rel = np.flatnonzero(scene.robot_geom[geoms].any(axis=1))
    if rel.size == 0:
        return _NONE
    f6 = np.zeros(6)
    tip_f = 0.0
    pts = np.zeros(3)
    nrm = np.zeros(3)
    obs_f = 0.0
    obs_what = ""
    for i in rel:
        g1, g2 = int(geoms[i, 0]), int(geoms[i, 1])
        mujoco.mj_contactForce(model, d, int(i), f6)
        fn = float(f6[0])
        robot, other = (g1, g2) if scene.robot_geom[g1] else (g2, g1)
        if robot == scene.tip_geom and scene.object_geom[other]:
            tip_f += fn
            pts += fn * d.contact.pos[i]
            # frame row 0 is the normal, pointing from geom1 to geom2; make it point out of the object
            normal = d.contact.frame[i][:3]
            nrm += fn * (normal if other == g1 else -normal)
        elif fn > obs_f:
            obs_f = fn
            obs_what = f"{model.geom(robot).name} touched {model.geom(other).name}"
    if tip_f > 0:
        return ContactReading(
            tip_f, pts / tip_f, nrm / max(float(np.linalg.norm(nrm)), 1e-12), obs_f, obs_what
        )
    return ContactReading(0.0, None, None, obs_f, obs_what)


def penetration(scene: Scene, depth: float = 1e-4) -> str:
    """Description of a robot geom penetrating the environment by more than ``depth`` m, or ""."""
    d = scene.data
    n = d.ncon
    if n == 0:
        return ""
    geoms = d.contact.geom[:n]
    bad = np.flatnonzero(scene.robot_geom[geoms].any(axis=1) & (d.contact.dist[:n] < -depth))
    if bad.size == 0:
        return ""
    g1, g2 = (int(g) for g in geoms[bad[0]])
    return f"{_geom_label(scene, g1)} in collision with {_geom_label(scene, g2)}"


def _geom_label(scene: Scene, geom: int) -> str:
    """A geom's name, or (unnamed, as many robot models' meshes are) its body's."""
    m = scene.model
    return m.geom(geom).name or f"a geom of {m.body(int(m.geom_bodyid[geom])).name}"


def step(scene: Scene) -> None:
    """One physics step; raises :class:`Unstable` if the simulation diverged in it."""
    model, d = scene.model, scene.data
    before = d.warning[_BAD_QACC].number
    try:
        mujoco.mj_step(model, d)
    except mujoco.FatalError as exc:  # MuJoCo gave up on this state (e.g. its stack overflowed)
        raise Unstable(f"{type(exc).__name__}: {exc}") from exc
    if d.warning[_BAD_QACC].number != before:
        raise Unstable("MuJoCo reported NaN/Inf/huge accelerations (simulation reset)")
    v = d.qvel
    if v.size and not (np.abs(v).max() <= _MAX_QVEL):  # NaN and inf fail the comparison too
        raise Unstable("velocities diverged")


def warning_count(scene: Scene) -> int:
    """How many of the untrustworthy-state warnings MuJoCo has raised so far."""
    return int(sum(scene.data.warning[w].number for w in _OTHER_WARNINGS))


def check_warnings(scene: Scene, before: int) -> None:
    """Raise :class:`Unstable` if a warning was raised since ``warning_count`` was ``before``."""
    if warning_count(scene) != before:
        raise Unstable("MuJoCo warned (bad qpos/qvel, or contact/constraint buffer full)")


#: A free object has settled when its speed stays below these for SETTLE_HOLD_S (m/s, rad/s),
#: or when SETTLE_MAX_S simulated seconds have passed (then recorded as not settled)
SETTLE_LINEAR = 1e-3
SETTLE_ANGULAR = 1e-2
SETTLE_HOLD_S = 0.05
SETTLE_MAX_S = 3.0


def settle(scene: Scene) -> tuple[float, bool]:
    """Step until the free object is still (or SETTLE_MAX_S): (simulated seconds, still?)."""
    dt = float(scene.model.opt.timestep)
    dof = scene.object_dof
    still = 0.0
    t = 0.0
    while t < SETTLE_MAX_S:
        step(scene)
        t += dt
        v = scene.data.qvel[dof : dof + 6]
        slow = np.linalg.norm(v[:3]) < SETTLE_LINEAR and np.linalg.norm(v[3:]) < SETTLE_ANGULAR
        still = still + dt if slow else 0.0
        if still >= SETTLE_HOLD_S:
            return t, True
    return t, False
