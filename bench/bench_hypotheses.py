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


def measure(src: str, name: str, n: int, resolution: int, seed: int, with_oracle: bool) -> dict:
    """One table row for a bundled object (src "bundled") or a mesh file (src "ycb", name = path)."""
    from core.grid import Grid
    from core.hypotheses import generate_hypotheses
    from core.objects import load_mesh, load_object
    from core.view import render_depth_view
    from core.voxelize import ground_truth_voxels

    obj = load_object(name) if src == "bundled" else load_mesh(name)
    grid = Grid.fit(obj.mesh.bounds, resolution=resolution, span=int(round(0.8 * resolution)))
    t = time.perf_counter()
    gt = ground_truth_voxels(obj.mesh, grid)
    t_gt = time.perf_counter() - t
    t = time.perf_counter()
    view = render_depth_view(obj.mesh, grid)
    t_view = time.perf_counter() - t
    t = time.perf_counter()
    h = generate_hypotheses(view, grid, n=n, seed=seed)
    t_gen = time.perf_counter() - t
    unknown = view.view_unknown
    t = time.perf_counter()
    orc = oracle(h, gt) if with_oracle else float("nan")
    t_orc = time.perf_counter() - t
    return {
        "name": obj.name,
        "src": src,
        "mean": jaccard(h.mean(axis=0) >= 0.5, gt),
        "best": best_single(h, gt),
        "oracle": orc,
        "spread": float(h[:, unknown].std(axis=0).mean()) if unknown.any() else 0.0,
        "view_ok": bool(
            (h[:, view.view_occupied] >= 0.5).all() and (h[:, view.view_free] < 0.5).all()
        ),
        "free_gt": int((view.view_free & gt).sum()),
        "gt": int(gt.sum()),
        "t_gt": t_gt,
        "t_view": t_view,
        "t_gen": t_gen,
        "t_oracle": t_orc,
    }


def main(argv: list[str] | None = None) -> int:
    from concurrent.futures import ProcessPoolExecutor

    from core.objects import list_objects

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100)
    ap.add_argument("--resolution", type=int, default=40)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--objects", default="", help="comma-separated subset of names")
    ap.add_argument("--no-oracle", action="store_true", help="skip the (slow) oracle weights")
    ap.add_argument("--jobs", type=int, default=1, help="objects measured in parallel processes")
    args = ap.parse_args(argv)

    objs = [("bundled", name) for name in list_objects()]
    if SHARED.is_dir():
        objs += [("ycb", str(p)) for p in sorted(SHARED.glob("*.obj"))]
    if args.objects:
        keep = set(args.objects.split(","))
        objs = [o for o in objs if Path(o[1]).stem in keep]

    jobs = [
        (src, name, args.n, args.resolution, args.seed, not args.no_oracle) for src, name in objs
    ]
    if args.jobs > 1:
        with ProcessPoolExecutor(args.jobs) as pool:
            rows = list(pool.map(measure, *zip(*jobs, strict=True)))
    else:
        rows = [measure(*j) for j in jobs]

    head = (
        f"{'object':20s} {'src':7s} {'mean':>6s} {'best':>6s} {'oracle':>6s} {'gain':>6s} {'spread':>6s} "
        f"{'view':>4s} {'free&gt':>7s} {'gt s':>5s} {'view s':>6s} {'gen s':>6s} {'orc s':>6s}"
    )
    print(f"N = {args.n}, R = {args.resolution}, seed {args.seed}, default camera")
    print(head)
    print("-" * len(head))
    failures = []
    for r in rows:
        print(
            f"{r['name']:20s} {r['src']:7s} {r['mean']:6.3f} {r['best']:6.3f} {r['oracle']:6.3f} "
            f"{r['oracle'] - r['mean']:+6.3f} {r['spread']:6.3f} {'ok' if r['view_ok'] else 'FAIL':>4s} "
            f"{r['free_gt']:7d} {r['t_gt']:5.2f} {r['t_view']:6.2f} {r['t_gen']:6.2f} {r['t_oracle']:6.1f}"
        )
        if not 0.3 <= r["mean"] <= 0.9:
            failures.append(f"{r['name']}: mean-shape Jaccard {r['mean']:.3f} outside [0.3, 0.9]")
        if r["best"] >= 0.97:
            failures.append(f"{r['name']}: best single hypothesis {r['best']:.3f} >= 0.97")
        if not r["view_ok"]:
            failures.append(f"{r['name']}: a hypothesis contradicts the view")
    print("-" * len(head))
    mean = lambda k: float(np.mean([r[k] for r in rows]))  # noqa: E731
    m_mean, m_best, m_orc = mean("mean"), mean("best"), mean("oracle")
    print(
        f"{'mean over ' + str(len(rows)):28s} {m_mean:6.3f} {m_best:6.3f} {m_orc:6.3f} {m_orc - m_mean:+6.3f}"
        f"{'':27s} {mean('t_gen'):6.2f}"
    )
    if not np.isnan(m_orc) and m_orc - m_mean < 0.05:
        failures.append(
            f"oracle weights beat the mean shape by {m_orc - m_mean:.3f} < 0.05 on average"
        )
    print("PASS" if not failures else "FAIL:\n  " + "\n  ".join(failures))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
