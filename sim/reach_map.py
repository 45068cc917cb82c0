"""Where an attached arm can put the fingertip: IK outcomes per pose cell, kept on disk.

A touch starts at its pre-approach pose (a world point ``standoff`` behind the line's grid
entry, the stylus along the line). The pose falls in a *cell*: a ``CELL_M`` cube of the world
and the nearest of ``N_DIRECTIONS`` unit directions (a Fibonacci sphere, ~21 degrees apart).
A cell's value is the arm's IK at the cell's centre pose from fixed seeds (the driver's home
postures and seed bank, never the run's last solution): a function of the arm, its base and
the cell only, so a value read from the cache is the value computed afresh and runs stay
reproducible from their seed. Cells are solved when first asked for and kept, per arm set-up,
in ``core.io.cache_dir()/reach/<key>.json`` (merged with what is there on save).

The pre-check (:func:`sim.reach.feasible_lines`) rules out lines whose pre-approach cell the
arm cannot reach; the touch's own IK stays the final word for the others.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from core.io import DiskCache, content_key

if TYPE_CHECKING:  # sim.drivers imports sim.reach, which imports this module
    from sim.drivers import Driver
    from sim.scene import Scene

#: ``cache_dir()/reach/<key>.json``: one file of cells per arm set-up
REACH_CACHE = DiskCache("reach", ".json")

#: edge of a cell (m) and number of directions
CELL_M = 0.03
N_DIRECTIONS = 96
#: bump when a cell's value would be computed differently
REACH_VERSION = 1


def fibonacci_directions(n: int) -> NDArray[np.float64]:
    """(n, 3) unit vectors spread evenly over the sphere (a Fibonacci lattice)."""
    i = np.arange(n, dtype=float) + 0.5
    z = 1.0 - 2.0 * i / n
    r = np.sqrt(np.clip(1.0 - z * z, 0.0, 1.0))
    phi = np.pi * (3.0 - np.sqrt(5.0)) * i
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


class ReachMap:
    """IK outcomes of pre-approach pose cells (see module docstring).

    Args:
        solve: ``solve(point (3,), direction (3,)) -> bool``, the arm's IK from fixed seeds
            (world frame, metres, unit direction of the stylus).
        key: Names the arm set-up (arm, base, tolerances) in the cache.
        cell_m: Cell edge, metres.
        n_directions: Directions of the lattice.
        use_cache: Read and write the cache file.
    """

    def __init__(
        self,
        solve: Callable[[NDArray[np.float64], NDArray[np.float64]], bool],
        key: str,
        *,
        cell_m: float = CELL_M,
        n_directions: int = N_DIRECTIONS,
        use_cache: bool = True,
    ) -> None:
        self.solve = solve
        self.key = key
        self.cell_m = float(cell_m)
        self.directions = fibonacci_directions(int(n_directions))
        self.use_cache = use_cache
        self.values: dict[tuple[int, int, int, int], bool] = {}
        self.solved = 0  # cells solved by this map (IK calls)
        if use_cache:
            self.values.update(self._read())

    @property
    def path(self) -> Path:
        return REACH_CACHE.path(self.key)

    def cells(self, points: ArrayLike, directions: ArrayLike) -> NDArray[np.int64]:
        """(M, 4) int64: each pose's cell (the cube's integer corner, the direction's index)."""
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        d = np.asarray(directions, dtype=float).reshape(-1, 3)
        corner = np.floor(p / self.cell_m).astype(np.int64)
        nearest = np.argmax(d @ self.directions.T, axis=1).astype(np.int64)
        return np.column_stack([corner, nearest])

    def reachable(self, points: ArrayLike, directions: ArrayLike) -> NDArray[np.bool_]:
        """(M,) bool: the IK outcome of each pose's cell (solving the cells not known yet)."""
        cells = self.cells(points, directions)
        if cells.shape[0] == 0:
            return np.zeros(0, dtype=bool)
        unique, inverse = np.unique(cells, axis=0, return_inverse=True)
        out = np.empty(unique.shape[0], dtype=bool)
        for j, c in enumerate(unique):  # one IK per cell never seen: a few hundred at most
            k = (int(c[0]), int(c[1]), int(c[2]), int(c[3]))
            if k not in self.values:
                centre = (c[:3].astype(float) + 0.5) * self.cell_m
                self.values[k] = bool(self.solve(centre, self.directions[c[3]]))
                self.solved += 1
            out[j] = self.values[k]
        return out[np.asarray(inverse).reshape(-1)]

    def _read(self) -> dict[tuple[int, int, int, int], bool]:
        """The cache file's cells ({} when absent, unreadable or another key's: solved again)."""

        def read(path: Path) -> dict[tuple[int, int, int, int], bool]:
            data = json.loads(path.read_text())
            if data.get("key") != self.key:
                return {}
            return {(int(a), int(b), int(c), int(d)): bool(v) for a, b, c, d, v in data["cells"]}

        return REACH_CACHE.load(self.key, read) or {}

    def save(self) -> None:
        """Merge this map's cells into the cache file (atomic replace; a failed write is
        not fatal: the cells are solved again next time)."""
        if not self.use_cache or not self.solved:
            return
        merged = self._read()
        merged.update(self.values)
        cells = [[*k, int(v)] for k, v in sorted(merged.items())]
        try:
            REACH_CACHE.save_json(
                self.key, {"key": self.key, "version": REACH_VERSION, "cells": cells}
            )
        except OSError:
            pass

    def to_dict(self) -> dict[str, Any]:
        return {
            "cell_m": self.cell_m,
            "directions": int(self.directions.shape[0]),
            "cells_known": len(self.values),
            "cells_solved": self.solved,
            "version": REACH_VERSION,
        }


def arm_reach_map(
    scene: Scene, driver: Driver, position_tol: float, angle_tol: float
) -> ReachMap | None:
    """The reach map of an attached arm (``scene.arm`` set: Panda, Jaco, ``--arm-mjcf``), or
    ``None`` (the built-in arm and the floating fingertip: their pre-checks stand as they are).
    Its key names the arm's source and version, its base pose, home posture and the IK
    tolerances."""
    arm = scene.arm
    if arm is None or not hasattr(driver, "ik"):
        return None
    key = content_key(
        "reach", REACH_VERSION, arm.name, arm.source, arm.version,
        np.round(np.asarray(scene.base_position, float), 6).tolist(),
        np.round(np.asarray(scene.home_q, float), 6).tolist(),
        round(float(position_tol), 9), round(float(angle_tol), 9), CELL_M, N_DIRECTIONS,
    )  # fmt: skip

    def solve(point: NDArray[np.float64], direction: NDArray[np.float64]) -> bool:
        r = driver.start(  # type: ignore[call-arg]  # an ArmDriver: it has the IK
            point, direction, position_tol=position_tol, angle_tol=angle_tol, fixed_seeds=True
        )
        return bool(r.ok)

    return ReachMap(solve, key[:32])
