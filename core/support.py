"""The table the object rests on: what lies under it, and which lines would cross it.

A run's object stands on a table (its rest pose puts the lowest point on the
table-frame plane ``z = 0``), and the camera sees that table: the grid is
already extended down to it (:func:`core.view.view_bounds`). So a voxel that
lies wholly under the table top cannot hold any of the object, whatever the
view saw, and no probe reaches a target through the table: a touch line that
enters the grid below the table top (moving up into it) is not one a fingertip
can follow. With the table known (``--table known``; the default is ``unknown``,
the thesis's idealised grid, which measured better: docs/study.md), every
hypothesis is 0 under it, those voxels are not hidden, and the probes rule such
lines out before a strategy chooses (:class:`TableSupport` is the ideal probe's
pre-check; the physical probe's own pre-check already rejects them).

Frames: ``rest_pose`` maps the object frame (the grid's) to the table frame
(4 x 4, metres); voxel coordinates are the grid's continuous ones.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from core.geometry import approach_lines
from core.grid import Grid

#: a voxel or an entry point this far (metres) above the table top still counts as under it
#: (the rest pose puts the mesh's lowest vertex on the plane to rounding)
TABLE_TOLERANCE = 1e-6


def _table_z(grid: Grid, rest_pose: ArrayLike, points: NDArray[np.float64]) -> NDArray[np.float64]:
    """Table-frame heights (...,) of object-frame points (..., 3)."""
    pose = np.asarray(rest_pose, dtype=float).reshape(4, 4)
    return np.asarray(points @ pose[2, :3] + pose[2, 3], dtype=np.float64)


def below_table(grid: Grid, rest_pose: ArrayLike) -> NDArray[np.bool_]:
    """(R, R, R) bool: voxels whose every corner is at or below the table top."""
    idx = np.indices(grid.shape).reshape(3, -1).T
    half = grid.pitch / 2
    corners = np.array(np.meshgrid([-half, half], [-half, half], [-half, half])).reshape(3, -1).T
    z = _table_z(grid, rest_pose, grid.indices_to_points(idx)[:, None, :] + corners[None])
    return np.asarray(z.max(axis=1) <= TABLE_TOLERANCE, dtype=bool).reshape(grid.shape)


@dataclass(frozen=True)
class TableSupport:
    """The table under a run's grid: the ideal probe's pre-check on touch lines.

    Attributes:
        grid: The run's grid (object frame).
        rest_pose: (4, 4) object frame -> table frame.
    """

    grid: Grid
    rest_pose: NDArray[np.float64]

    def feasible(self, targets: ArrayLike, approaches: ArrayLike) -> NDArray[np.bool_]:
        """(M,) bool: the touch line through each target (M, 3) along its approach (M, 3)
        enters the grid above the table top (False: it would come up through the table)."""
        t = np.asarray(targets, dtype=np.int64).reshape(-1, 3)
        if t.shape[0] == 0:
            return np.zeros(0, dtype=bool)
        entry, _ = approach_lines(self.grid.shape, t, approaches)
        z = _table_z(self.grid, self.rest_pose, self.grid.from_voxel_coords(entry))
        return np.asarray(z > TABLE_TOLERANCE, dtype=bool)
