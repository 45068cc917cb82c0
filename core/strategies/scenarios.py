"""Simulated observations of the look-ahead strategies (:class:`Scenarios`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class Scenarios:
    """C simulated observations: scenario ``c`` observes the flat voxel indices
    ``flats[c, valid[c]]`` with values ``vals[c, valid[c]]`` (all arrays (C, K))."""

    flats: NDArray[np.int64]
    vals: NDArray[np.float64]
    valid: NDArray[np.bool_]

    @classmethod
    def of(
        cls, flats: NDArray[np.int64], vals: NDArray[np.float64], valid: NDArray[np.bool_]
    ) -> Scenarios:
        """The rows as arrays of the right dtypes (int64, float, bool)."""
        return cls(
            np.asarray(flats, dtype=np.int64),
            np.asarray(vals, dtype=float),
            np.asarray(valid, dtype=bool),
        )

    def __len__(self) -> int:
        return int(self.flats.shape[0])

    def take(self, rows: NDArray[np.int64] | slice) -> Scenarios:
        """The scenarios ``rows`` only."""
        return Scenarios(self.flats[rows], self.vals[rows], self.valid[rows])
