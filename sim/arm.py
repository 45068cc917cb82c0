"""Inverse kinematics of the arm with mink: put the fingertip at a point with its stylus along a direction.

The IK runs on its own kinematic model of the arm (no object, no dynamics), so
it never disturbs the simulation; its joint solutions become targets for the
arm's position servos. Tasks (solved with daqp):

* ``FrameTask`` on ``tip_site``, position only (the fingertip sphere's centre);
* ``AxisAlignTask`` keeping the site's z axis (the stylus, pointing at the
  object) along the approach direction; the roll about it is left free;
* a small ``PostureTask`` towards the home configuration, which resolves the
  one redundant degree of freedom (the roll) and keeps solutions smooth;
* ``ConfigurationLimit`` (joint limits).
"""

from __future__ import annotations

from dataclasses import dataclass

import mink
import mujoco
import numpy as np
from numpy.typing import NDArray

TIP_SITE = "tip_site"
#: Largest joint step (rad, infinity norm) of one IK iteration: keeps iterations in the linear range.
MAX_STEP_RAD = 0.35


@dataclass(frozen=True)
class IKResult:
    """One IK solution.

    Attributes:
        q: Joint angles (rad), shape (n,).
        position_error: Distance from the fingertip centre to the target, metres.
        angle_error: Angle between the stylus axis and the target direction, radians.
        iterations: IK iterations used.
    """

    q: NDArray[np.float64]
    position_error: float
    angle_error: float
    iterations: int

    def ok(self, position_tol: float, angle_tol: float) -> bool:
        return self.position_error <= position_tol and self.angle_error <= angle_tol


class ArmIK:
    """Differential IK (mink + daqp) on a kinematic copy of the arm.

    Args:
        model: An arm-only MuJoCo model (``scenes/arm.xml`` as assembled by
            :func:`sim.scene.build_scene`), whose qpos are the arm's joints.
        home: Posture target (rad), shape (n,).
        posture_cost: Weight of the posture task relative to the fingertip tasks.
    """

    def __init__(
        self, model: mujoco.MjModel, home: NDArray[np.float64], posture_cost: float = 1e-3
    ) -> None:
        self.model = model
        self.configuration = mink.Configuration(model)
        self.site_id = model.site(TIP_SITE).id
        self.frame_task = mink.FrameTask(
            TIP_SITE, "site", position_cost=1.0, orientation_cost=0.0, lm_damping=1e-6
        )
        self.axis_task = mink.AxisAlignTask(
            TIP_SITE, "site", axis=(0.0, 0.0, 1.0), cost=0.2, lm_damping=1e-6
        )
        # an optional preference for the roll about the stylus (a whole-frame target, low cost)
        self.roll_task = mink.FrameTask(
            TIP_SITE, "site", position_cost=0.0, orientation_cost=0.05, lm_damping=1e-6
        )
        self.posture_task = mink.PostureTask(model, cost=posture_cost)
        self.set_home(home)
        self.limits = [mink.ConfigurationLimit(model)]
        limited = model.jnt_limited.astype(bool)  # unlimited joints (a Jaco's) turn freely
        self.lower = np.where(limited, model.jnt_range[:, 0], -np.inf)
        self.upper = np.where(limited, model.jnt_range[:, 1], np.inf)

    def set_home(self, home: NDArray[np.float64]) -> None:
        self.home = np.asarray(home, dtype=float).copy()
        self.posture_task.set_target(self.home)

    def forward(self, q: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Fingertip centre (3,) and stylus axis (3,) in the world at joint angles ``q``."""
        self.configuration.update(np.asarray(q, dtype=float))
        d = self.configuration.data
        return d.site_xpos[self.site_id].copy(), d.site_xmat[self.site_id].reshape(3, 3)[
            :, 2
        ].copy()

    def errors(
        self, q: NDArray[np.float64], position: NDArray[np.float64], direction: NDArray[np.float64]
    ) -> tuple[float, float]:
        p, z = self.forward(q)
        angle = float(np.arccos(np.clip(z @ direction, -1.0, 1.0)))
        return float(np.linalg.norm(p - position)), angle

    def solve(
        self,
        q0: NDArray[np.float64],
        position: NDArray[np.float64],
        direction: NDArray[np.float64],
        *,
        max_iters: int = 100,
        position_tol: float = 2e-4,
        angle_tol: float = 0.005,
        orientation: NDArray[np.float64] | None = None,
    ) -> IKResult:
        """Iterate differential IK from ``q0`` until the fingertip is at ``position``
        (world, m) with its stylus along ``direction`` (world, unit), or ``max_iters``;
        ``orientation`` (3, 3), if given, is a preferred site orientation (its roll about the
        stylus; :func:`sim.reach.roll_frame`), followed at a low cost."""
        position = np.asarray(position, dtype=float)
        direction = np.asarray(direction, dtype=float)
        direction = direction / np.linalg.norm(direction)
        self.frame_task.set_target(mink.SE3.from_translation(position))
        self.axis_task.set_target(direction)
        tasks = [self.frame_task, self.axis_task, self.posture_task]
        if orientation is not None:
            rot = mink.SO3.from_matrix(np.asarray(orientation, dtype=float))
            self.roll_task.set_target(mink.SE3.from_rotation_and_translation(rot, position))
            tasks.append(self.roll_task)
        q = np.clip(np.asarray(q0, dtype=float), self.lower, self.upper)
        self.configuration.update(q)
        pe, ae = self.errors(q, position, direction)
        it = 0
        best, since = pe + 0.05 * ae, 0
        while it < max_iters and not (pe <= position_tol and ae <= angle_tol):
            try:
                v = mink.solve_ik(
                    self.configuration, tasks, 1.0, "daqp", damping=1e-4, limits=self.limits
                )
            except mink.NoSolutionFound:
                break
            step = np.max(np.abs(v))
            if step > MAX_STEP_RAD:
                v = v * (MAX_STEP_RAD / step)
            q = np.clip(self.configuration.integrate(v, 1.0), self.lower, self.upper)
            self.configuration.update(q)
            pe, ae = self.errors(q, position, direction)
            it += 1
            if step < 1e-7:
                break
            # stalled (a joint limit or a local minimum): give up early, another seed may do better
            err = pe + 0.05 * ae
            if err < 0.99 * best:
                best, since = err, 0
            else:
                since += 1
                if since >= 15:
                    break
        return IKResult(q.copy(), pe, ae, it)

    def solve_from_seeds(
        self,
        seeds: list[NDArray[np.float64]],
        position: NDArray[np.float64],
        direction: NDArray[np.float64],
        *,
        position_tol: float,
        angle_tol: float,
        max_iters: int = 150,
        orientation: NDArray[np.float64] | None = None,
    ) -> IKResult:
        """Try each seed in turn; return the first solution within tolerance, else the best."""
        best: IKResult | None = None
        for seed in seeds:
            r = self.solve(seed, position, direction, max_iters=max_iters, orientation=orientation)
            if r.ok(position_tol, angle_tol):
                return r
            if best is None or r.position_error + 0.05 * r.angle_error < (
                best.position_error + 0.05 * best.angle_error
            ):
                best = r
        assert best is not None
        return best
