"""The ``random`` baseline: a random line that is sure to hit.

A random border voxel and a random inward direction (seeded by ``rng``),
redrawn until the ideal ray on the ground truth hits (the thesis's baseline
has this contact guarantee); the target is the voxel it hits first and the
approach that direction (the touch line is then the parallel line through the
target's centre, which still hits). With a ``floor`` (a run passes the
table's height), touch lines entering the grid below it are redrawn too: no
probe can come from under the table, and the ideal and the physical probe
then get the same lines. It draws its own lines, so it does not choose among
the belief's surface candidates.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from core.belief import Belief
from core.errors import ConfigError, NoCandidateError
from core.geometry import approach_lines, start_voxel, traverse_many
from core.probe import first_hits, validate_ground_truth
from core.strategies.base import Selection, Strategy, register
from core.truth import PartialTruth


@register
class RandomStrategy(Strategy):
    """Random border start voxel + random inward direction, redrawn until it hits."""

    name = "random"
    uses_candidates = False
    run_options = frozenset({"floor"})

    def __init__(
        self, max_attempts: int = 10000, batch: int = 64, *, floor: float = float("-inf")
    ) -> None:
        """``floor``: lines must enter the grid at or above this height (continuous voxel
        z coordinate; a run passes the table's), so no line comes from under the table."""
        if int(max_attempts) < 1 or int(batch) < 1:
            raise ConfigError(
                f"random strategy needs positive max_attempts/batch, got {max_attempts!r}, {batch!r}"
            )
        self.max_attempts = int(max_attempts)
        self.batch = int(batch)
        self.floor = float(floor)

    def draw_lines(
        self, shape: tuple[int, ...], rng: np.random.Generator, m: int
    ) -> tuple[NDArray[np.floating[Any]], NDArray[np.float64]]:
        """``m`` random lines: entry points on the grid's border faces (centre of a
        border voxel's outer face) and unit directions into the grid."""
        s = np.asarray(shape)
        axis = rng.integers(0, 3, m)
        side = rng.integers(0, 2, m)
        u = rng.integers(0, s[None, :], (m, 3)) + 0.5
        rows = np.arange(m)
        u[rows, axis] = np.where(side == 0, 0.0, s[axis].astype(float))
        d = rng.normal(size=(m, 3))
        inward = np.where(side == 0, 1.0, -1.0)
        d[rows, axis] = np.abs(d[rows, axis]) * inward + 1e-12 * inward
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        return u, d

    def select(
        self,
        belief: Belief,
        truth: PartialTruth,
        rng: np.random.Generator,
        *,
        exclude: frozenset[int] = frozenset(),
        ground_truth: NDArray[np.bool_] | None = None,
    ) -> Selection:
        if ground_truth is None:
            raise ConfigError(
                "the random strategy needs ground_truth (for its contact guarantee), got None"
            )
        g = validate_ground_truth(ground_truth)
        shape = g.shape
        excl = np.fromiter(exclude, dtype=np.int64) if exclude else np.zeros(0, np.int64)
        drawn = 0
        while drawn < self.max_attempts:
            m = min(self.batch, self.max_attempts - drawn)
            u, d = self.draw_lines(shape, rng, m)
            drawn += m
            vox, counts = traverse_many(u, d, shape)
            first = first_hits(g, vox, counts)
            hit = np.flatnonzero(first >= 0)
            if hit.size == 0:
                continue
            tgt = vox[hit, first[hit]]
            ok = ~np.isin(np.ravel_multi_index(tuple(tgt.T), shape), excl)
            if np.isfinite(self.floor):  # the touch line must not come from under the table
                entry, _ = approach_lines(shape, tgt, d[hit])
                ok &= entry[:, 2] >= self.floor
            if ok.any():
                j = int(np.flatnonzero(ok)[0])
                target = tgt[j].astype(np.int64)
                a = d[hit[j]]
                return Selection(target, a, start_voxel(shape, target, a), float("nan"))
        if excl.size:  # every voxel a line reached is excluded (touched, or unreachable)
            raise NoCandidateError(
                f"random strategy: none of {self.max_attempts} random lines reached a voxel "
                f"not yet touched or excluded ({excl.size} excluded)"
            )
        raise ConfigError(
            f"random strategy: no line out of {self.max_attempts} random lines hit the ground truth"
        )
