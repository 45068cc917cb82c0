"""Audits of an exploration: repeated touches and how many hypotheses the weights keep.

A touch is a **repeat** when its contact voxel lies within Chebyshev distance
:data:`REPEAT_RADIUS` (2 voxels) of an earlier touch's contact voxel and the two
approaches are less than :data:`REPEAT_ANGLE_DEG` (25 degrees) apart: it touched
where an earlier touch already did, from almost the same side. Touches without
a contact are never repeats.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: Chebyshev radius (voxels) and approach angle (degrees) of a repeated touch
REPEAT_RADIUS = 2
REPEAT_ANGLE_DEG = 25.0


def repeat_flags(
    contacts: Sequence[ArrayLike | None],
    approaches: ArrayLike,
    *,
    radius: int = REPEAT_RADIUS,
    max_angle_deg: float = REPEAT_ANGLE_DEG,
) -> NDArray[np.bool_]:
    """(T,) bool: is touch ``t`` a repeat of an earlier one (module docstring)?

    Args:
        contacts: T contact voxels ((3,) voxel indices) in touch order, ``None``
            for a touch without contact.
        approaches: (T, 3) approach directions (any length, non-zero).
    """
    t = len(contacts)
    a = np.asarray(approaches, dtype=float).reshape(t, 3)
    has = np.array([c is not None for c in contacts], dtype=bool)
    cv = np.array([np.zeros(3) if c is None else np.asarray(c, float) for c in contacts])
    cv = cv.reshape(t, 3)
    norm = np.linalg.norm(a, axis=1, keepdims=True)
    unit = a / np.where(norm > 0, norm, 1.0)
    near = np.abs(cv[:, None, :] - cv[None, :, :]).max(axis=2) <= radius
    similar = unit @ unit.T > np.cos(np.deg2rad(max_angle_deg))
    earlier = np.tri(t, k=-1, dtype=bool)  # [t, s]: s < t
    both = has[:, None] & has[None, :]
    return np.asarray((near & similar & earlier & both).any(axis=1), dtype=bool)


def effective_hypotheses(weights: ArrayLike) -> float:
    """``1 / sum(w_hat^2)`` with ``w_hat = w / sum w``: N for uniform weights, 1 for one."""
    w = np.asarray(weights, dtype=float).reshape(-1)
    total = float(w.sum())
    if total <= 0:
        return float("nan")
    p = w / total
    return float(1.0 / float(p @ p))
