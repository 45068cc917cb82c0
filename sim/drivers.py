"""What carries the fingertip: the arm (mink IK, position servos) or a floating fingertip (mocap weld).

Both drivers are behind one small interface (:class:`Driver`), so the probe
never asks which one it has. A *command* is what the driver's actuators
track: the arm's six joint angles (rad), or the floating fingertip's mocap
target position (world, m).

* :meth:`Driver.start` / :meth:`Driver.follow`: the command that puts the
  fingertip centre at a point with the stylus along a direction (the
  pre-approach pose; the next waypoint, warm-started from the last);
* :meth:`Driver.place`: put the fingertip there at rest (no dynamics: the
  free-space transfer between touches is not simulated);
* :meth:`Driver.sweep`: interpolate the command from one to another over a
  number of physics steps, watching after each step (approach and retract);
* :meth:`Driver.retract`: back along the waypoints of a touch;
* :meth:`Driver.park`: to the home pose.
"""

from __future__ import annotations

import abc
from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import NDArray

from core.choices import Fingertip
from core.errors import ConfigError
from sim.arm import ArmIK
from sim.contacts import step
from sim.reach import Wrist, roll_frame
from sim.scene import Scene

#: The arm's home pose has the stylus pointing straight down.
_DOWN = np.array([0.0, 0.0, -1.0])
#: Simulated seconds the fingertip is left to come to rest after a retract.
RETRACT_SETTLE_S = 0.02
#: On the way back every n-th waypoint is enough (fewer, longer segments).
RETRACT_EVERY = 5


@dataclass(frozen=True)
class Reach:
    """A command for a fingertip pose, and how well it reaches the pose.

    Attributes:
        command: Joint angles (arm) or mocap position (floating).
        ok: Within the position and angle tolerances.
        errors: The IK errors to record (``ik_position_error_mm``, ``ik_angle_error_deg``;
            empty for the floating fingertip, which always reaches).
    """

    command: NDArray[np.float64]
    ok: bool = True
    errors: dict[str, float] = field(default_factory=dict)


class Driver(abc.ABC):
    """Puts the fingertip on the touch line and moves it along (see module docstring)."""

    def __init__(self, scene: Scene) -> None:
        self.scene = scene
        #: the arm's wrist points (:func:`sim.reach.wrist_from_model`, set by the probe): an
        #: attached arm takes the roll about the stylus that keeps them highest
        self.wrist: Wrist | None = None

    @abc.abstractmethod
    def start(
        self,
        point: NDArray[np.float64],
        direction: NDArray[np.float64],
        *,
        position_tol: float,
        angle_tol: float,
    ) -> Reach:
        """The command for the pre-approach pose (fingertip at ``point``, stylus along ``direction``)."""

    @abc.abstractmethod
    def follow(
        self,
        previous: NDArray[np.float64],
        point: NDArray[np.float64],
        direction: NDArray[np.float64],
        *,
        position_tol: float,
        angle_tol: float,
    ) -> Reach:
        """The command for the next waypoint, starting from the ``previous`` command."""

    @abc.abstractmethod
    def place(self, command: NDArray[np.float64]) -> None:
        """Put the fingertip at ``command``, at rest."""

    @abc.abstractmethod
    def park(self) -> None:
        """Put the fingertip at its home pose, at rest."""

    @abc.abstractmethod
    def command(self, command: NDArray[np.float64]) -> None:
        """Set the actuators' target to ``command``."""

    @abc.abstractmethod
    def current(self) -> NDArray[np.float64]:
        """A copy of the current command."""

    @abc.abstractmethod
    def tip_distance(self, a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
        """Distance (m) between the fingertip centres at commands ``a`` and ``b``."""

    def sweep(
        self,
        start: NDArray[np.float64],
        end: NDArray[np.float64],
        n_steps: int,
        after_step: Callable[[], bool] | None = None,
    ) -> NDArray[np.float64]:
        """Command ``start -> end`` linearly over ``n_steps`` physics steps; return the last command.

        ``after_step()`` runs after every step; when it returns True the sweep stops there.
        """
        cmd = start
        for j in range(1, n_steps + 1):
            cmd = start + (end - start) * (j / n_steps)
            self.command(cmd)
            step(self.scene)
            if after_step is not None and after_step():
                break
        return cmd

    def retract(self, waypoints: list[NDArray[np.float64]], *, speed: float) -> None:
        """Back through the touch's ``waypoints`` (commands, first = pre-approach) at ``speed`` m/s."""
        dt = float(self.scene.model.opt.timestep)
        cur = self.current()
        back = waypoints[::-1]
        every = RETRACT_EVERY
        back = back[::every] + ([back[-1]] if (len(back) - 1) % every else [])
        for q in back:
            n_steps = max(1, int(round(self.tip_distance(q, cur) / (speed * dt))))
            self.sweep(cur, q, n_steps)
            cur = q
        for _ in range(int(RETRACT_SETTLE_S / dt)):
            step(self.scene)


#: Extra IK seeds of an attached arm (random postures within its limits, drawn once).
SEED_BANK = 6


class ArmDriver(Driver):
    """The 6-DoF arm: mink IK on a kinematic copy, joint targets tracked by position servos.

    On construction the home pose is solved (fingertip at ``scene.home_tip``,
    stylus down) and stored in ``scene.home_q``.
    """

    def __init__(self, scene: Scene) -> None:
        super().__init__(scene)
        assert scene.ik_model is not None
        self.ik = ArmIK(scene.ik_model, scene.home_guess)
        r = self.ik.solve(scene.home_guess, scene.home_tip, _DOWN, max_iters=200)
        scene.home_q = r.q
        self.ik.set_home(r.q)
        self._last_q = r.q.copy()
        tip = self.ik.forward(r.q)[0]
        base = scene.base_position
        self._home_yaw = float(np.arctan2(tip[1] - base[1], tip[0] - base[0]))
        # an attached arm's extra IK seeds: postures drawn once, uniformly within its limits
        lo = np.where(np.isfinite(self.ik.lower), self.ik.lower, -np.pi)
        hi = np.where(np.isfinite(self.ik.upper), self.ik.upper, np.pi)
        rng = np.random.default_rng(0)
        self._bank = [rng.uniform(lo, hi) for _ in range(SEED_BANK if scene.arm else 0)]

    @staticmethod
    def _errors(position_error: float, angle_error: float) -> dict[str, float]:
        return {
            "ik_position_error_mm": 1000 * position_error,
            "ik_angle_error_deg": float(np.degrees(angle_error)),
        }

    def _seeds(self, point: NDArray[np.float64]) -> list[NDArray[np.float64]]:
        """IK seeds for a pre-approach pose: the last one, home, home turned toward the point, reaching over."""
        s = self.scene
        home = s.home_q.copy()
        if s.arm is None:
            bpos = s.data.xpos[s.model.body("arm_base").id]
        else:
            bpos = s.base_position
        yaw = np.arctan2(point[1] - bpos[1], point[0] - bpos[0])
        toward = home.copy()
        if s.arm is not None:  # the base joint turns the home pose from where it points
            toward[0] = home[0] + yaw - self._home_yaw
            bank = [q.copy() for q in self._bank]
            for q in bank:  # the seed bank's postures, turned to face the point
                q[0] = toward[0]
            return [self._last_q, home, toward, *bank]
        toward[0] = yaw
        over = toward.copy()
        over[1:] = [0.9, 0.9, 0.0, -0.4, 0.0]  # reaching over, stylus pointing back at the base
        return [self._last_q, home, toward, over]

    def start(
        self,
        point: NDArray[np.float64],
        direction: NDArray[np.float64],
        *,
        position_tol: float,
        angle_tol: float,
        fixed_seeds: bool = False,
    ) -> Reach:
        """IK for a pre-approach pose; ``fixed_seeds``: without the run's last solution as the
        first seed (the same answer whatever came before: the reach map's)."""
        orientation = None
        if self.scene.arm is not None and self.wrist is not None:  # the roll that lifts the wrist
            roll = self.wrist.margin(np.array([point[2]]), np.array([direction[2]]))[1][0]
            orientation = roll_frame(direction, float(roll))
        seeds = self._seeds(point)
        r = self.ik.solve_from_seeds(
            seeds[1:] if fixed_seeds else seeds,
            point,
            direction,
            orientation=orientation,
            position_tol=position_tol / 2,
            angle_tol=angle_tol / 2,
        )
        return Reach(
            r.q, r.ok(position_tol, angle_tol), self._errors(r.position_error, r.angle_error)
        )

    def follow(
        self,
        previous: NDArray[np.float64],
        point: NDArray[np.float64],
        direction: NDArray[np.float64],
        *,
        position_tol: float,
        angle_tol: float,
    ) -> Reach:
        r = self.ik.solve(previous, point, direction, max_iters=8)
        return Reach(
            r.q, r.ok(position_tol, angle_tol), self._errors(r.position_error, r.angle_error)
        )

    def place(self, command: NDArray[np.float64]) -> None:
        s, d = self.scene, self.scene.data
        d.qpos[s.arm_qpos] = command
        d.qvel[s.arm_dof] = 0.0
        d.qpos[s.tip_free_qpos] = 0.0
        d.qvel[s.tip_free_dof] = 0.0
        d.ctrl[:] = command
        mujoco.mj_forward(s.model, d)

    def park(self) -> None:
        self.place(self.scene.home_q)

    def command(self, command: NDArray[np.float64]) -> None:
        self.scene.data.ctrl[:] = command

    def current(self) -> NDArray[np.float64]:
        return self.scene.data.ctrl.copy()

    def tip_distance(self, a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
        return float(np.linalg.norm(self.ik.forward(a)[0] - self.ik.forward(b)[0]))

    def retract(self, waypoints: list[NDArray[np.float64]], *, speed: float) -> None:
        super().retract(waypoints, speed=speed)
        self._last_q = waypoints[0].copy()  # the next pre-approach IK starts from this touch's


class FloatingDriver(Driver):
    """A free fingertip sphere pulled along by a compliant weld to a mocap target."""

    def start(
        self,
        point: NDArray[np.float64],
        direction: NDArray[np.float64],
        *,
        position_tol: float,
        angle_tol: float,
    ) -> Reach:
        return Reach(point.copy())

    def follow(
        self,
        previous: NDArray[np.float64],
        point: NDArray[np.float64],
        direction: NDArray[np.float64],
        *,
        position_tol: float,
        angle_tol: float,
    ) -> Reach:
        return Reach(point)

    def place(self, command: NDArray[np.float64]) -> None:
        s, d = self.scene, self.scene.data
        d.mocap_pos[s.mocap] = command
        d.mocap_quat[s.mocap] = [1.0, 0.0, 0.0, 0.0]
        d.qpos[s.tip_free_qpos : s.tip_free_qpos + 3] = command
        d.qpos[s.tip_free_qpos + 3 : s.tip_free_qpos + 7] = [1.0, 0.0, 0.0, 0.0]
        d.qvel[s.tip_free_dof : s.tip_free_dof + 6] = 0.0
        mujoco.mj_forward(s.model, d)

    def park(self) -> None:
        self.place(self.scene.home_tip)

    def command(self, command: NDArray[np.float64]) -> None:
        self.scene.data.mocap_pos[self.scene.mocap] = command

    def current(self) -> NDArray[np.float64]:
        return self.scene.data.mocap_pos[self.scene.mocap].copy()

    def tip_distance(self, a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
        return float(np.linalg.norm(a - b))


_DRIVERS: dict[Fingertip, type[Driver]] = {
    Fingertip.ARM: ArmDriver,
    Fingertip.FLOATING: FloatingDriver,
}


def make_driver(scene: Scene) -> Driver:
    """The driver for ``scene.fingertip``."""
    return _DRIVERS[Fingertip(scene.fingertip)](scene)


def check_motion(
    force_threshold: float,
    step_m: float,
    fast_step_m: float,
    speed_m_s: float,
    fast_speed_m_s: float,
) -> None:
    """The physical probe's motion settings in range, else a one-line :class:`ConfigError`."""
    if not force_threshold > 0:
        raise ConfigError(f"force_threshold must be a positive force in N, got {force_threshold!r}")
    if not 0 < step_m <= 0.01 or not 0 < fast_step_m <= 0.05:
        raise ConfigError(
            f"step_m must be in (0, 0.01] m and fast_step_m in (0, 0.05] m, got {step_m!r}, {fast_step_m!r}"
        )
    if not 0 < speed_m_s <= 1.0 or not 0 < fast_speed_m_s <= 2.0:
        raise ConfigError(
            f"speeds must be positive m/s (<= 1 inside the grid), got {speed_m_s!r}, {fast_speed_m_s!r}"
        )
