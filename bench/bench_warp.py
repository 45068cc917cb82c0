"""Benchmark of the hypotheses' warp (``--warp``; prints its figures, ratios in the same run).

1. One warp of N = 100 hypotheses on a 40^3 grid (sigma 2, cap 1 voxel) against the same
   resampling done one hypothesis at a time (``scipy.ndimage.map_coordinates`` per
   hypothesis); the two agree bit for bit. The warp resamples the hypotheses that share an
   offset in one :func:`core.warp.trilinear` pass (8 corners in ndimage's order, vectorised
   over those hypotheses; the offsets take a few values). Before 2026-12-24 it was one
   ndimage call over a (hypothesis, x, y, z) box, which weighs 16 corners where 8 do (the
   hypothesis axis is interpolated too): ~56 ms against the loop's ~22 ms; now ~21 ms against
   ~28 ms (same run, shared machine).
2. One exploration (10 touches, variance [line], tempered, ideal probe) with and without the
   warp: seconds and the ratio (what a warped run costs: the warp, and the belief's tables
   rebuilt after every contact, in the update), and per touch the choice's, the update's and
   the metrics' time (issue 17: a choice at most 20 ms, the metrics at most 10 ms).

The belief is bench_core's synthetic one (100 perturbed soft ellipsoids).

    python bench/bench_warp.py [--repeat 20]
"""

from __future__ import annotations

import argparse
import os
import time

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402
from bench_core import synthetic_belief  # noqa: E402
from scipy.ndimage import map_coordinates  # noqa: E402

from core import Belief, IdealProbe, make_strategy  # noqa: E402
from core.explore import explore  # noqa: E402
from core.warp import REACH_SIGMAS, surface_offsets, warp_to_contact  # noqa: E402


def loop_warp(h, p, a, sigma, cap):
    """The reference: every hypothesis resampled on its own over the same box."""
    out = h.copy()
    delta = surface_offsets(h, p, a, cap)
    reach = int(np.ceil(REACH_SIGMAS * sigma))
    lo = np.maximum(p - reach, 0)
    hi = np.minimum(p + reach + 1, np.array(h.shape[1:]))
    axes = [np.arange(lo[d], hi[d], dtype=np.float64) for d in range(3)]
    x = np.stack(np.meshgrid(*axes, indexing="ij"), axis=0)
    g = np.exp(-((x - p.reshape(3, 1, 1, 1)) ** 2).sum(axis=0) / (2 * sigma * sigma))
    for i in np.flatnonzero(delta != 0):
        coords = x + delta[i] * a.reshape(3, 1, 1, 1) * g
        vals = map_coordinates(h[i], coords, order=1, mode="nearest")
        out[i, lo[0] : hi[0], lo[1] : hi[1], lo[2] : hi[2]] = np.clip(vals, 0, 1)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=20)
    args = ap.parse_args()
    print(f"bench_warp: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}")
    h, gt = synthetic_belief()
    h = np.asarray(h, dtype=np.float32)
    p = np.argwhere(gt)[len(np.argwhere(gt)) // 2]  # a voxel of the truth
    a = np.array([0.3, 0.4, -0.866])
    a = a / np.linalg.norm(a)
    t0 = time.perf_counter()
    for _ in range(args.repeat):
        fast = warp_to_contact(h, p, a, 2.0, 1.0)
    t_fast = (time.perf_counter() - t0) / args.repeat
    t0 = time.perf_counter()
    for _ in range(max(1, args.repeat // 4)):
        ref = loop_warp(h, p, a, 2.0, 1.0)
    t_loop = (time.perf_counter() - t0) / max(1, args.repeat // 4)
    err = float(np.abs(fast - ref).max())
    print("\n(1) one warp, N = 100, R = 40, sigma 2, cap 1")
    print(f"  vectorised {t_fast * 1e3:7.1f} ms   per-hypothesis loop {t_loop * 1e3:7.1f} ms   "
          f"ratio x{t_loop / t_fast:.1f}   max |difference| {err:.1e}")  # fmt: skip
    print("\n(2) one exploration, 10 touches, variance [line], tempered, ideal probe")
    b = Belief(h)
    times = {}
    for warp in (0.0, 2.0):
        t0 = time.perf_counter()
        ex = explore(b, gt, IdealProbe(gt), make_strategy("variance"), touches=10, seed=0,
                     update="tempered", warp=warp)  # fmt: skip
        times[warp] = time.perf_counter() - t0
        sel = 1e3 * float(np.median([r.select_s for r in ex.records[1:]]))
        upd = 1e3 * float(np.median([r.update_s for r in ex.records[1:]]))
        print(
            f"  warp {warp:g}: {times[warp]:6.2f} s   J {ex.jaccard[0]:.3f} -> {ex.jaccard[-1]:.3f}"
            f"   a touch after the first (median): select {sel:5.1f} ms, update {upd:5.1f} ms,"
            f" metrics {1e3 * ex.metrics_s / len(ex.records):5.1f} ms (mean)"
        )
    print(f"  warped / fixed: x{times[2.0] / times[0.0]:.2f}   (issue 17's targets: a choice "
          "<= 20 ms, metrics <= 10 ms a touch; the warp's table rebuild is the update's)")  # fmt: skip


if __name__ == "__main__":
    main()
