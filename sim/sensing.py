"""What the robot senses during a touch: exact by default, imperfect on purpose.

The thesis (section 3.3.2) names the error sources that separate a
simulated touch from a real one: how a contact is detected, sensor noise,
latency and errors in forward kinematics. A :class:`SensingModel` chooses
them; a :class:`Sensor` applies them to one touch, step by step:

* **source** (:class:`core.choices.ContactSensing`): ``contact`` reads
  MuJoCo's fingertip-object normal force and contact point (exact);
  ``wrench`` a wrist force/torque sensor that measures the net contact force
  on the fingertip (whatever it touches; perfect gravity compensation);
  ``joint-torque`` (arm only) the external joint torques ``tau = J^T f``
  (MuJoCo's constraint forces on the arm's joints), mapped back to a
  fingertip force by least squares with the fingertip's translational
  Jacobian. The last two do not know where the contact is: they estimate it
  as the point of the fingertip sphere facing the force,
  ``p = c_est - r f / |f|``, with normal ``f / |f|`` (friction tilts it).
* **noise**: Gaussian, ``force_noise`` N standard deviation on each component
  of the force reading (on the normal force for ``contact``), every step;
  ``filter_steps`` > 1 averages the last that many readings (a moving-average
  low-pass, as a controller would apply; it delays the reading by about half
  the window).
* **detector** (:class:`core.choices.Detector`): ``threshold``: the reading's
  magnitude exceeds the force threshold; ``cusum``: the one-sided CUSUM
  ``g_k = max(0, g_{k-1} + f_k - drift)`` exceeds the force threshold
  (``drift`` default: half the threshold).
* **latency**: the detector sees the reading of ``latency_steps`` physics
  steps ago, so the fingertip keeps pushing that long.
* **forward kinematics**: ``fk_offset_mm``, a fixed calibration error of the
  fingertip position (that length, along a direction drawn once from the
  run's seed); ``encoder_noise_deg`` (arm only), Gaussian noise on each joint
  angle reading, propagated through the arm's kinematics every step. Both
  move the sampled fingertip path and the contact point, as a real robot
  computes both from its joint readings.

The obstruction check (another link or the table pushing harder than the
threshold ends the touch as ``obstructed``) stays exact: it stands for the
collision monitoring a real cell has. A detection with no true
fingertip-object contact at that step is still reported as a contact (the
robot cannot tell) and flagged ``false_alarm`` in the touch's extras.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable

import mujoco
import numpy as np
from numpy.typing import NDArray

from core.choices import ContactSensing, Detector
from core.sensing_model import SensingModel
from sim.contacts import ContactReading
from sim.scene import Scene

__all__ = ["SensingModel", "Sensor", "joint_torque_force", "tip_net_force"]


def tip_net_force(scene: Scene) -> NDArray[np.float64]:
    """Net contact force on the fingertip geom (world, N): what a wrist F/T sensor measures."""
    model, d = scene.model, scene.data
    total = np.zeros(3)
    f6 = np.zeros(6)
    for i in range(d.ncon):
        g1, g2 = int(d.contact.geom[i, 0]), int(d.contact.geom[i, 1])
        if scene.tip_geom not in (g1, g2):
            continue
        mujoco.mj_contactForce(model, d, i, f6)
        f_world = d.contact.frame[i].reshape(3, 3).T @ f6[:3]  # on geom2, from geom1
        total += f_world if g2 == scene.tip_geom else -f_world
    return total


def joint_torque_force(scene: Scene) -> NDArray[np.float64]:
    """The fingertip force (world, N) that explains the arm's external joint torques best.

    ``tau_ext = qfrc_constraint`` on the arm's joints (the model-based estimate
    ``M qacc + c - tau_motor``); solved as ``J^T f = tau_ext`` in the least-squares
    sense with the translational Jacobian ``J`` (3 x 6) of the fingertip centre.
    """
    model, d = scene.model, scene.data
    jacp = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, d, jacp, None, scene.tip_site)
    j = jacp[:, scene.arm_dof]
    tau = d.qfrc_constraint[scene.arm_dof]
    f, *_ = np.linalg.lstsq(j.T, tau, rcond=None)
    return np.asarray(f, dtype=float)


class Sensor:
    """One touch's sensing: the fingertip position the robot believes, and contact detection.

    Args:
        scene: The simulation.
        model: The sensing options.
        force_threshold: The detector's threshold, N.
        rng: This touch's noise stream.
        direction: The touch's unit approach direction (world): where a detection without
            a measured point is assumed to be (the sphere's front).
        forward: The arm's forward kinematics (joint angles -> fingertip centre, world),
            needed for encoder noise.
    """

    def __init__(
        self,
        scene: Scene,
        model: SensingModel,
        force_threshold: float,
        rng: np.random.Generator,
        direction: NDArray[np.float64],
        forward: Callable[[NDArray[np.float64]], NDArray[np.float64]] | None = None,
    ) -> None:
        self.scene = scene
        self.direction = np.asarray(direction, dtype=float)
        self.model = model
        self.threshold = float(force_threshold)
        self.rng = rng
        self.forward = forward
        self._offset = model.offset()
        drift = model.cusum_drift
        self._drift = 0.5 * self.threshold if drift is None else float(drift)
        self._cusum = 0.0
        self._queue: deque[tuple[float, NDArray[np.float64] | None, ContactReading]] = deque()
        self._exact = model.exact
        self._window: deque[NDArray[np.float64]] = deque(maxlen=max(int(model.filter_steps), 1))
        #: the sensed force magnitude (N) at the detection, and the reading it came from
        self.force = 0.0
        self.contact: ContactReading | None = None
        self.false_alarm = False

    def tip_position(self) -> NDArray[np.float64]:
        """The fingertip centre the robot computes from its joint readings (world, m)."""
        true = self.scene.tip_position()
        if self._exact:
            return true
        est = true + self._offset
        if self.model.encoder_noise_deg > 0 and self.forward is not None:
            q = self.scene.data.qpos[self.scene.arm_qpos]
            noise = np.deg2rad(self.model.encoder_noise_deg) * self.rng.normal(size=q.shape)
            est = est + (self.forward(q + noise) - self.forward(q))
        return est

    def _reading(self, c: ContactReading) -> tuple[float, NDArray[np.float64] | None]:
        """(sensed magnitude N, sensed force vector on the tip or None for ``contact``)."""
        sigma = self.model.force_noise
        source = self.model.source
        if source == ContactSensing.CONTACT:
            f = c.tip_force + (sigma * self.rng.normal() if sigma > 0 else 0.0)
            return abs(float(self._filtered(np.array([f]))[0])), None
        vec = tip_net_force(self.scene) if source == ContactSensing.WRENCH else None
        if vec is None:
            vec = joint_torque_force(self.scene)
        if sigma > 0:
            vec = vec + sigma * self.rng.normal(size=3)
        vec = self._filtered(vec)
        return float(np.linalg.norm(vec)), vec

    def _filtered(self, reading: NDArray[np.float64]) -> NDArray[np.float64]:
        """The mean of the last ``filter_steps`` readings (this one included)."""
        if self._window.maxlen == 1:
            return reading
        self._window.append(reading)
        return np.asarray(np.mean(self._window, axis=0))

    def detect(self, c: ContactReading) -> bool:
        """Feed the true contacts after a physics step; True when a contact is detected.

        Sets :attr:`force` and :attr:`contact` (the contact as the robot perceives it:
        point and normal in the world) on detection.
        """
        if self._exact:
            if c.tip_force > self.threshold:
                self.force, self.contact = c.tip_force, c
                return True
            return False
        magnitude, vec = self._reading(c)
        self._queue.append((magnitude, vec, c))
        if len(self._queue) <= int(self.model.latency_steps):
            return False
        seen, _, _ = self._queue.popleft()  # the reading of latency_steps steps ago
        if self.model.detector == Detector.CUSUM:
            self._cusum = max(0.0, self._cusum + seen - self._drift)
            fired = self._cusum > self.threshold
        else:
            fired = seen > self.threshold
        if not fired:
            return False
        # the robot acts now, on what it reads now (the latest reading, c)
        self.force = magnitude
        self.false_alarm = c.tip_force <= 0.0
        tip = self.tip_position()
        if vec is None:  # contact sensing: MuJoCo's point, seen through the FK error
            point = None if c.point is None else c.point + (tip - self.scene.tip_position())
            normal = c.normal
            if point is None or normal is None:  # noise alone fired: assume the sphere's front
                point = tip + self.scene.tip_radius * self.direction
                normal = -self.direction
        else:
            n = vec / max(float(np.linalg.norm(vec)), 1e-12)
            point, normal = tip - self.scene.tip_radius * n, n
        self.contact = ContactReading(magnitude, point, normal, 0.0, "")
        return True
