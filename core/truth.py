"""The partial truth: every voxel a touch has observed, with its latest value."""

from __future__ import annotations

from typing import cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from core.errors import GridError
from core.observation import Observation

_UNSEEN = np.int8(-1)


class PartialTruth:
    """Observed voxels ``T_i = T_{i-1} u V_path u {v_c}`` on a grid of ``shape``.

    Path voxels carry value 0, the contact voxel value 1 (a contact patch adds
    occupied and empty voxels around it). A voxel observed again
    keeps its latest value; if that flips an earlier value it counts as a
    conflict (only a physical probe can contradict itself, e.g. when the object
    moved). Within one observation the contact voxel wins over a path voxel
    (see :meth:`add`).
    Observations that carry nothing (unreachable, obstructed ...) add nothing.
    """

    def __init__(self, shape: ArrayLike) -> None:
        s = tuple(int(x) for x in np.asarray(shape).reshape(-1))
        if len(s) != 3 or min(s) < 1:
            raise GridError(f"partial truth shape must be three positive integers, got {shape!r}")
        self.shape: tuple[int, int, int] = s
        self._state = np.full(int(np.prod(s)), _UNSEEN, dtype=np.int8)
        self.conflicts = 0
        self._indices: NDArray[np.int64] | None = None

    def _flat(self, voxels: NDArray[np.int64], what: str) -> NDArray[np.int64]:
        v = np.asarray(voxels, dtype=np.int64).reshape(-1, 3)
        if v.size and (np.any(v < 0) or np.any(v >= np.asarray(self.shape))):
            bad = v[np.any((v < 0) | (v >= np.asarray(self.shape)), axis=1)][0]
            raise GridError(f"{what} voxel {bad.tolist()} lies outside the grid {self.shape}")
        flat = np.ravel_multi_index(tuple(v.T), self.shape)
        return cast(NDArray[np.int64], flat.astype(np.int64))

    def add(self, observation: Observation) -> int:
        """Add an observation; return the number of new conflicts it caused.

        Within the observation, later wins: a patch's free slab (0), its
        occupied disc (1), the path (0, swept for certain), the contact voxel (1).
        """
        parts = (
            (observation.free_voxels, 0, "free"),
            (observation.patch_voxels, 1, "patch"),
            (observation.path_voxels, 0, "path"),
        )
        flats = [self._flat(v, what) for v, _, what in parts]
        valss = [
            np.full(f.shape[0], value, dtype=np.int8)
            for f, (_, value, _) in zip(flats, parts, strict=True)
        ]
        if observation.contact_voxel is not None:
            flats.append(self._flat(observation.contact_voxel, "contact"))
            valss.append(np.ones(1, dtype=np.int8))
        flat = np.concatenate(flats)
        vals = np.concatenate(valss)
        if flat.size == 0:
            return 0
        # last occurrence wins inside one observation
        rev_unique, rev_pos = np.unique(flat[::-1], return_index=True)
        new_vals = vals[::-1][rev_pos]
        old = self._state[rev_unique]
        n_conf = int(np.count_nonzero((old != _UNSEEN) & (old != new_vals)))
        self._state[rev_unique] = new_vals
        self.conflicts += n_conf
        self._indices = None
        return n_conf

    def copy(self) -> PartialTruth:
        new = PartialTruth(self.shape)
        new._state = self._state.copy()
        new.conflicts = self.conflicts
        return new

    @property
    def indices(self) -> NDArray[np.int64]:
        """Flat (C-order) indices of the observed voxels, ascending, int64."""
        if self._indices is None:
            self._indices = np.flatnonzero(self._state != _UNSEEN).astype(np.int64)
        return self._indices

    @property
    def values(self) -> NDArray[np.float64]:
        """Observed values (0.0 empty, 1.0 occupied), aligned with :attr:`indices`."""
        return self._state[self.indices].astype(np.float64)

    @property
    def state(self) -> NDArray[np.int8]:
        """Flat int8 array over the grid: -1 unobserved, 0 empty, 1 occupied (read-only use)."""
        return self._state

    def mask(self) -> NDArray[np.bool_]:
        """Bool grid (R, R, R) of observed voxels."""
        return (self._state != _UNSEEN).reshape(self.shape)

    def __len__(self) -> int:
        return int(self.indices.shape[0])

    def __repr__(self) -> str:
        return f"PartialTruth(shape={self.shape}, observed={len(self)}, conflicts={self.conflicts})"
