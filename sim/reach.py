"""Which touch lines the fingertip can be put on, checked before a strategy chooses.

A cheap geometric test, batched over candidate lines: the pre-approach point
must lie above the table top, and for the arm the wrist link and the flange,
``WRIST_BEHIND_M`` behind the fingertip along the stylus when it reaches the
target, must stay ``WRIST_CLEARANCE_M`` above the table (a near-horizontal
approach low over the table puts them into it: such touches came back
``unreachable`` or ``obstructed``). The IK and collision checks of the touch
itself remain the final word.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from core.choices import Fingertip
from core.geometry import approach_lines
from core.grid import Grid
from sim.reach_map import ReachMap
from sim.scene import Scene

#: Arm: distances behind the fingertip (along the stylus) of the wrist link's near end and
#: of the wrist joint, and the height above the table they must keep (m)
WRIST_BEHIND_M = (0.105, 0.17)
WRIST_CLEARANCE_M = 0.035


def feasible_lines(
    grid: Grid,
    pose: NDArray[np.float64],
    targets: ArrayLike,
    approaches: ArrayLike,
    *,
    standoff: float,
    tip_radius: float,
    arm: bool,
    wrist: Wrist | None = None,
    unreachable: UnreachablePoses | None = None,
    reach: ReachMap | None = None,
) -> NDArray[np.bool_]:
    """(M,) bool: which lines (targets (M, 3) voxel indices, unit approaches (M, 3) in
    object axes) pass the pre-check.

    Args:
        grid: The run's grid (object frame).
        pose: 4x4 object -> world pose the grid is attached to (table top at z = 0).
        standoff: Pre-approach distance behind the grid entry point, metres.
        tip_radius: Fingertip radius, metres (the pre-approach centre must be this high).
        arm: Also check the arm's wrist clearance.
        wrist: The arm's wrist points that must clear the table (:class:`Wrist`; default:
            the built-in arm's).
        unreachable: Pre-approach poses the IK failed on this run; lines near one fail.
        reach: The arm's reach map (:mod:`sim.reach_map`): lines whose pre-approach pose
            cell the arm cannot reach fail (asked only for the lines every other check passed).
    """
    t = np.asarray(targets).reshape(-1, 3)
    pre, d = pre_approach(grid, pose, t, approaches, standoff)
    ok: NDArray[np.bool_] = pre[:, 2] >= tip_radius
    if arm:
        w = BUILTIN_WRIST if wrist is None else wrist
        tip = grid.indices_to_points(t) @ pose[:3, :3].T + pose[:3, 3]
        ok &= w.margin(tip[:, 2], d[:, 2])[0] >= w.clearance
    if unreachable is not None:
        ok &= ~unreachable.near(pre, d)
    if reach is not None and ok.any():
        idx = np.flatnonzero(ok)
        ok[idx] = reach.reachable(pre[idx], d[idx])
    return ok


def pre_approach(
    grid: Grid, pose: NDArray[np.float64], targets: ArrayLike, approaches: ArrayLike,
    standoff: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:  # fmt: skip
    """World pre-approach points (M, 3), ``standoff`` metres behind each line's grid entry,
    and the lines' unit world directions (M, 3) (targets voxel indices, approaches object
    axes; ``pose`` object -> world)."""
    t = np.asarray(targets).reshape(-1, 3)
    entry_u, a = approach_lines(grid.shape, t, np.asarray(approaches, dtype=float).reshape(-1, 3))
    p = grid.from_voxel_coords(entry_u) @ pose[:3, :3].T + pose[:3, 3]
    d = a @ pose[:3, :3].T
    return p - standoff * d, d


#: A pre-approach pose this close (m) to one the IK failed on, with its direction within this
#: angle (degrees), is taken to fail too (bench_reach: those failures were 87-96% of the arms'
#: wasted probe calls; on the Jaco, 12 scans x 3 seeds, 2 cm / 15 deg cut the waste from 43.9%
#: to 42.5%, these to 35.1%)
FAILED_RADIUS_M = 0.05
FAILED_ANGLE_DEG = 30.0


class UnreachablePoses:
    """The pre-approach poses (world point, unit direction) an arm's IK found no solution for
    during a run: a pre-check that learns the arm's reach where the geometric one errs."""

    def __init__(self) -> None:
        self.points: list[NDArray[np.float64]] = []
        self.directions: list[NDArray[np.float64]] = []

    def add(self, point: ArrayLike, direction: ArrayLike) -> None:
        self.points.append(np.asarray(point, dtype=float).reshape(3))
        self.directions.append(np.asarray(direction, dtype=float).reshape(3))

    def near(self, points: ArrayLike, directions: ArrayLike) -> NDArray[np.bool_]:
        """(M,) bool: within ``FAILED_RADIUS_M`` and ``FAILED_ANGLE_DEG`` of a failed pose."""
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        if not self.points:
            return np.zeros(p.shape[0], dtype=bool)
        d = np.asarray(directions, dtype=float).reshape(-1, 3)
        close = np.linalg.norm(p[:, None, :] - np.asarray(self.points)[None], axis=2)
        alike = d @ np.asarray(self.directions).T >= np.cos(np.radians(FAILED_ANGLE_DEG))
        return np.asarray(((close <= FAILED_RADIUS_M) & alike).any(axis=1), dtype=bool)


#: Rolls about the stylus tried by :meth:`Wrist.margin` (radians).
ROLLS = np.linspace(0.0, 2.0 * np.pi, 24, endpoint=False)


@dataclass(frozen=True)
class Wrist:
    """Points of an arm's wrist relative to the fingertip, in the fingertip site's frame
    (z along the stylus): (distance behind the fingertip along the stylus, distance from
    the stylus axis, angle about it from the site's x axis), metres and radians, and the
    height above the table top each must keep at the target.

    A point's height at roll ``a`` (the site's x axis turned ``a`` from the upward
    direction across the stylus) is ``tip_z - behind d_z + radial sqrt(1 - d_z^2)
    cos(a + angle)``; the arm may take the best roll (:meth:`margin`, :func:`roll_frame`).
    """

    points: tuple[tuple[float, float, float], ...]
    clearance: float

    def margin(
        self, tip_z: NDArray[np.float64], d_z: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Per line (tip heights (M,), stylus z components (M,)): the lowest wrist point's
        height at the best roll, and that roll (radians)."""
        p = np.asarray(self.points, dtype=float).reshape(-1, 3)
        tip_z = np.asarray(tip_z, dtype=float).reshape(-1)
        d_z = np.asarray(d_z, dtype=float).reshape(-1)
        s = np.sqrt(np.clip(1.0 - d_z**2, 0.0, 1.0))
        base = tip_z[:, None] - d_z[:, None] * p[None, :, 0]  # (M, K)
        wave = np.cos(ROLLS[:, None] + p[None, :, 2]) * p[None, :, 1]  # (A, K)
        lowest = (base[:, None, :] + s[:, None, None] * wave[None]).min(axis=2)  # (M, A)
        best = lowest.argmax(axis=1)
        return lowest[np.arange(len(best)), best], ROLLS[best]

    def to_dict(self) -> dict[str, Any]:
        return {"points_m_m_rad": [list(p) for p in self.points], "clearance_m": self.clearance}


def roll_frame(direction: NDArray[np.float64], roll: float) -> NDArray[np.float64] | None:
    """The fingertip site's world orientation (3, 3) with its z axis along ``direction`` and
    its x axis turned ``roll`` from the upward direction across it (``None`` when the stylus
    is vertical: every roll is the same there)."""
    d = np.asarray(direction, dtype=float)
    up = np.array([0.0, 0.0, 1.0]) - d[2] * d
    if np.linalg.norm(up) < 1e-6:
        return None
    u = up / np.linalg.norm(up)
    x = np.cos(roll) * u + np.sin(roll) * np.cross(d, u)
    return np.column_stack([x, np.cross(d, x), d])


#: The built-in arm's, measured: the wrist link's near end and the wrist joint on the axis,
#: kept 35 mm above the table (the links' radii).
BUILTIN_WRIST = Wrist(tuple((b, 0.0, 0.0) for b in WRIST_BEHIND_M), WRIST_CLEARANCE_M)
#: Clearance of an attached arm's wrist points (its geoms' box corners: radii included).
ARM_CLEARANCE_M = 0.005


def wrist_from_model(scene: Scene) -> Wrist:
    """The reach pre-check's wrist: the built-in arm's measured points, else, read off an
    attached arm's model at its home pose, the corners of the bounding boxes of every
    collision geom on the bodies of its last three joints and below (the stylus's too),
    as (behind the fingertip, off the stylus axis)."""
    if scene.arm is None or scene.ik_model is None:
        return BUILTIN_WRIST
    m = scene.ik_model
    data = mujoco.MjData(m)
    data.qpos[:] = scene.home_q
    mujoco.mj_forward(m, data)
    site = m.site("tip_site").id
    tip = data.site_xpos[site]
    frame = data.site_xmat[site].reshape(3, 3)  # columns: the site's x, y, z in the world
    first = int(m.jnt_bodyid[max(m.njnt - 3, 0)])
    bodies = {b for b in range(m.nbody) if _descends(m, b, first)}
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    points = set()
    for g in range(m.ngeom):
        if int(m.geom_bodyid[g]) not in bodies or not (m.geom_contype[g] or m.geom_conaffinity[g]):
            continue
        if m.geom(g).name == "tip":
            continue
        centre, half = m.geom_aabb[g, :3], m.geom_aabb[g, 3:]
        local = centre[None, :] + corners * half[None, :]
        world = local @ data.geom_xmat[g].reshape(3, 3).T + data.geom_xpos[g]
        rel = world - tip[None, :]
        local = rel @ frame  # in the site's frame: z along the stylus, points behind at z < 0
        behind = -local[:, 2]
        radial = np.hypot(local[:, 0], local[:, 1])
        angle = np.arctan2(local[:, 1], local[:, 0])
        points |= {
            (round(float(b), 4), round(float(r), 4), round(float(a), 4))
            for b, r, a in zip(behind, radial, angle, strict=True)
            if b > 0
        }
    return Wrist(tuple(sorted(points)), ARM_CLEARANCE_M)


def _descends(m: mujoco.MjModel, body: int, ancestor: int) -> bool:
    while body > 0:
        if body == ancestor:
            return True
        body = int(m.body_parentid[body])
    return False


def arm_record(scene: Scene, wrist: Wrist, reach: ReachMap | None = None) -> dict[str, Any] | None:
    """What carries the fingertip, for ``summary.json``: the arm's name, source, version,
    joint count, the pre-check's wrist points and reach map (``None`` for the floating
    fingertip)."""
    if scene.fingertip != Fingertip.ARM:
        return None
    arm = scene.arm
    out: dict[str, Any] = {
        "name": "builtin" if arm is None else arm.name,
        "source": "scenes/arm.xml" if arm is None else arm.source,
        "version": None if arm is None else arm.version,
        "joints": len(scene.arm_qpos),
        "wrist": wrist.to_dict(),
    }
    if reach is not None:
        out["reach_map"] = reach.to_dict()
    return out
