"""Sweep benchmark: prints its figures (no assertions).

1. An ideal sweep of ``random``, ``variance``, ``entropy`` x both weight modes
   x 10 touches on one object (R = 40, N = 100) with the default local
   process pool; target: under 60 s once the object's hypotheses, ground
   truth and upper bounds are prepared (that one-off cost, shared by every run
   on the object and cached on disk, is printed separately, as is a cold
   sweep including it).
2. The same six runs sequentially in one process (workers = 1) and on the Ray
   backend (a local instance): runs per minute of each, and the speed-ups as
   ratios measured in the same session.
3. ``global-entropy`` and ``expected-global-entropy``: seconds per touch
   (selection, probe, update) over a few touches.
4. One shape picture (R = 40): seconds (target under 2 s).

Usage: ``python bench/bench_sweep.py [--object mug] [--touches 10] [--lookahead-touches 3]``
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--object", default="mug")
    ap.add_argument("--touches", type=int, default=10)
    ap.add_argument("--lookahead-touches", type=int, default=3)
    ap.add_argument("--resolution", type=int, default=40)
    ap.add_argument("--n", type=int, default=100)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument(
        "--keep-cache", action="store_true", help="use the normal cache, not a fresh one"
    )
    args = ap.parse_args()

    tmp = Path(tempfile.mkdtemp(prefix="bench-sweep-"))
    if not args.keep_cache:
        os.environ["TACTILE_GLANCES_CACHE"] = str(tmp / "cache")

    from core.experiments.config import RunConfig
    from core.experiments.inputs import Inputs, Resolver
    from core.experiments.run import cached_upper_bounds, run_experiment, single_threaded_blas
    from core.experiments.sweep import SweepSpec, default_workers, run_sweep

    workers = args.workers or default_workers()
    base = {"resolution": args.resolution, "n": args.n, "touches": args.touches}
    spec = SweepSpec(
        objects=[args.object],
        strategies=["random", "variance", "entropy"],
        weights=["normalized", "unnormalized"],
        base=base,
    )
    print(f"object {args.object}, R = {args.resolution}, N = {args.n}, {args.touches} touches, "
          f"{workers} workers, {os.cpu_count()} CPUs")  # fmt: skip

    # cold: everything from scratch (hypotheses, ground truth, upper bounds, runs)
    t0 = time.perf_counter()
    run_sweep(spec, tmp / "cold", workers=workers, progress=False)
    cold_s = time.perf_counter() - t0
    print(f"cold sweep (6 runs, incl. preparation): {cold_s:7.1f} s")

    # the one-off preparation, measured alone on a fresh cache
    os.environ["TACTILE_GLANCES_CACHE"] = str(tmp / "cache-prep")
    with single_threaded_blas():
        t0 = time.perf_counter()
        r = Resolver(RunConfig(object=args.object, resolution=args.resolution, n=args.n))
        inputs: Inputs = r.inputs()
        t1 = time.perf_counter()
        from core.belief import Belief

        for mode in ("normalized", "unnormalized"):
            cached_upper_bounds(Belief(inputs.hypotheses, mode=mode), inputs.ground_truth)
        t2 = time.perf_counter()
    print(f"  preparation: hypotheses + ground truth {t1 - t0:6.1f} s, "
          f"upper bounds (2 modes) {t2 - t1:6.1f} s")  # fmt: skip

    # warm: the sweep itself (preparation cached)
    t0 = time.perf_counter()
    warm = run_sweep(spec, tmp / "warm", workers=workers, progress=False)
    warm_s = time.perf_counter() - t0
    ok = "OK" if warm_s < 60 else "ABOVE TARGET"
    print(f"warm sweep (6 runs, {workers} workers):       {warm_s:7.1f} s   target < 60 s: {ok}")

    t0 = time.perf_counter()
    run_sweep(spec, tmp / "seq", workers=1, progress=False)
    seq_s = time.perf_counter() - t0
    print(
        f"same sweep sequential (1 worker):        {seq_s:7.1f} s   pool speed-up x{seq_s / warm_s:.2f}"
    )
    print(f"runs per minute: 1 worker {6 * 60 / seq_s:6.1f}, {workers} workers "
          f"{6 * 60 / warm_s:6.1f} (x{seq_s / warm_s:.2f})")  # fmt: skip
    try:
        import ray  # noqa: F401

        t0 = time.perf_counter()
        run_sweep(spec, tmp / "ray", workers=workers, ray="local", progress=False)
        ray_s = time.perf_counter() - t0
        print(f"Ray backend (local, {workers} CPUs): {ray_s:7.1f} s, {6 * 60 / ray_s:6.1f} runs "
              f"per minute (x{seq_s / ray_s:.2f} of 1 worker, incl. Ray start-up)")  # fmt: skip
    except ImportError:
        print("Ray backend: not installed (pip install 'tactile-glances[ray]')")
    for row in warm.rows:
        print(f"  {row['strategy']:8s} {row['weights']:12s} J {float(row['jaccard_0']):.3f} -> "
              f"{float(row['jaccard_final']):.3f}  ({float(row['seconds']):5.1f} s)")  # fmt: skip

    # lookahead strategies: seconds per touch
    for strategy in ("global-entropy", "expected-global-entropy"):
        cfg = RunConfig(
            object=args.object,
            resolution=args.resolution,
            n=args.n,
            touches=args.lookahead_touches,
            strategy=strategy,
            plots=False,
        )
        res = run_experiment(cfg, tmp / strategy)
        recs = res.loop.exploration.records
        k = max(len(recs), 1)
        sel = sum(r.select_s for r in recs) / k
        upd = sum(r.update_s for r in recs) / k
        prb = sum(r.probe_s for r in recs) / k
        j = res.summary["jaccard"]
        print(f"{strategy:24s}: {sel + upd + prb:6.2f} s per touch (select {sel:6.2f}, "
              f"update {upd:5.2f}, probe {prb:5.3f}); J {j[0]:.3f} -> {j[-1]:.3f} "
              f"over {len(recs)} touches")  # fmt: skip

    # one picture
    import numpy as np

    from core.experiments import plots

    b = Belief(inputs.hypotheses)
    plots.jaccard_plot(tmp / "warm.png", {"x": [0.0, 1.0]})
    t0 = time.perf_counter()
    plots.shape_pictures(tmp / "shape.png", inputs.ground_truth, b.combined(), b.projected(),
                         contact_voxels=np.zeros((0, 3), int))  # fmt: skip
    print(
        f"shape picture (R = {args.resolution}): {time.perf_counter() - t0:5.2f} s (target < 2 s)"
    )
    print(f"files in {tmp}")


if __name__ == "__main__":
    main()
