"""The physical probe: a MuJoCo fingertip, driven by mink IK along the touch line, that really touches.

Frames. The grid lives in the object's frame. The robot does not track the
object: the object-frame -> world transform used for every touch is the
object's pose after it settled, captured before the first touch, so a pushed
object shows up as error. With ``track_object=True`` the current pose is used
before each touch instead (perfect tracking).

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
   The floating fingertip's mocap target moves instead. MuJoCo steps the
   dynamics; after every physics step the contacts are read with
   ``mj_contactForce``:
   * fingertip-object normal force > ``force_threshold`` -> ``contact``;
   * any other link (stylus included) touching the object, or anything of the
     robot touching the table, with force > threshold -> ``obstructed``;
   * IK can no longer keep the fingertip on the line -> ``unreachable``;
   * NaN / huge accelerations or velocities, MuJoCo warnings -> ``unstable``
     (the state is restored to before the touch);
   * the fingertip centre passes the grid's far side -> ``miss``.
4. Contact point: the force-weighted mean of the fingertip-object contact
   positions (the point on the object surface, not the sphere centre), in the
   object frame the grid is attached to; its voxel is the contact voxel.
   Path: the fingertip centre from forward kinematics at every physics step,
   voxelised segment by segment (DDA); a path voxel is kept only if its centre
   was inside the fingertip sphere (certainly empty), and never equal to the
   contact voxel. An ``obstructed`` touch keeps the path it swept before the
   obstruction (empty whatever stopped it); ``unreachable`` and ``unstable`` carry no voxels.
5. Retract back along the line to the pre-approach pose.

Extras: ``contact_point`` (object frame, m), ``contact_point_world``, ``contact_normal``,
``force`` (N), ``object_displacement_mm`` / ``object_rotation_deg`` (pose change of a free
object during this touch), ``object_drift_mm`` (current pose vs the grid's pose),
``sim_time_s``, ``wall_time_s``, ``retract_ok``, ``reason`` for failures, ``snapshot``.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from core.errors import ConfigError, ProbeError, TactileGlancesError
from core.geometry import approach_line
from core.grid import Grid
from core.objects import ObjectMesh
from core.observation import Observation, Outcome
from sim.arm import ArmIK
from sim.decompose import Decomposition, decompose
from sim.scene import Scene, build_scene, default_home_guess
from sim.voxels import path_voxels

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


class _Unstable(Exception):
    pass


class PhysicalProbe:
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
        snapshot_dir: If set, an offscreen render at each contact is written there (EGL).
        coacd: Options for :func:`sim.decompose.decompose` (threshold, max_convex_hull, seed, timeout_s).
        base_distance: Arm base distance from the object centre, metres.
        base_yaw: Where the base stands around the object (rad, 0 = on the -x side).
    """

    name = "physical"

    def __init__(
        self,
        obj: ObjectMesh,
        grid: Grid,
        fingertip: str = "arm",
        object_mode: str = "fixed",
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
        snapshot_dir: str | os.PathLike | None = None,
        coacd: dict[str, Any] | None = None,
        base_distance: float = 0.5,
        base_yaw: float = 0.0,
    ) -> None:
        if not force_threshold > 0:
            raise ConfigError(
                f"force_threshold must be a positive force in N, got {force_threshold!r}"
            )
        if not 0 < step_m <= 0.01 or not 0 < fast_step_m <= 0.05:
            raise ConfigError(
                f"step_m must be in (0, 0.01] m and fast_step_m in (0, 0.05] m, got {step_m!r}, {fast_step_m!r}"
            )
        if not 0 < speed_m_s <= 1.0 or not 0 < fast_speed_m_s <= 2.0:
            raise ConfigError(
                f"speeds must be positive m/s (<= 1 inside the grid), got {speed_m_s!r}, {fast_speed_m_s!r}"
            )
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
        self.angle_tol = np.deg2rad(float(angle_tol_deg))
        if decomposition is None:
            decomposition = decompose(obj.mesh, **(coacd or {}))
        self.decomposition = decomposition
        self.scene: Scene = build_scene(
            obj,
            decomposition,
            fingertip,
            object_mode,
            tip_radius,
            base_distance=base_distance,
            base_yaw=base_yaw,
        )
        s = self.scene
        self.model, self.data = s.model, s.data
        self.tip_radius = s.tip_radius
        self.ik: ArmIK | None = None
        self._down = np.array([0.0, 0.0, -1.0])
        if fingertip == "arm":
            self.ik = ArmIK(s.ik_model, default_home_guess())
            r = self.ik.solve(default_home_guess(), s.home_tip, self._down, max_iters=200)
            s.home_q = r.q
            self.ik.set_home(r.q)
            self._last_q = r.q.copy()
        self._park()
        if object_mode == "free":
            self._run_free(0.6)
        mujoco.mj_forward(self.model, self.data)
        self.grid_pose = s.object_pose()
        self._state_size = mujoco.mj_stateSize(self.model, mujoco.mjtState.mjSTATE_INTEGRATION)
        self.snapshot_dir = Path(snapshot_dir) if snapshot_dir is not None else None
        self._renderer = None
        if self.snapshot_dir is not None:
            try:
                self._renderer = mujoco.Renderer(self.model, 480, 640)
            except Exception as exc:  # no GL context: a configuration problem, say so
                raise ProbeError(
                    f"snapshots need offscreen OpenGL (MUJOCO_GL={os.environ.get('MUJOCO_GL', '')!r}); "
                    f"could not create a renderer: {exc}"
                ) from exc
            self.snapshot_dir.mkdir(parents=True, exist_ok=True)
        self.n_touches = 0
        self.info: dict[str, Any] = {
            "decomposition": decomposition.summary(),
            "fingertip": fingertip,
            "object_mode": object_mode,
            "tip_radius_m": self.tip_radius,
            "timestep_s": float(self.model.opt.timestep),
        }

    # ------------------------------------------------------------------ state helpers
    def _get_state(self) -> NDArray[np.float64]:
        st = np.empty(self._state_size)
        mujoco.mj_getState(self.model, self.data, st, mujoco.mjtState.mjSTATE_INTEGRATION)
        return st

    def _set_state(self, st: NDArray[np.float64]) -> None:
        mujoco.mj_setState(self.model, self.data, st, mujoco.mjtState.mjSTATE_INTEGRATION)
        mujoco.mj_forward(self.model, self.data)

    def _place_tip(self, q_or_pos: NDArray[np.float64]) -> None:
        """Put the arm at joint angles (or the floating tip at a position), at rest."""
        s, d = self.scene, self.data
        if s.fingertip == "arm":
            d.qpos[s.arm_qpos] = q_or_pos
            d.qvel[s.arm_dof] = 0.0
            d.qpos[s.tip_free_qpos] = 0.0
            d.qvel[s.tip_free_dof] = 0.0
            d.ctrl[:] = q_or_pos
        else:
            d.mocap_pos[s.mocap] = q_or_pos
            d.mocap_quat[s.mocap] = [1.0, 0.0, 0.0, 0.0]
            d.qpos[s.tip_free_qpos : s.tip_free_qpos + 3] = q_or_pos
            d.qpos[s.tip_free_qpos + 3 : s.tip_free_qpos + 7] = [1.0, 0.0, 0.0, 0.0]
            d.qvel[s.tip_free_dof : s.tip_free_dof + 6] = 0.0
        mujoco.mj_forward(self.model, d)

    def _park(self) -> None:
        s = self.scene
        self._place_tip(s.home_q if s.fingertip == "arm" else s.home_tip)

    def _run_free(self, seconds: float) -> None:
        n = int(round(seconds / self.model.opt.timestep))
        for _ in range(n):
            mujoco.mj_step(self.model, self.data)

    # ------------------------------------------------------------------ contacts
    def _contacts(
        self,
    ) -> tuple[float, NDArray[np.float64] | None, NDArray[np.float64] | None, float, str]:
        """(tip-object force, contact point, normal, worst obstruction force, its description)."""
        d, s = self.data, self.scene
        n = d.ncon
        if n == 0:
            return 0.0, None, None, 0.0, ""
        geoms = d.contact.geom[:n]
        rel = np.flatnonzero(s.robot_geom[geoms].any(axis=1))
        if rel.size == 0:
            return 0.0, None, None, 0.0, ""
        f6 = np.zeros(6)
        tip_f = 0.0
        pts = np.zeros(3)
        nrm = np.zeros(3)
        obs_f = 0.0
        obs_what = ""
        for i in rel:
            g1, g2 = int(geoms[i, 0]), int(geoms[i, 1])
            mujoco.mj_contactForce(self.model, d, int(i), f6)
            fn = float(f6[0])
            robot, other = (g1, g2) if s.robot_geom[g1] else (g2, g1)
            if robot == s.tip_geom and s.object_geom[other]:
                tip_f += fn
                pts += fn * d.contact.pos[i]
                # frame row 0 is the normal, pointing from geom1 to geom2; make it point out of the object
                normal = d.contact.frame[i][:3]
                nrm += fn * (normal if other == g1 else -normal)
            elif fn > obs_f:
                obs_f = fn
                obs_what = f"{self.model.geom(robot).name} touched {self.model.geom(other).name}"
        if tip_f > 0:
            return tip_f, pts / tip_f, nrm / max(np.linalg.norm(nrm), 1e-12), obs_f, obs_what
        return 0.0, None, None, obs_f, obs_what

    def _penetrating(self, depth: float = 1e-4) -> str:
        """Description of a robot geom penetrating the environment by more than ``depth`` m, or ""."""
        d, s = self.data, self.scene
        n = d.ncon
        if n == 0:
            return ""
        geoms = d.contact.geom[:n]
        bad = np.flatnonzero(s.robot_geom[geoms].any(axis=1) & (d.contact.dist[:n] < -depth))
        if bad.size == 0:
            return ""
        g1, g2 = (int(g) for g in geoms[bad[0]])
        return f"{self.model.geom(g1).name} in collision with {self.model.geom(g2).name}"

    def _step(self) -> None:
        d = self.data
        before = d.warning[_BAD_QACC].number
        mujoco.mj_step(self.model, d)
        if d.warning[_BAD_QACC].number != before:
            raise _Unstable("MuJoCo reported NaN/Inf/huge accelerations (simulation reset)")
        v = d.qvel
        if not np.all(np.isfinite(v)) or (v.size and np.max(np.abs(v)) > _MAX_QVEL):
            raise _Unstable("velocities diverged")

    def _warning_count(self) -> int:
        return int(sum(self.data.warning[w].number for w in _OTHER_WARNINGS))

    def _check_warnings(self, before: int) -> None:
        if self._warning_count() != before:
            raise _Unstable("MuJoCo warned (bad qpos/qvel, or contact/constraint buffer full)")

    # ------------------------------------------------------------------ the touch
    def touch(
        self, target: ArrayLike, approach: ArrayLike, start: ArrayLike | None = None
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
        except TactileGlancesError:
            raise
        except _Unstable as exc:
            self._set_state(state0)
            self._park()
            outcome, path, contact, more = Outcome.UNSTABLE, None, None, {"reason": str(exc)}
        except (FloatingPointError, mujoco.FatalError, ValueError) as exc:  # defensive
            self._set_state(state0)
            self._park()
            outcome, path, contact, more = (
                Outcome.UNSTABLE,
                None,
                None,
                {"reason": f"{type(exc).__name__}: {exc}"},
            )
        extras.update(more)
        pose_after = self.scene.object_pose()
        dp = pose_after[:3, 3] - pose_before[:3, 3]
        rel = pose_before[:3, :3].T @ pose_after[:3, :3]
        ang = np.degrees(np.arccos(np.clip((np.trace(rel) - 1) / 2, -1.0, 1.0)))
        drift = np.linalg.norm(pose_after[:3, 3] - self.grid_pose[:3, 3])
        extras["object_displacement_mm"] = float(1000 * np.linalg.norm(dp))
        extras["object_rotation_deg"] = float(ang)
        extras["object_drift_mm"] = float(1000 * drift)
        extras["sim_time_s"] = float(self.data.time - sim0)
        extras["wall_time_s"] = float(time.perf_counter() - wall0)
        self.n_touches += 1
        if path is None:
            path = np.zeros((0, 3), dtype=np.int64)
        return Observation(path, contact, outcome, extras)

    def feasible(self, targets: ArrayLike, approaches: ArrayLike) -> NDArray[np.bool_]:
        """Cheap geometric pre-check for many touches: False where the pre-approach point
        lies under the table top (such a touch always comes back ``unreachable``).

        Args:
            targets: (M, 3) target voxel indices; approaches: (M, 3) unit approach vectors.

        Returns:
            (M,) bool. True does not promise the arm can reach (that needs the IK).
        """
        from core.geometry import approach_lines

        t = np.asarray(targets).reshape(-1, 3)
        entry_u, a = approach_lines(
            self.grid.shape, t, np.asarray(approaches, dtype=float).reshape(-1, 3)
        )
        pose = self.scene.object_pose() if self.track_object else self.grid_pose
        p = self.grid.from_voxel_coords(entry_u) @ pose[:3, :3].T + pose[:3, 3]
        d = a @ pose[:3, :3].T
        pre = p - self.standoff * d
        return pre[:, 2] >= self.tip_radius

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
        pose = self.scene.object_pose() if self.track_object else self.grid_pose
        p = pose[:3, :3] @ g.from_voxel_coords(entry_u) + pose[:3, 3]
        dw = pose[:3, :3] @ a
        return p, dw / np.linalg.norm(dw), length, pose

    def _seeds(self, point: NDArray[np.float64]) -> list[NDArray[np.float64]]:
        s = self.scene
        home = s.home_q.copy()
        base = self.model.body("arm_base")
        bpos = self.data.xpos[base.id]
        yaw = np.arctan2(point[1] - bpos[1], point[0] - bpos[0])
        toward = home.copy()
        toward[0] = yaw
        over = toward.copy()
        over[1:] = [0.9, 0.9, 0.0, -0.4, 0.0]  # reaching over, stylus pointing back at the base
        return [self._last_q, home, toward, over]

    def _touch(
        self, target: ArrayLike, approach: ArrayLike
    ) -> tuple[Outcome, NDArray[np.int64] | None, NDArray[np.int64] | None, dict[str, Any]]:
        s, d, m = self.scene, self.data, self.model
        entry, D, length, pose = self._line_world(target, approach)
        pre = entry - self.standoff * D
        info: dict[str, Any] = {}
        arm = s.fingertip == "arm"
        dt = float(m.opt.timestep)
        if pre[2] < self.tip_radius:
            # approached from under the table: the fingertip cannot even be put there
            return (
                Outcome.UNREACHABLE,
                None,
                None,
                {"reason": "pre-approach point under the table top"},
            )

        if arm:
            assert self.ik is not None
            r = self.ik.solve_from_seeds(
                self._seeds(pre), pre, D, self.position_tol / 2, self.angle_tol / 2
            )
            info["ik_position_error_mm"] = 1000 * r.position_error
            info["ik_angle_error_deg"] = float(np.degrees(r.angle_error))
            if not r.ok(self.position_tol, self.angle_tol):
                return (
                    Outcome.UNREACHABLE,
                    None,
                    None,
                    {**info, "reason": "no IK solution for the pre-approach pose"},
                )
            q_prev = r.q
            self._place_tip(q_prev)
        else:
            q_prev = pre.copy()
            self._place_tip(pre)
        hit = self._penetrating()
        if hit:  # the pose exists but is not collision-free: the fingertip cannot be put there
            self._park()
            return (
                Outcome.UNREACHABLE,
                None,
                None,
                {**info, "reason": f"pre-approach pose in collision: {hit}"},
            )

        # waypoints (arc length from the pre-approach point)
        s_fine = max(self.standoff - self.tip_radius - 0.002, 0.0)
        s_end = self.standoff + length
        wps = np.concatenate(
            [
                np.arange(self.fast_step_m, s_fine, self.fast_step_m),
                np.arange(s_fine, s_end, self.step_m),
                [s_end],
            ]
        )
        wps = wps[wps > 1e-9]
        waypoint_q: list[NDArray[np.float64]] = [q_prev]
        samples = [d.site_xpos[s.tip_site].copy()]
        s_prev = 0.0
        result: tuple[Outcome, dict[str, Any]] | None = None
        max_f = 0.0
        warn0 = self._warning_count()
        for s_k in wps:
            p_k = pre + s_k * D
            if arm:
                assert self.ik is not None
                r = self.ik.solve(q_prev, p_k, D, max_iters=8)
                if not r.ok(self.position_tol, self.angle_tol):
                    result = (
                        Outcome.UNREACHABLE,
                        {
                            "reason": f"IK cannot follow the line {1000 * (s_k - self.standoff):.1f} mm past the grid entry",
                            "ik_position_error_mm": 1000 * r.position_error,
                            "ik_angle_error_deg": float(np.degrees(r.angle_error)),
                        },
                    )
                    break
                q_k = r.q
            else:
                q_k = p_k
            speed = self.fast_speed if s_k <= s_fine + 1e-9 else self.speed
            n_sub = max(1, int(round((s_k - s_prev) / (speed * dt))))
            for j in range(1, n_sub + 1):
                cmd = q_prev + (q_k - q_prev) * (j / n_sub)
                if arm:
                    d.ctrl[:] = cmd
                else:
                    d.mocap_pos[s.mocap] = cmd
                self._step()
                samples.append(d.site_xpos[s.tip_site].copy())
                result, max_f = self._watch_contacts(max_f)
                if result is not None:
                    break
            self._check_warnings(warn0)
            waypoint_q.append(q_k if result is None else cmd)
            q_prev = q_k
            s_prev = s_k
            if result is not None:
                break
        if result is None:
            # let the lagging servos finish the line, still watching the contacts
            for _ in range(int(0.05 / dt)):
                self._step()
                samples.append(d.site_xpos[s.tip_site].copy())
                result, max_f = self._watch_contacts(max_f)
                if result is not None:
                    break
        if result is None:
            result = (Outcome.MISS, {})
        outcome, more = result
        info.update({k: v for k, v in more.items() if k not in ("cp", "cn")})
        info["touch_sensor_N"] = float(d.sensordata[s.touch_adr])
        # a miss with max_tip_force_N > 0 pushed something lighter than the threshold out of the way
        info["max_tip_force_N"] = float(max_f)

        inv_r, inv_t = pose[:3, :3].T, pose[:3, 3]
        pts_obj = (np.asarray(samples) - inv_t) @ inv_r.T
        contact_voxel = None
        path = None
        if outcome == Outcome.CONTACT:
            cp_world = more["cp"]
            cp_obj = inv_r @ (cp_world - inv_t)
            info["contact_point"] = cp_obj.tolist()
            info["contact_point_world"] = cp_world.tolist()
            info["contact_normal"] = (inv_r @ more["cn"]).tolist()
            cv = self.grid.points_to_indices(cp_obj)
            if not bool(self.grid.contains(cv)):
                outcome = Outcome.OBSTRUCTED
                info["reason"] = "contact point outside the grid (the object moved)"
            else:
                contact_voxel = cv
            if self._renderer is not None:
                info["snapshot"] = self._snapshot(cp_world)
        if outcome in (Outcome.CONTACT, Outcome.MISS, Outcome.OBSTRUCTED):
            # the fingertip's swept path is free of the object whatever stopped it
            # (the object, the table, or another link), so it is observed empty
            u = self.grid.to_voxel_coords(pts_obj)
            pv = path_voxels(u, self.grid.shape, max_distance=self.tip_radius / self.grid.pitch)
            if contact_voxel is not None and len(pv):
                pv = pv[np.any(pv != contact_voxel, axis=1)]
            path = pv
        info["retract_ok"] = self._retract(waypoint_q, pre)
        return outcome, path, contact_voxel, info

    def _watch_contacts(self, max_f: float) -> tuple[tuple[Outcome, dict[str, Any]] | None, float]:
        """After one physics step: ``(result or None, running max fingertip force N)``.

        An obstruction (another link or the table) above the threshold ends the
        touch as ``obstructed``; otherwise a fingertip-object force above it ends
        it as ``contact``.
        """
        tip_f, cp, cn, obs_f, obs_what = self._contacts()
        max_f = max(max_f, tip_f)
        if obs_f > self.force_threshold:
            return (Outcome.OBSTRUCTED, {"reason": obs_what, "obstruction_force": obs_f}), max_f
        if tip_f > self.force_threshold:
            return (Outcome.CONTACT, {"force": tip_f, "cp": cp, "cn": cn}), max_f
        return None, max_f

    def _retract(self, waypoint_q: list[NDArray[np.float64]], pre: NDArray[np.float64]) -> bool:
        """Move back through the waypoints to the pre-approach pose; True if it got there cleanly."""
        s, d, m = self.scene, self.data, self.model
        arm = s.fingertip == "arm"
        dt = float(m.opt.timestep)
        ok = True
        cur = d.ctrl.copy() if arm else d.mocap_pos[s.mocap].copy()
        back = waypoint_q[::-1]
        # fewer, longer segments: every 5th waypoint is enough on the way back
        back = back[::5] + ([back[-1]] if (len(back) - 1) % 5 else [])
        for q in back:
            if arm:
                assert self.ik is not None
                dist = np.linalg.norm(self.ik.forward(q)[0] - self.ik.forward(cur)[0])
            else:
                dist = float(np.linalg.norm(q - cur))
            n_sub = max(1, int(round(dist / (self.fast_speed * dt))))
            for j in range(1, n_sub + 1):
                cmd = cur + (q - cur) * (j / n_sub)
                if arm:
                    d.ctrl[:] = cmd
                else:
                    d.mocap_pos[s.mocap] = cmd
                self._step()
            cur = q
        for _ in range(int(0.02 / dt)):
            self._step()
        if self._penetrating(depth=5e-4):
            ok = False
        if np.linalg.norm(d.site_xpos[s.tip_site] - pre) > 3 * self.position_tol:
            ok = False
        if arm:
            self._last_q = waypoint_q[0].copy()
        return ok

    # ------------------------------------------------------------------ rendering
    def _snapshot(self, lookat: NDArray[np.float64]) -> str:
        assert self._renderer is not None and self.snapshot_dir is not None
        cam = mujoco.MjvCamera()
        cam.lookat[:] = lookat
        cam.distance = 0.35
        cam.azimuth = 135.0
        cam.elevation = -25.0
        self._renderer.update_scene(self.data, camera=cam)
        img = self._renderer.render()
        from PIL import Image

        path = self.snapshot_dir / f"touch_{self.n_touches:04d}.png"
        tmp = path.with_suffix(".tmp.png")
        Image.fromarray(img).save(tmp)
        os.replace(tmp, path)
        return str(path)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
