"""The idealised probe: a voxel ray cast against the ground truth (thesis section 4)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from core.errors import GroundTruthError
from core.geometry import approach_line, traverse_many
from core.mesh_ray import MeshRay
from core.observation import Observation, Outcome, Probe
from core.support import TableSupport


def validate_ground_truth(ground_truth: ArrayLike, name: str = "ground truth") -> NDArray[np.bool_]:
    """Check a bool (R, R, R) ground-truth array with at least one occupied voxel."""
    g = np.asarray(ground_truth)
    if g.ndim != 3 or min(g.shape) < 1:
        raise GroundTruthError(f"{name} must be a 3-d voxel array (R, R, R), got shape {g.shape}")
    if g.dtype != np.bool_:
        raise GroundTruthError(f"{name} has dtype {g.dtype}, expected bool")
    if not g.any():
        raise GroundTruthError(f"{name} is empty (no occupied voxel), expected at least one")
    return g


def first_hits(
    occupied: NDArray[np.bool_], voxels: NDArray[np.int64], counts: NDArray[np.int64]
) -> NDArray[np.int64]:
    """Position of the first occupied voxel along each traversed line, or -1.

    ``voxels`` (M, K, 3) and ``counts`` (M,) as returned by :func:`traverse_many`.
    """
    m, k = voxels.shape[:2]
    if k == 0:
        return np.full(m, -1, dtype=np.int64)
    valid = np.arange(k)[None, :] < counts[:, None]
    v = np.clip(voxels, 0, None)
    occ = occupied[v[..., 0], v[..., 1], v[..., 2]] & valid
    first = np.argmax(occ, axis=1)
    return np.where(occ.any(axis=1), first, -1).astype(np.int64)


class IdealProbe(Probe):
    """Ray cast against ground-truth voxels; never fails, never contradicts itself.

    A touch casts the touch line of :func:`core.geometry.approach_line` (through
    the target voxel's centre along ``approach``): the first ground-truth voxel it
    enters is the contact voxel, the voxels entered before it are path voxels.
    A line that leaves the grid without contact is a miss, all its voxels path.

    With ``surface`` (the ground-truth mesh), a contact's extras also give the
    line's first hit on the mesh: ``contact_point`` (object frame, m) and
    ``contact_normal`` (the hit face's unit normal, facing the line); absent
    when the line grazes the contact voxel but misses the mesh.
    """

    name = "ideal"

    def __init__(
        self,
        ground_truth: ArrayLike,
        surface: MeshRay | None = None,
        support: TableSupport | None = None,
    ) -> None:
        self.ground_truth = validate_ground_truth(ground_truth)
        self.shape = self.ground_truth.shape
        self.surface = surface
        self.support = support

    def feasible(self, targets: ArrayLike, approaches: ArrayLike) -> NDArray[np.bool_]:
        """With ``support`` (the table, :class:`core.support.TableSupport`): the lines that
        do not come up through the table; without it, every line."""
        if self.support is None:
            return super().feasible(targets, approaches)
        return self.support.feasible(targets, approaches)

    @property
    def rules_out_lines(self) -> bool:
        """Only with the table (``support``): without it every line is feasible."""
        return self.support is not None

    def touch(
        self, target: ArrayLike, approach: ArrayLike, start: ArrayLike | None = None
    ) -> Observation:
        """Touch along the line through ``target``'s centre in direction ``approach``.

        ``start`` is informational (the line is fixed by target and approach and
        enters the grid in the start voxel by construction).
        """
        entry, direction = approach_line(self.shape, target, approach)
        obs = self.cast(entry, direction)
        obs.extras["entry_point"] = entry.tolist()
        if self.surface is not None and obs.outcome == Outcome.CONTACT:
            hit = self.surface.first_hit_voxel_line(entry, direction)
            if hit is not None:
                obs.extras["contact_point"] = hit.point.tolist()
                obs.extras["contact_normal"] = hit.normal.tolist()
        return obs

    def cast(self, entry_point: ArrayLike, direction: ArrayLike) -> Observation:
        """Cast an arbitrary line (continuous voxel coordinates) and observe it."""
        return self.cast_many(
            np.asarray(entry_point).reshape(1, 3), np.asarray(direction).reshape(1, 3)
        )[0]

    def cast_many(self, entry_points: ArrayLike, directions: ArrayLike) -> list[Observation]:
        """Cast many lines at once (vectorised traversal); one observation each."""
        vox, counts = traverse_many(entry_points, directions, self.shape)
        first = first_hits(self.ground_truth, vox, counts)
        out = []
        for m in range(vox.shape[0]):
            f = int(first[m])
            if f >= 0:
                out.append(Observation(vox[m, :f], vox[m, f], Outcome.CONTACT))
            else:
                out.append(Observation(vox[m, : counts[m]], None, Outcome.MISS))
        return out
