"""Benchmark of the physical probe (prints its figures).

* median wall seconds per touch with the arm on a fixed object, and simulated
  seconds per wall second (real-time factor), over contact touches and overall;
* the same for the floating fingertip (reference in the same run);
* decomposition seconds per object, first run (empty cache) and cache hit.

Run: ``python bench/bench_sim.py [--objects mug can ...] [--touches 30]``.
Aims (issue 4): <= 1 s wall per touch with the arm, >= 10x real time.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", nargs="+", default=["mug", "can", "banana"])
    ap.add_argument("--touches", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--mesh-dir", default=None, help="use every *.obj in this folder instead of --objects"
    )
    args = ap.parse_args()
    os.environ["TACTILE_GLANCES_CACHE"] = tempfile.mkdtemp(prefix="tg-bench-sim-")

    from core.geometry import approach_vector, start_voxel, surface_voxels
    from core.grid import Grid
    from core.objects import load_object
    from core.probe import IdealProbe
    from core.voxelize import ground_truth_voxels
    from sim.decompose import decompose
    from sim.probe import PhysicalProbe

    print(f"{'object':10s} {'parts':>5s} {'first s':>8s} {'cached s':>9s}")
    decs = {}
    from pathlib import Path

    from core.objects import load_mesh

    sources = (
        [(p.stem, p) for p in sorted(Path(args.mesh_dir).glob("*.obj"))]
        if args.mesh_dir
        else [(n, None) for n in args.objects]
    )
    for name, path in sources:
        obj = load_mesh(path) if path is not None else load_object(name)
        d1 = decompose(obj.mesh)
        d2 = decompose(obj.mesh)
        assert d2.cache_hit
        decs[name] = (obj, d2)
        print(
            f"{name:10s} {d1.n_parts:5d} {d1.seconds:8.2f} {d2.seconds:9.4f}  fallback={d1.fallback}"
        )

    rng = np.random.default_rng(args.seed)
    for fingertip in ("arm", "floating"):
        walls, sims, cwalls, csims = [], [], [], []
        outcomes: dict[str, int] = {}
        agree = both = 0
        for obj, dec in decs.values():
            grid = Grid.fit(obj.mesh.bounds, 40, 32)
            gt = ground_truth_voxels(obj.mesh, grid)
            probe = PhysicalProbe(obj, grid, fingertip=fingertip, decomposition=dec)
            ideal = IdealProbe(gt)
            surf = np.argwhere(surface_voxels(gt))
            for t in surf[rng.choice(len(surf), args.touches, replace=False)]:
                a = approach_vector(gt, t)
                o = probe.touch(t, a, start_voxel(gt.shape, t, a))
                oi = ideal.touch(t, a, None)
                if o.outcome == "contact" and oi.outcome == "contact":
                    both += 1
                    agree += int(np.abs(o.contact_voxel - oi.contact_voxel).max() <= 1)
                outcomes[str(o.outcome)] = outcomes.get(str(o.outcome), 0) + 1
                walls.append(o.extras["wall_time_s"])
                sims.append(o.extras["sim_time_s"])
                if o.outcome == "contact":
                    cwalls.append(o.extras["wall_time_s"])
                    csims.append(o.extras["sim_time_s"])
        print(
            f"{fingertip:9s} touches={len(walls)} outcomes={outcomes}\n"
            f"          median wall s/touch (contact) = {np.median(cwalls):.3f}, (all) = {np.median(walls):.3f}\n"
            f"          sim s per wall s (contact) = {sum(csims) / sum(cwalls):.1f}, (all) = {sum(sims) / sum(walls):.1f}\n"
            f"          contact voxel = ideal's or a 26-neighbour: {agree}/{both}"
        )
    return 0


if __name__ == "__main__":
    t0 = time.perf_counter()
    rc = main()
    print(f"total {time.perf_counter() - t0:.1f} s")
    raise SystemExit(rc)
