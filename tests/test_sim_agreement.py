"""Physical (floating fingertip) vs ideal probe on bundled objects: contact voxels agree.

The 5 mm sphere and the convex decomposition make the physical contact land in
the ideal probe's contact voxel or one of its 26 neighbours; what remains (a
sphere clipping a rim the ideal ray passes over, a concavity the sphere cannot
enter) is rare. Low targets near the table come back ``obstructed`` (the
fingertip scrapes the table), which the ideal ray cannot know about.
"""

from __future__ import annotations

import collections

import numpy as np
import pytest

from core.geometry import approach_vector, start_voxel, surface_voxels
from core.grid import Grid
from core.objects import list_objects, load_object
from core.probe import IdealProbe
from core.voxelize import ground_truth_voxels
from sim.decompose import decompose
from sim.probe import PhysicalProbe

OBJECTS = ("can", "banana", "horseshoe")
FAST_COACD = {
    "threshold": 0.1,
    "mcts_iterations": 40,
    "resolution": 1000,
    "preprocess_resolution": 30,
}


@pytest.mark.slow
def test_floating_contact_voxels_match_the_ideal_probe():
    available = set(list_objects())
    names = [n for n in OBJECTS if n in available]
    if not names:
        pytest.skip("bundled objects not available")
    rng = np.random.default_rng(0)
    agree = total = 0
    outcomes = collections.Counter()
    reasons = collections.Counter()
    for name in names:
        obj = load_object(name)
        grid = Grid.fit(obj.mesh.bounds, 40, 32)
        gt = ground_truth_voxels(obj.mesh, grid)
        probe = PhysicalProbe(
            obj, grid, fingertip="floating", decomposition=decompose(obj.mesh, **FAST_COACD)
        )
        ideal = IdealProbe(gt)
        surf = np.argwhere(surface_voxels(gt))
        for t in surf[rng.choice(len(surf), 15, replace=False)]:
            a = approach_vector(gt, t)
            s = start_voxel(gt.shape, t, a)
            oi, op = ideal.touch(t, a, s), probe.touch(t, a, s)
            outcomes[(str(oi.outcome), str(op.outcome))] += 1
            if "reason" in op.extras:
                reasons[op.extras["reason"].split(":")[-1].strip()] += 1
            if oi.outcome == "contact" and op.outcome == "contact":
                total += 1
                agree += int(np.abs(oi.contact_voxel - op.contact_voxel).max() <= 1)
    rate = agree / max(total, 1)
    print(
        f"contact-voxel agreement (same or 26-neighbour): {agree}/{total} = {rate:.3f}; outcomes {dict(outcomes)}; reasons {dict(reasons)}"
    )
    assert total >= 25
    assert rate >= 0.9
