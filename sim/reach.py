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

import numpy as np
from numpy.typing import ArrayLike, NDArray

from core.geometry import approach_lines
from core.grid import Grid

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
) -> NDArray[np.bool_]:
    """(M,) bool: which lines (targets (M, 3) voxel indices, unit approaches (M, 3) in
    object axes) pass the pre-check.

    Args:
        grid: The run's grid (object frame).
        pose: 4x4 object -> world pose the grid is attached to (table top at z = 0).
        standoff: Pre-approach distance behind the grid entry point, metres.
        tip_radius: Fingertip radius, metres (the pre-approach centre must be this high).
        arm: Also check the arm's wrist clearance.
    """
    t = np.asarray(targets).reshape(-1, 3)
    a_obj = np.asarray(approaches, dtype=float).reshape(-1, 3)
    entry_u, a = approach_lines(grid.shape, t, a_obj)
    p = grid.from_voxel_coords(entry_u) @ pose[:3, :3].T + pose[:3, 3]
    d = a @ pose[:3, :3].T
    pre = p - standoff * d
    ok: NDArray[np.bool_] = pre[:, 2] >= tip_radius
    if arm:
        tip = grid.indices_to_points(t) @ pose[:3, :3].T + pose[:3, 3]
        for behind in WRIST_BEHIND_M:
            ok &= (tip - behind * d)[:, 2] >= WRIST_CLEARANCE_M
    return ok
