"""Watching a touch: after every physics step, where the fingertip is, whether the object
moved, and whether a contact or an obstruction ends the touch."""

from __future__ import annotations

import math
from typing import Any

from core.choices import ObjectMode
from core.observation import Outcome
from sim.contacts import ContactReading, read_contacts
from sim.scene import Scene
from sim.sensing import Sensor

#: The object counts as moving from the first step it is this far from where it was (mm, deg)
MOTION_MM = 0.2
MOTION_DEG = 0.2


class TouchWatch:
    """Called after every physics step of a touch: records the fingertip centre and
    ends the touch on an obstruction or a contact above the force threshold.

    An obstruction (another link or the table) above the threshold ends the
    touch as ``obstructed``; otherwise a fingertip-object force above it ends
    it as ``contact``. Where the fingertip is and whether it touched are what
    ``sensor`` senses (:mod:`sim.sensing`; exact by default); the obstruction
    check and ``max_force`` (the true fingertip-object force) are exact.
    """

    def __init__(self, scene: Scene, force_threshold: float, sensor: Sensor) -> None:
        self.scene = scene
        self.force_threshold = force_threshold
        self.sensor = sensor
        self.samples = [sensor.tip_position()]
        body = scene.object_body
        self._pos0 = scene.data.xpos[body].copy()
        self._quat0 = scene.data.xquat[body].copy()
        #: index into ``samples`` of the first step at which the object had moved (or None)
        self.motion_began: int | None = None
        # a miss with max_force > 0 pushed something lighter than the threshold out of the way
        self.max_force = 0.0
        #: index into ``samples`` of the first step with a fingertip-object force (or None)
        self.first_met: int | None = None
        self.result: tuple[Outcome, dict[str, Any]] | None = None
        self.contact: ContactReading | None = None

    def __call__(self) -> bool:
        self.samples.append(self.sensor.tip_position())
        if self.motion_began is None and self.scene.object_mode == ObjectMode.FREE:
            if self._moved():
                self.motion_began = len(self.samples) - 1
        c = read_contacts(self.scene)
        self.max_force = max(self.max_force, c.tip_force)
        if self.first_met is None and c.tip_force > 0:
            self.first_met = len(self.samples) - 1
        if c.obstruction_force > self.force_threshold:
            self.result = (
                Outcome.OBSTRUCTED,
                {"reason": c.obstruction, "obstruction_force": c.obstruction_force},
            )
        elif self.sensor.detect(c):
            more: dict[str, Any] = {"force": self.sensor.force}
            if self.sensor.false_alarm:
                more["false_alarm"] = True
            self.result = (Outcome.CONTACT, more)
            self.contact = self.sensor.contact
        return self.result is not None

    def _moved(self) -> bool:
        """Has the object moved more than MOTION_MM / MOTION_DEG since the touch began?
        (From the body's position and quaternion: cheap enough for every step.)"""
        d, body = self.scene.data, self.scene.object_body
        dp = d.xpos[body] - self._pos0
        if 1e6 * float(dp @ dp) > MOTION_MM**2:
            return True
        cos_half = min(abs(float(d.xquat[body] @ self._quat0)), 1.0)
        return 2.0 * math.degrees(math.acos(cos_half)) > MOTION_DEG
