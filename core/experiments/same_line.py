"""The same line cast twice: a probe's touch and the ideal ray cast on that very line.

Physical touches are compared with the ideal probe on the line the physical
probe really took (same target, approach and start), so contact
discrepancies measure the probe, not a different choice of line.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from core.explore import TouchRecord
from core.grid import Grid
from core.observation import Observation, Probe, ProbeWrapper
from core.probe import IdealProbe

#: Columns of ``comparison.csv`` (exact names and order).
COMPARISON_COLUMNS: tuple[str, ...] = (
    "touch",
    "outcome_physical",
    "outcome_ideal_same_line",
    "contact_voxel_physical",
    "contact_voxel_ideal_same_line",
    "distance_voxels",
    "distance_mm",
    "neighbour",
    "jaccard_ideal",
    "jaccard_physical",
    "target",
    "approach",
    "start",
    "contact_point",
    "contact_point_to_ideal_voxel_mm",
)


@dataclass(frozen=True)
class LineCall:
    """One touch line with both observations of it.

    Attributes:
        target, approach, start: The line as the strategy chose it (voxel indices,
            unit direction in voxel coordinates).
        observed: The wrapped probe's observation.
        ideal: The ideal probe's observation of the same line.
    """

    target: NDArray[np.int64]
    approach: NDArray[np.float64]
    start: NDArray[np.int64]
    observed: Observation
    ideal: Observation


class LineCastingProbe(ProbeWrapper):
    """A probe that also casts every touch's line with the ideal probe.

    ``touch`` returns the wrapped probe's observation unchanged; the ideal
    probe's observation of the same ``(target, approach, start)`` is kept in
    :attr:`calls`. ``feasible`` and ``close`` are the wrapped probe's.
    """

    def __init__(self, probe: Probe, ideal: IdealProbe) -> None:
        super().__init__(probe)
        self.ideal = ideal
        self.calls: list[LineCall] = []

    def touch(self, target: ArrayLike, approach: ArrayLike, start: ArrayLike) -> Observation:
        obs = self.probe.touch(target, approach, start)  # type: ignore[arg-type]
        ref = self.ideal.touch(target, approach, start)
        self.calls.append(LineCall(np.array(target), np.array(approach), np.array(start), obs, ref))
        return obs


def comparison_rows(
    records: Sequence[TouchRecord],
    lines: Sequence[LineCall],
    ideal_jaccard: Sequence[float],
    grid: Grid,
) -> list[dict[str, Any]]:
    """Per physical touch: both probes' contact voxels on the physical line and the two Jaccards.

    ``lines[i]`` is the last (successful or final) line cast for touch ``i``;
    ``ideal_jaccard[t]`` is the ideal loop's Jaccard after touch ``t`` (may be empty).
    """
    rows = []
    for rec, line in zip(records, lines, strict=True):
        t = int(rec.touch)
        cp, ci = line.observed.contact_voxel, line.ideal.contact_voxel
        dist_vox = dist_mm = neighbour = None
        if cp is not None and ci is not None:
            diff = np.asarray(cp, dtype=float) - np.asarray(ci, dtype=float)
            dist_vox = float(np.linalg.norm(diff))
            dist_mm = dist_vox * grid.pitch * 1000.0
            neighbour = bool(np.max(np.abs(diff)) <= 1)
        point = line.observed.extras.get("contact_point")
        point_mm = None
        if point is not None and ci is not None:
            centre = grid.indices_to_points(np.asarray(ci))
            point_mm = float(np.linalg.norm(np.asarray(point, dtype=float) - centre) * 1000.0)
        rows.append(
            {
                "touch": t,
                "outcome_physical": str(line.observed.outcome),
                "outcome_ideal_same_line": str(line.ideal.outcome),
                "contact_voxel_physical": cp,
                "contact_voxel_ideal_same_line": ci,
                "distance_voxels": dist_vox,
                "distance_mm": dist_mm,
                "neighbour": neighbour,
                "jaccard_ideal": ideal_jaccard[t] if t < len(ideal_jaccard) else None,
                "jaccard_physical": float(rec.jaccard),
                "target": line.target,
                "approach": line.approach,
                "start": line.start,
                "contact_point": point,
                "contact_point_to_ideal_voxel_mm": point_mm,
            }
        )
    return rows


def same_line_columns(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """The three ``touches.csv`` columns a physical run gets from :func:`comparison_rows`."""
    return [
        {
            "ideal_outcome_same_line": r["outcome_ideal_same_line"],
            "ideal_contact_voxel_same_line": r["contact_voxel_ideal_same_line"],
            "contact_distance_voxels": r["distance_voxels"],
        }
        for r in rows
    ]


def discrepancy_stats(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Summary of the per-touch contact discrepancies (touches where both made contact)."""
    d = np.array([r["distance_voxels"] for r in rows if r["distance_voxels"] is not None])
    same_outcome = sum(r["outcome_physical"] == r["outcome_ideal_same_line"] for r in rows)
    out: dict[str, Any] = {
        "touches": len(rows),
        "both_contact": int(d.size),
        "same_outcome": int(same_outcome),
    }
    if d.size:
        within = sum(1 for r in rows if r["neighbour"] is True)
        out.update(
            {
                "equal_voxel": int(np.count_nonzero(d == 0)),
                "within_26_neighbourhood": int(within),
                "fraction_within_26_neighbourhood": float(within / d.size),
                "mean_voxels": float(d.mean()),
                "median_voxels": float(np.median(d)),
                "max_voxels": float(d.max()),
            }
        )
    return out
