"""Benchmark of the physical probe (prints its figures).

* median wall seconds per touch with the arm on a fixed object, and simulated
  seconds per wall second (real-time factor), over contact touches and overall;
* the same for the floating fingertip (reference in the same run);
* decomposition seconds per object, first run (empty cache) and cache hit.

* both with the new checks off (fixed object, point observations, no pre-check) and on
  (a free object: settling and the motion / toppled checks; the reachability
  pre-check over every candidate line before each touch; contact patches), on the
  same lines, and the ratio on/off in the same run.

Run: ``python bench/bench_sim.py [--objects mug can ...] [--touches 30]``.
Aims (issues 4, 10): <= 1 s wall per touch with the arm, >= 10x real time; median
< 0.1 s per arm touch with the checks on.

``--decomposition-table`` instead compares coacd settings per object: first-run
seconds (each setting in its own empty cache; objects one after another, with
the 1-minute load average), the time as a ratio to the reference setting
(``old``, the pre-tuning defaults) in the same run, number of parts and the
geometric fidelity of :func:`sim.decompose.decomposition_fidelity` (volume IoU,
union/mesh volume, outer-surface-to-mesh mean and 95th percentile, mesh-to-
outer-surface 95th percentile, mm). Default meshes: every ``*.obj`` in
``../shared/objects`` (beside the project) if present (else the bundled ``--objects``).
``python bench/bench_sim.py --decomposition-table [--settings old default] [--mesh-dir D]``
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

#: coacd settings compared by ``--decomposition-table`` (``{}`` = decompose()'s defaults).
DECOMPOSITION_SETTINGS: dict[str, dict[str, float | int]] = {
    "old": {"threshold": 0.05, "max_convex_hull": -1, "mcts_iterations": 150, "resolution": 2000},
    "default": {},
    "m100": {"threshold": 0.05, "max_convex_hull": -1, "mcts_iterations": 100, "resolution": 2000},
    "t08m100": {
        "threshold": 0.08,
        "max_convex_hull": -1,
        "mcts_iterations": 100,
        "resolution": 2000,
    },
    "cap32m100": {
        "threshold": 0.05,
        "max_convex_hull": 32,
        "mcts_iterations": 100,
        "resolution": 2000,
    },
    "t08m100r1000": {"threshold": 0.08, "mcts_iterations": 100, "resolution": 1000},
    "t065m100r1000": {"threshold": 0.065, "mcts_iterations": 100, "resolution": 1000},
    "t05m100r1000": {"threshold": 0.05, "mcts_iterations": 100, "resolution": 1000},
}
YCB_DIR = str(Path(__file__).resolve().parents[2] / "shared" / "objects")


def decomposition_table(sources: list, settings: list[str], seed: int) -> int:
    """Print seconds, parts and fidelity per object and coacd setting (see module doc)."""
    from core.objects import load_mesh, load_object
    from sim.decompose import decompose, decomposition_fidelity

    caches = {s: tempfile.mkdtemp(prefix=f"tg-bench-coacd-{s}-") for s in settings}
    ref = settings[0]
    print(f"reference setting for the time ratio: {ref!r}")
    for s in settings:
        print(f"  {s:10s} {DECOMPOSITION_SETTINGS[s] or 'decompose() defaults'}")
    head = (
        f"{'object':20s} {'setting':10s} {'load':>5s} {'seconds':>8s} {'x ref':>6s} "
        f"{'parts':>5s} {'IoU':>6s} {'vol':>6s} {'out>mesh':>8s} {'p95':>6s} {'mesh>out':>8s}"
    )
    print(head + "\n" + "-" * len(head))
    totals = {s: 0.0 for s in settings}
    worst = {s: 0.0 for s in settings}
    for name, path in sources:
        obj = load_mesh(path) if path is not None else load_object(name)
        ref_s = None
        for s in settings:
            os.environ["TACTILE_GLANCES_CACHE"] = caches[s]
            load = os.getloadavg()[0]
            d = decompose(obj.mesh, timeout_s=600.0, **DECOMPOSITION_SETTINGS[s])
            assert not d.cache_hit
            ref_s = d.seconds if s == ref else ref_s
            totals[s] += d.seconds
            worst[s] = max(worst[s], d.seconds)
            f = decomposition_fidelity(obj.mesh, d.parts, np.random.default_rng(seed))
            print(
                f"{name[:20]:20s} {s:10s} {load:5.2f} {d.seconds:8.2f} "
                f"{d.seconds / ref_s:6.2f} {d.n_parts:5d} {f.iou:6.3f} {f.volume_ratio:6.3f} "
                f"{f.outer_to_mesh_mean_mm:8.2f} {f.outer_to_mesh_p95_mm:6.2f} "
                f"{f.mesh_to_outer_p95_mm:8.2f}" + ("  FALLBACK " + d.reason if d.fallback else ""),
                flush=True,
            )
    for s in settings:
        print(
            f"{s:10s} total {totals[s]:7.1f} s  worst {worst[s]:6.1f} s  "
            f"ratio to {ref!r} {totals[s] / max(totals[ref], 1e-9):.2f}"
        )
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", nargs="+", default=["mug", "can", "banana"])
    ap.add_argument("--touches", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--mesh-dir", default=None, help="use every *.obj in this folder instead of --objects"
    )
    ap.add_argument(
        "--decomposition-table",
        action="store_true",
        help="compare coacd settings (seconds, parts, fidelity) instead of timing touches",
    )
    ap.add_argument(
        "--settings",
        nargs="+",
        default=["old", "default"],
        choices=sorted(DECOMPOSITION_SETTINGS),
        help="coacd settings for --decomposition-table (the first is the time reference)",
    )
    ap.add_argument(
        "--coacd-setting",
        default="default",
        choices=sorted(DECOMPOSITION_SETTINGS),
        help="coacd setting for the touch benchmark (default: decompose()'s defaults)",
    )
    args = ap.parse_args()
    os.environ["TACTILE_GLANCES_CACHE"] = tempfile.mkdtemp(prefix="tg-bench-sim-")
    if args.decomposition_table:
        from pathlib import Path

        mesh_dir = args.mesh_dir or (YCB_DIR if Path(YCB_DIR).is_dir() else None)
        sources = (
            [(p.stem, p) for p in sorted(Path(mesh_dir).glob("*.obj"))]
            if mesh_dir
            else [(n, None) for n in args.objects]
        )
        return decomposition_table(sources, args.settings, args.seed)

    from core.geometry import approach_vector, start_voxel, surface_voxels
    from core.grid import Grid
    from core.objects import load_object
    from core.probe import IdealProbe
    from core.voxelize import ground_truth_voxels
    from sim.decompose import decompose
    from sim.probe import PhysicalProbe

    print(f"coacd setting {args.coacd_setting!r}: {DECOMPOSITION_SETTINGS[args.coacd_setting]}")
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
        d1 = decompose(obj.mesh, **DECOMPOSITION_SETTINGS[args.coacd_setting])
        d2 = decompose(obj.mesh, **DECOMPOSITION_SETTINGS[args.coacd_setting])
        assert d2.cache_hit
        decs[name] = (obj, d2)
        print(
            f"{name:10s} {d1.n_parts:5d} {d1.seconds:8.2f} {d2.seconds:9.4f}  fallback={d1.fallback}"
        )

    from core.patch import PatchingProbe

    for fingertip in ("arm", "floating"):
        medians = {}
        for checks in ("off", "on"):
            rng = np.random.default_rng(args.seed)  # the same lines with the checks off and on
            walls, sims, cwalls, csims = [], [], [], []
            outcomes: dict[str, int] = {}
            agree = both = 0
            for obj, dec in decs.values():
                grid = Grid.fit(obj.mesh.bounds, 40, 32)
                gt = ground_truth_voxels(obj.mesh, grid)
                # checks on: a free object (settling, motion watch, moved/toppled checks), the
                # reachability pre-check over every candidate line before each touch, patches
                probe = PhysicalProbe(
                    obj,
                    grid,
                    fingertip=fingertip,
                    decomposition=dec,
                    object_mode="free" if checks == "on" else "fixed",
                )
                touching = PatchingProbe(probe, grid, 0.005) if checks == "on" else probe
                ideal = IdealProbe(gt)
                surf = np.argwhere(surface_voxels(gt))
                approaches = np.array([approach_vector(gt, t) for t in surf])
                for t in surf[rng.choice(len(surf), args.touches, replace=False)]:
                    a = approach_vector(gt, t)
                    t0 = time.perf_counter()
                    if checks == "on":
                        probe.feasible(surf, approaches)
                    pre = time.perf_counter() - t0
                    o = touching.touch(t, a, start_voxel(gt.shape, t, a))
                    wall = time.perf_counter() - t0
                    oi = ideal.touch(t, a, None)
                    if o.outcome == "contact" and oi.outcome == "contact":
                        both += 1
                        agree += int(np.abs(o.contact_voxel - oi.contact_voxel).max() <= 1)
                    outcomes[str(o.outcome)] = outcomes.get(str(o.outcome), 0) + 1
                    walls.append(wall if checks == "on" else o.extras["wall_time_s"] + pre)
                    sims.append(o.extras["sim_time_s"])
                    if o.outcome == "contact":
                        cwalls.append(walls[-1])
                        csims.append(o.extras["sim_time_s"])
            medians[checks] = float(np.median(walls))
            print(
                f"{fingertip:9s} checks {checks:3s} touches={len(walls)} outcomes={outcomes}\n"
                f"          median wall s/touch (contact) = {np.median(cwalls):.3f}, (all) = {np.median(walls):.3f}\n"
                f"          sim s per wall s (contact) = {sum(csims) / sum(cwalls):.1f}, (all) = {sum(sims) / sum(walls):.1f}\n"
                f"          contact voxel = ideal's or a 26-neighbour: {agree}/{both}"
            )
        print(
            f"{fingertip:9s} median wall s/touch: checks off {medians['off']:.3f}, on "
            f"{medians['on']:.3f}, ratio on/off {medians['on'] / medians['off']:.2f}"
        )
    return 0


if __name__ == "__main__":
    t0 = time.perf_counter()
    rc = main()
    print(f"total {time.perf_counter() - t0:.1f} s")
    raise SystemExit(rc)
