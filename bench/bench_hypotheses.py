"""Quality and speed of the built-in hypothesis generator (issue 3's table).

For every bundled object and every mesh in ``../shared/objects`` (N = 100, R = 40,
seed 0, default camera) it prints:

* ``mean``: Jaccard of the plain mean shape (weights 1/N, >= 0.5) vs the ground truth;
  must lie in [0.3, 0.9];
* ``best``: the best single hypothesis's Jaccard; must stay below 0.97;
* ``oracle``: Jaccard of weights optimised on the full ground truth
  (``core.metrics.oracle_weights``, normalised weights); the mean over objects must
  beat the mean of ``mean`` by at least 0.05;
* ``spread``: mean per-voxel standard deviation over the unknown voxels (how much
  the hidden side differs between hypotheses);
* ``view``: whether every hypothesis is >= 0.5 on view_occupied and < 0.5 on view_free;
* ``free&gt``: ground-truth voxels the view calls free (a limit of one depth image);
* ``gen s``: seconds to generate the 100 hypotheses (also ground truth and view).

Run: ``python bench/bench_hypotheses.py [--n 100] [--resolution 40] [--objects a,b]``.
Exit status 1 if a quality rule fails.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

SHARED = Path(__file__).resolve().parents[2] / "shared" / "objects"


def jaccard(a: np.ndarray, b: np.ndarray) -> float:
    union = np.count_nonzero(a | b)
    return 1.0 if union == 0 else np.count_nonzero(a & b) / union


def best_single(h: np.ndarray, gt: np.ndarray) -> float:
    s = h.reshape(len(h), -1) >= 0.5
    g = gt.reshape(-1)
    inter = s[:, g].sum(axis=1)
    union = s.sum(axis=1) + g.sum() - inter
    return float((inter / np.maximum(union, 1)).max())


def oracle(h: np.ndarray, gt: np.ndarray) -> float:
    try:
        from core.belief import Belief
        from core.metrics import oracle_weights
    except ImportError:  # core.metrics not there yet
        return float("nan")
    return float(oracle_weights(Belief(h), gt)[1])


def main(argv: list[str] | None = None) -> int:
    from core.grid import Grid
    from core.hypotheses import generate_hypotheses
    from core.objects import list_objects, load_mesh, load_object
    from core.view import render_depth_view
    from core.voxelize import ground_truth_voxels

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100)
    ap.add_argument("--resolution", type=int, default=40)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--objects", default="", help="comma-separated subset of names")
    ap.add_argument("--no-oracle", action="store_true")
    args = ap.parse_args(argv)

    objs = [("bundled", name, lambda n=name: load_object(n)) for name in list_objects()]
    if SHARED.is_dir():
        objs += [("ycb", p.stem, lambda p=p: load_mesh(p)) for p in sorted(SHARED.glob("*.obj"))]
    if args.objects:
        keep = set(args.objects.split(","))
        objs = [o for o in objs if o[1] in keep]

    head = f"{'object':22s} {'src':7s} {'mean':>6s} {'best':>6s} {'oracle':>6s} {'gain':>6s} {'spread':>6s} {'view':>5s} {'free&gt':>7s} {'gt s':>5s} {'view s':>6s} {'gen s':>6s}"
    print(head)
    print("-" * len(head))
    rows, failures = [], []
    for src, name, load in objs:
        obj = load()
        grid = Grid.fit(obj.mesh.bounds, resolution=args.resolution)
        t = time.perf_counter()
        gt = ground_truth_voxels(obj.mesh, grid)
        t_gt = time.perf_counter() - t
        t = time.perf_counter()
        view = render_depth_view(obj.mesh, grid)
        t_view = time.perf_counter() - t
        t = time.perf_counter()
        h = generate_hypotheses(view, grid, n=args.n, seed=args.seed)
        t_gen = time.perf_counter() - t
        mean = jaccard(h.mean(axis=0) >= 0.5, gt)
        best = best_single(h, gt)
        orc = float("nan") if args.no_oracle else oracle(h, gt)
        unknown = view.view_unknown
        spread = float(h[:, unknown].std(axis=0).mean()) if unknown.any() else 0.0
        ok_view = bool(
            (h[:, view.view_occupied] >= 0.5).all() and (h[:, view.view_free] < 0.5).all()
        )
        free_gt = int((view.view_free & gt).sum())
        rows.append((mean, best, orc, t_gen))
        gain = orc - mean
        print(
            f"{name:22s} {src:7s} {mean:6.3f} {best:6.3f} {orc:6.3f} {gain:+6.3f} {spread:6.3f} "
            f"{'ok' if ok_view else 'FAIL':>5s} {free_gt:7d} {t_gt:5.2f} {t_view:6.2f} {t_gen:6.2f}",
            flush=True,
        )
        if not 0.3 <= mean <= 0.9:
            failures.append(f"{name}: mean-shape Jaccard {mean:.3f} outside [0.3, 0.9]")
        if best >= 0.97:
            failures.append(f"{name}: best single hypothesis {best:.3f} >= 0.97")
        if not ok_view:
            failures.append(f"{name}: a hypothesis contradicts the view")
    arr = np.array(rows)
    print("-" * len(head))
    m_mean, m_best, m_orc, m_gen = np.nanmean(arr, axis=0) if len(arr) else (0, 0, 0, 0)
    print(
        f"{'mean over ' + str(len(rows)):30s} {m_mean:6.3f} {m_best:6.3f} {m_orc:6.3f} {m_orc - m_mean:+6.3f}"
        f"{'':26s} {m_gen:6.2f}"
    )
    if not np.isnan(m_orc) and m_orc - m_mean < 0.05:
        failures.append(
            f"oracle weights beat the mean shape by {m_orc - m_mean:.3f} < 0.05 on average"
        )
    print("PASS" if not failures else "FAIL:\n  " + "\n  ".join(failures))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
