"""Is it the IK or the pre-check? Lines the arm's pre-check lets through, tried with the IK.

For one object and arm, before any touch: a seeded sample of the candidate lines that pass
``PhysicalProbe.feasible``; for each, the pre-approach IK exactly as a touch starts it
(``driver.start``); every failure is tried again from 30 random joint configurations with
300 iterations each. Prints how many failed and how many more seeds rescued (issue 18: the
wasted calls were mostly pre-approach IK failures).

Run: ``python bench/ik_rescue.py [--arm jaco] [--object ycb:003_cracker_box] [--lines 60]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from core.belief import Belief
from core.experiments.config import RunConfig
from core.experiments.inputs import Resolver
from core.experiments.probes import make_probe
from core.geometry import approach_vectors
from core.strategies.base import candidate_targets, flat_to_voxels
from core.truth import PartialTruth
from sim.reach import pre_approach


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--arm", default="jaco")
    ap.add_argument("--object", default="ycb:003_cracker_box")
    ap.add_argument("--lines", type=int, default=60)
    ap.add_argument("--seeds", type=int, default=30)
    args = ap.parse_args()
    cfg = RunConfig.from_dict({"object": args.object, "probe": "physical", "arm": args.arm})
    inp = Resolver(cfg).inputs()
    probe = make_probe(cfg, inp)
    b = Belief(inp.hypotheses)
    p, cand = candidate_targets(b, frozenset(), PartialTruth(b.shape))
    t = flat_to_voxels(p.shape, cand)
    a = approach_vectors(p, t)
    ok = np.flatnonzero(probe.feasible(t, a))
    rng = np.random.default_rng(0)
    idx = rng.choice(ok, size=min(args.lines, ok.size), replace=False)
    pre, d = pre_approach(probe.grid, probe.grid_pose, t[idx], a[idx], probe.standoff)
    drv = probe.driver
    ik = drv.ik  # type: ignore[attr-defined]
    lo = np.where(np.isfinite(ik.lower), ik.lower, -np.pi)
    hi = np.where(np.isfinite(ik.upper), ik.upper, np.pi)
    failed = rescued = 0
    t0 = time.perf_counter()
    for k in range(len(idx)):
        if drv.start(pre[k], d[k], position_tol=probe.position_tol, angle_tol=probe.angle_tol).ok:
            continue
        failed += 1
        seeds = [lo + (hi - lo) * rng.random(lo.size) for _ in range(args.seeds)]
        r = ik.solve_from_seeds(seeds, pre[k], d[k], position_tol=probe.position_tol / 2,
                                angle_tol=probe.angle_tol / 2, max_iters=300)  # fmt: skip
        rescued += bool(r.ok(probe.position_tol, probe.angle_tol))
    probe.close()
    print(f"{args.arm} on {args.object}: {len(idx)} lines that pass the pre-check, pre-approach "
          f"IK failed on {failed}, {args.seeds} random seeds x 300 iterations rescued {rescued} "
          f"({time.perf_counter() - t0:.1f} s)")  # fmt: skip


if __name__ == "__main__":
    main()
