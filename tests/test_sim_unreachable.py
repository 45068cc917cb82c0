"""The arm's pre-check learns the pre-approach poses its IK failed on (sim.reach.UnreachablePoses)."""

from __future__ import annotations

import numpy as np

from sim.reach import FAILED_ANGLE_DEG, FAILED_RADIUS_M, UnreachablePoses


def test_poses_near_a_failed_one_are_ruled_out_and_others_are_not():
    memory = UnreachablePoses()
    assert not memory.near(np.zeros((2, 3)), np.tile([0.0, 0.0, -1.0], (2, 1))).any()
    memory.add([0.1, 0.2, 0.3], [0.0, 0.0, -1.0])
    r = FAILED_RADIUS_M
    tilt = np.radians(FAILED_ANGLE_DEG)
    points = np.array([
        [0.1, 0.2, 0.3],  # the failed pose itself
        [0.1 + 0.9 * r, 0.2, 0.3],  # just inside the radius
        [0.1 + 1.1 * r, 0.2, 0.3],  # just outside
        [0.1, 0.2, 0.3],  # same point, direction tilted just less than the angle
        [0.1, 0.2, 0.3],  # ... just more
    ])  # fmt: skip
    dirs = np.array([
        [0.0, 0.0, -1.0], [0.0, 0.0, -1.0], [0.0, 0.0, -1.0],
        [np.sin(0.9 * tilt), 0.0, -np.cos(0.9 * tilt)],
        [np.sin(1.1 * tilt), 0.0, -np.cos(1.1 * tilt)],
    ])  # fmt: skip
    np.testing.assert_array_equal(memory.near(points, dirs), [True, True, False, True, False])
