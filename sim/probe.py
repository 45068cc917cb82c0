"""The physical probe: a MuJoCo fingertip, driven along the touch line, that really touches.

Frames. The grid lives in the object's frame. The robot does not track the
object: the object-frame -> world transform used for every touch is the
object's pose after it settled, captured before the first touch, so a pushed
object shows up as error. A free object that ends a touch more than
``MOVED_MM`` / ``MOVED_DEG`` from that pose (or toppled, or fallen) is put back
(the scene is reset to the settled state, counted in ``resets``): otherwise
every later touch would observe in a frame the object has left. With
``track_object=True`` the current pose is used before each touch instead
(perfect tracking; only a toppled or fallen object is reset).

A touch (``touch(target, approach, start)``):

1. The touch line is :func:`core.geometry.approach_line`: through the centre of
   the target voxel with unit direction ``approach`` (object axes), entering
   the grid box at the entry point; the probe moves along ``+approach``.
2. Pre-approach pose ``standoff_m`` behind the entry point, outside the grid,
   with the stylus along the approach. Under the table top -> ``unreachable``
   at once. Arm: mink IK from a few seeds; no solution within
   ``position_tol`` / ``angle_tol`` -> ``unreachable``. The arm is placed
   there (the free-space transfer between touches is not simulated: a
   planner is assumed); if that pose is in collision (a link or the
   fingertip in the table or the object) -> ``unreachable`` too, since the
   fingertip cannot be put on the line. ``obstructed`` is for what happens on
   the way in.
3. The fingertip target advances along the line in ``step_m`` steps (faster
   ``fast_step_m`` until the fingertip is about to enter the grid box); each
   waypoint is an IK solution (warm-started from the last) whose joint angles
   are interpolated over the physics steps and tracked by the position servos.
   The floating fingertip's mocap target moves instead (:mod:`sim.drivers`).
   MuJoCo steps the dynamics; after every physics step the contacts are read
   with ``mj_contactForce`` (:mod:`sim.contacts`):
   * fingertip-object normal force > ``force_threshold`` -> ``contact``;
   * any other link (stylus included) touching the object, or anything of the
     robot touching the table, with force > threshold -> ``obstructed``;
   * IK can no longer keep the fingertip on the line -> ``unreachable``;
   * NaN / huge accelerations or velocities, MuJoCo warnings or a MuJoCo
     failure while stepping -> ``unstable`` (the state is restored to before
     the touch); any other exception is a bug and propagates;
   * the fingertip centre passes the grid's far side -> ``miss``;
   * evidence that cannot be true (:func:`sim.evidence.implausible`) -> ``unstable``,
     with the free path only up to where the fingertip first met the object.
4. Contact point: the force-weighted mean of the fingertip-object contact
   positions (the point on the object surface, not the sphere centre), in the
   object frame the grid is attached to; its voxel is the contact voxel.
   Path: the fingertip centre from forward kinematics at every physics step,
   voxelised segment by segment (:func:`path_voxels`, with
   :func:`core.geometry.traverse_segments`); a path voxel is kept only if its
   centre was inside the fingertip sphere (certainly empty), and never equal
   to the contact voxel. An ``obstructed`` touch keeps the path it swept before
   the obstruction (empty whatever stopped it); ``unreachable`` and
   ``unstable`` carry no voxels.
5. Retract back along the line to the pre-approach pose.

Extras: ``contact_point`` (object frame, m), ``contact_point_world``, ``contact_normal``,
``force`` (N), ``object_displacement_mm`` / ``object_rotation_deg`` (pose change of a free
object during this touch), ``object_drift_mm`` (current pose vs the grid's pose),
``sim_time_s``, ``wall_time_s``, ``retract_ok``, ``reason`` for failures, ``snapshot``.
"""

from __future__ import annotations

import os
import time
from typing import Any

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from core.choices import Fingertip, ObjectMode
from core.geometry import approach_line
from core.grid import Grid
from core.objects import ObjectMesh
from core.observation import Observation, Outcome, Probe
from sim.contacts import Unstable, check_warnings, penetration, settle, step, warning_count
from sim.decompose import Decomposition, decompose
from sim.drivers import ArmDriver, Driver, check_motion, make_driver
from sim.evidence import filtered_path, implausible, path_voxels, pose_change, reset_reason
from sim.reach import UnreachablePoses, arm_record, feasible_lines, pre_approach, wrist_from_model
from sim.reach_map import arm_reach_map
from sim.render import Snapshots, TouchFilm
from sim.robots import arm_model
from sim.scene import Scene, build_scene
from sim.sensing import SensingModel, Sensor
from sim.watch import TouchWatch

#: A touch during which the object moved more than this is ``moved`` (mm, degrees)
MOVED_MM = 2.0
MOVED_DEG = 2.0

#: Simulated seconds the servos get to finish the line after the last waypoint.
FINISH_S = 0.05


_TouchResult = tuple[Outcome, NDArray[np.int64] | None, NDArray[np.int64] | None, dict[str, Any]]


class PhysicalProbe(Probe):
    """A fingertip in MuJoCo that touches the object along the approach line.

    Args:
        obj: The ground-truth object.
        grid: The run's grid (object frame).
        fingertip: "arm" (6-DoF arm, mink IK) or "floating" (free sphere on a mocap weld).
        object_mode: "fixed" or "free".
        tip_radius: Fingertip sphere radius, metres.
        track_object: Re-attach the grid to the object's current pose before each touch.
        force_threshold: Normal force (N) that counts as a contact / an obstruction.
        step_m: Waypoint spacing inside the grid box, metres.
        fast_step_m: Waypoint spacing before the fingertip reaches the grid box, metres.
        speed_m_s: Fingertip speed inside the grid box; ``fast_speed_m_s`` outside and on retract.
        standoff_m: Pre-approach distance behind the entry point, metres.
        position_tol: IK position tolerance for "on the line", metres.
        angle_tol_deg: IK tolerance on the stylus axis, degrees.
        decomposition: Convex parts; computed with ``decompose(obj.mesh, **coacd)`` if None.
        snapshot_dir: If set, an offscreen render at each contact is written there (EGL),
            named by touch and attempt (``touch_0003_a2.png``).
        video_path: If set (``touches.gif`` / ``.mp4``), a film with one frame per touch
            attempt, seen across the approach line, is written there on :meth:`close`.
        coacd: Options for :func:`sim.decompose.decompose` (threshold, max_convex_hull, seed, timeout_s).
        base_distance: Arm base distance from the object centre, metres.
        base_yaw: Where the base stands around the object (rad, 0 = on the -x side).
        arm: ``builtin``, ``panda`` or ``jaco`` (:mod:`sim.robots`; the ``robots`` extra).
        arm_mjcf: An arm MJCF of the user's instead (overrides ``arm``).
        sensing: How contacts are sensed and the fingertip located (:mod:`sim.sensing`;
            default: exact). Its noise is drawn per touch and attempt from its seed.

    Raises:
        ConfigError: An option out of range (or an unknown fingertip / object mode).
        ProbeError: ``snapshot_dir`` given but no offscreen OpenGL context.
    """

    name = "physical"

    def __init__(
        self,
        obj: ObjectMesh,
        grid: Grid,
        *,
        fingertip: Fingertip | str = "arm",
        object_mode: ObjectMode | str = "fixed",
        tip_radius: float = 0.005,
        track_object: bool = False,
        force_threshold: float = 0.5,
        step_m: float = 0.001,
        fast_step_m: float = 0.005,
        speed_m_s: float = 0.04,
        fast_speed_m_s: float = 0.15,
        standoff_m: float = 0.03,
        position_tol: float = 0.0025,
        angle_tol_deg: float = 5.0,
        decomposition: Decomposition | None = None,
        snapshot_dir: str | os.PathLike[str] | None = None,
        video_path: str | os.PathLike[str] | None = None,
        coacd: dict[str, Any] | None = None,
        base_distance: float = 0.5,
        base_yaw: float = 0.0,
        sensing: SensingModel | None = None,
        arm: str = "builtin",
        arm_mjcf: str | os.PathLike[str] | None = None,
    ) -> None:
        self.sensing = SensingModel() if sensing is None else sensing
        check_motion(force_threshold, step_m, fast_step_m, speed_m_s, fast_speed_m_s)
        self.obj = obj
        self.grid = grid
        self.fingertip = fingertip
        self.object_mode = object_mode
        self.track_object = bool(track_object)
        self.force_threshold = float(force_threshold)
        self.step_m = float(step_m)
        self.fast_step_m = float(fast_step_m)
        self.speed = float(speed_m_s)
        self.fast_speed = float(fast_speed_m_s)
        self.standoff = float(standoff_m)
        self.position_tol = float(position_tol)
        self.angle_tol = float(np.deg2rad(float(angle_tol_deg)))
        if decomposition is None:
            decomposition = decompose(obj.mesh, **(coacd or {}))
        self.decomposition = decomposition
        self.scene: Scene = build_scene(
            obj,
            decomposition,
            fingertip=fingertip,
            object_mode=object_mode,
            tip_radius=tip_radius,
            base_distance=base_distance,
            base_yaw=base_yaw,
            arm=arm_model(arm, arm_mjcf) if fingertip == Fingertip.ARM else None,
        )
        s = self.scene
        self.sensing.check(s.fingertip)
        self.model, self.data = s.model, s.data
        self.tip_radius = s.tip_radius
        self.driver: Driver = make_driver(s)  # the arm solves and stores its home pose here
        self.wrist = self.driver.wrist = wrist_from_model(s)  # the arm's roll follows it
        self.unreachable = UnreachablePoses()  # pre-approach poses the IK failed on
        self.reach_map = arm_reach_map(s, self.driver, self.position_tol, self.angle_tol)
        self.driver.park()
        self.settle_s, self.settled = 0.0, True
        if s.object_mode == ObjectMode.FREE:
            self.settle_s, self.settled = settle(s)
        mujoco.mj_forward(self.model, self.data)
        self.grid_pose = s.object_pose()
        self._state_size = mujoco.mj_stateSize(self.model, mujoco.mjtState.mjSTATE_INTEGRATION)
        self._settled_state = self._get_state()
        self.resets = 0
        self._snapshots = Snapshots(self.model, snapshot_dir) if snapshot_dir is not None else None
        self._film = TouchFilm(self.model, video_path) if video_path is not None else None
        self._label = (0, 1)  # (touch, attempt) of the next call, from begin_touch
        self.n_touches = 0
        self.info: dict[str, Any] = {
            "decomposition": decomposition.summary(),
            "fingertip": fingertip,
            "object_mode": object_mode,
            "tip_radius_m": self.tip_radius,
            "timestep_s": float(self.model.opt.timestep),
            "settle_s": self.settle_s,
            "settled": self.settled,
            "sensing": self.sensing.to_dict(),
        }

    # ------------------------------------------------------------------ state helpers
    def _get_state(self) -> NDArray[np.float64]:
        st = np.empty(self._state_size)
        mujoco.mj_getState(self.model, self.data, st, mujoco.mjtState.mjSTATE_INTEGRATION)
        return st

    def _set_state(self, st: NDArray[np.float64]) -> None:
        mujoco.mj_setState(self.model, self.data, st, mujoco.mjtState.mjSTATE_INTEGRATION)
        mujoco.mj_forward(self.model, self.data)

    def begin_touch(self, touch: int, attempt: int) -> None:
        self._label = (int(touch), int(attempt))

    # ------------------------------------------------------------------ the touch
    def touch(
        self,
        target: ArrayLike,
        approach: ArrayLike,
        start: ArrayLike | None = None,
    ) -> Observation:
        """Touch along the line through ``target``'s centre along ``approach`` (see module docstring)."""
        wall0 = time.perf_counter()
        sim0 = float(self.data.time)
        state0 = self._get_state()
        pose_before = self.scene.object_pose()
        extras: dict[str, Any] = {"fingertip": self.fingertip}
        # bad input (a zero approach, a malformed target) is the caller's error: raise it here
        approach_line(self.grid.shape, np.asarray(target), np.asarray(approach, dtype=float))
        try:
            outcome, path, contact, more = self._touch(target, approach)
        except Unstable as exc:  # the simulation diverged: undo the touch
            self._set_state(state0)
            self.driver.park()
            outcome, path, contact, more = Outcome.UNSTABLE, None, None, {"reason": str(exc)}
        extras.update(more)
        if str(more.get("reason", "")).startswith("no IK solution for the pre-approach"):
            pre, d = pre_approach(self.grid, self._frame(), target, approach, self.standoff)
            self.unreachable.add(pre[0], d[0])
        pose_after = self.scene.object_pose()
        moved_mm, moved_deg = pose_change(pose_before, pose_after)
        drift = np.linalg.norm(pose_after[:3, 3] - self.grid_pose[:3, 3])
        extras["object_displacement_mm"] = moved_mm
        extras["object_rotation_deg"] = moved_deg
        extras["object_drift_mm"] = float(1000 * drift)
        if self.scene.object_mode == ObjectMode.FREE:
            if outcome != Outcome.UNSTABLE and (moved_mm > MOVED_MM or moved_deg > MOVED_DEG):
                # the evidence after the motion began is not where the grid thinks it is
                outcome, contact = Outcome.MOVED, None
                path = more.get("_path_before_motion", path)
            reset = reset_reason(self.grid_pose, pose_after, self.track_object, MOVED_MM, MOVED_DEG)
            if reset:
                self._set_state(self._settled_state)
                self.driver.park()
                self.resets += 1
                extras["reset"] = f"{reset}: scene reset to the settled pose"
        extras.pop("_path_before_motion", None)
        extras["sim_time_s"] = float(self.data.time - sim0)
        extras["wall_time_s"] = float(time.perf_counter() - wall0)
        self.n_touches += 1
        if path is None:
            path = np.zeros((0, 3), dtype=np.int64)
        return Observation(path, contact, outcome, extras)

    def arm_info(self) -> dict[str, Any] | None:
        """The arm that carries the fingertip (:func:`sim.reach.arm_record`), with its reach map."""
        return arm_record(self.scene, self.wrist, self.reach_map)

    def feasible(self, targets: ArrayLike, approaches: ArrayLike) -> NDArray[np.bool_]:
        """Cheap geometric pre-check for many touches, before a strategy chooses
        (:func:`sim.reach.feasible_lines`: pre-approach point above the table, the
        arm's wrist clear of it). True does not promise the arm can reach."""
        return feasible_lines(self.grid, self._frame(), targets, approaches,
                              standoff=self.standoff, tip_radius=self.tip_radius,
                              arm=self.scene.fingertip == Fingertip.ARM, wrist=self.wrist,
                              unreachable=self.unreachable, reach=self.reach_map)  # fmt: skip

    def _frame(self) -> NDArray[np.float64]:
        """The object -> world pose a touch's line is placed with (4, 4)."""
        return self.scene.object_pose() if self.track_object else self.grid_pose

    def _line_world(
        self, target: ArrayLike, approach: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], float, NDArray[np.float64]]:
        """(entry point world, unit direction world, length inside the grid box (m), grid pose)."""
        g = self.grid
        entry_u, a = approach_line(g.shape, np.asarray(target), np.asarray(approach, dtype=float))
        s = np.asarray(g.shape, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            tf = np.where(a > 0, (s - entry_u) / a, np.where(a < 0, -entry_u / a, np.inf))
        length = float(tf.min()) * g.pitch
        pose = self._frame()
        p = pose[:3, :3] @ g.from_voxel_coords(entry_u) + pose[:3, 3]
        dw = pose[:3, :3] @ a
        return p, dw / np.linalg.norm(dw), length, pose

    def _waypoints(self, length: float) -> tuple[NDArray[np.float64], float]:
        """Arc lengths of the waypoints from the pre-approach point, and where the slow part starts."""
        s_fine = max(self.standoff - self.tip_radius - 0.002, 0.0)
        s_end = self.standoff + length
        wps = np.concatenate(
            [
                np.arange(self.fast_step_m, s_fine, self.fast_step_m),
                np.arange(s_fine, s_end, self.step_m),
                [s_end],
            ]
        )
        return wps[wps > 1e-9], s_fine

    def _touch(self, target: ArrayLike, approach: ArrayLike) -> _TouchResult:
        s, d, drv = self.scene, self.data, self.driver
        entry, direction, length, pose = self._line_world(target, approach)
        pre = entry - self.standoff * direction
        dt = float(self.model.opt.timestep)
        tol = {"position_tol": self.position_tol, "angle_tol": self.angle_tol}
        if pre[2] < self.tip_radius:
            # approached from under the table: the fingertip cannot even be put there
            return (
                Outcome.UNREACHABLE,
                None,
                None,
                {"reason": "pre-approach point under the table top"},
            )
        reach = drv.start(pre, direction, **tol)
        info: dict[str, Any] = dict(reach.errors)
        if not reach.ok:
            return (
                Outcome.UNREACHABLE,
                None,
                None,
                {**info, "reason": "no IK solution for the pre-approach pose"},
            )
        q_prev = reach.command
        drv.place(q_prev)
        hit = penetration(s)
        if hit:  # the pose exists but is not collision-free: the fingertip cannot be put there
            drv.park()
            return (
                Outcome.UNREACHABLE,
                None,
                None,
                {**info, "reason": f"pre-approach pose in collision: {hit}"},
            )

        wps, s_fine = self._waypoints(length)
        waypoint_q: list[NDArray[np.float64]] = [q_prev]
        watch = TouchWatch(s, self.force_threshold, self._sensor(direction))
        s_prev = 0.0
        warn0 = warning_count(s)
        for s_k in wps:
            reach = drv.follow(q_prev, pre + s_k * direction, direction, **tol)
            if not reach.ok:
                watch.result = (
                    Outcome.UNREACHABLE,
                    {
                        "reason": f"IK cannot follow the line {1000 * (s_k - self.standoff):.1f} mm past the grid entry",
                        **reach.errors,
                    },
                )
                break
            q_k = reach.command
            speed = self.fast_speed if s_k <= s_fine + 1e-9 else self.speed
            n_sub = max(1, int(round((s_k - s_prev) / (speed * dt))))
            cmd = drv.sweep(q_prev, q_k, n_sub, watch)
            check_warnings(s, warn0)
            waypoint_q.append(q_k if watch.result is None else cmd)
            q_prev = q_k
            s_prev = s_k
            if watch.result is not None:
                break
        if watch.result is None:
            # let the lagging servos finish the line, still watching the contacts
            for _ in range(int(FINISH_S / dt)):
                step(s)
                if watch():
                    break
        outcome, more = watch.result if watch.result is not None else (Outcome.MISS, {})
        info.update(more)
        info["touch_sensor_N"] = float(d.sensordata[s.touch_adr])
        info["max_tip_force_N"] = float(watch.max_force)

        inv_r, inv_t = pose[:3, :3].T, pose[:3, 3]
        sampled, margin = filtered_path(watch.samples, self.sensing.path_filter_steps)
        pts_obj = (sampled - inv_t) @ inv_r.T
        contact_voxel = None
        path = None
        if outcome == Outcome.CONTACT:
            c = watch.contact
            assert c is not None and c.point is not None
            cp_world = c.point
            cp_obj = inv_r @ (cp_world - inv_t)
            info["contact_point"] = cp_obj.tolist()
            info["contact_point_world"] = cp_world.tolist()
            normal = c.normal if c.normal is not None else -direction
            info["contact_normal"] = (inv_r @ normal).tolist()
            cv = self.grid.points_to_indices(cp_obj)
            if not bool(self.grid.contains(cv)):
                outcome = Outcome.OBSTRUCTED
                info["reason"] = "contact point outside the grid " + (
                    "(a false alarm of the sensing: no fingertip-object contact)"
                    if info.get("false_alarm")
                    else "(the object moved)"
                )
            else:
                contact_voxel = cv
            if self._snapshots is not None:
                touch_no, attempt = self._label
                info["snapshot"] = self._snapshots.take(d, cp_world, touch_no, attempt)
        radius = (self.tip_radius - margin) / self.grid.pitch
        u = self.grid.to_voxel_coords(pts_obj)
        doubt = implausible(outcome, watch, self.force_threshold)
        if doubt:  # the fingertip went into the object: free space only up to where it met it
            outcome, contact_voxel = Outcome.UNSTABLE, None
            info["reason"] = f"{doubt}: free space kept only up to where it met the object"
            met = watch.first_met if watch.first_met is not None else len(u)
            path = path_voxels(u[: max(met, 1)], self.grid.shape, max_distance=radius)
        elif outcome in (Outcome.CONTACT, Outcome.MISS, Outcome.OBSTRUCTED):
            # the fingertip's swept path is free of the object whatever stopped it
            # (the object, the table, or another link), so it is observed empty
            path = path_voxels(u, self.grid.shape, max_distance=radius)
            if contact_voxel is not None and len(path):
                path = path[np.any(path != contact_voxel, axis=1)]
            if watch.motion_began is not None:  # only what was swept before the object moved
                before = u[: max(watch.motion_began, 1)]
                info["_path_before_motion"] = path_voxels(before, self.grid.shape, radius)
        if self._film is not None:
            touch_no, attempt = self._label
            target_world = (
                pose[:3, :3] @ self.grid.indices_to_points(np.asarray(target)) + pose[:3, 3]
            )
            self._film.frame(
                d,
                entry=entry,
                direction=direction,
                target=target_world,
                contact=None
                if outcome != Outcome.CONTACT
                else np.asarray(info["contact_point_world"]),
                caption=f"touch {touch_no} (attempt {attempt}): {outcome}",
            )
        info["retract_ok"] = self._retract(waypoint_q, pre)
        return outcome, path, contact_voxel, info

    def _sensor(self, direction: NDArray[np.float64]) -> Sensor:
        """This touch's sensor: noise drawn from (seed, touch, attempt, probe call)."""
        touch_no, attempt = self._label
        rng = np.random.default_rng((self.sensing.seed, touch_no, attempt, self.n_touches))
        forward = None
        if isinstance(self.driver, ArmDriver):
            ik = self.driver.ik

            def forward(q: NDArray[np.float64]) -> NDArray[np.float64]:
                return ik.forward(q)[0]

        return Sensor(self.scene, self.sensing, self.force_threshold, rng, direction, forward)

    def _retract(self, waypoint_q: list[NDArray[np.float64]], pre: NDArray[np.float64]) -> bool:
        """Move back through the waypoints to the pre-approach pose; True if it got there cleanly."""
        self.driver.retract(waypoint_q, speed=self.fast_speed)
        ok = True
        if penetration(self.scene, depth=5e-4):
            ok = False
        if np.linalg.norm(self.scene.tip_position() - pre) > 3 * self.position_tol:
            ok = False
        return ok

    def close(self) -> None:
        if self.reach_map is not None:
            self.reach_map.save()
        if self._snapshots is not None:
            self._snapshots.close()
            self._snapshots = None
        if self._film is not None:
            if self._film.frames:
                self.info["video"] = str(self._film.save())
            self._film.close()
            self._film = None
