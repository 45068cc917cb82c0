"""Do touches teach? Repeats, weight moves and gains of strategy variants, paired on (object, seed).

    python bench/touches_teach.py                                  # 10 bundled objects x 3 seeds
    python bench/touches_teach.py --objects ycb:025_mug ycb:011_banana --seeds 0 1
    python bench/touches_teach.py --variants variance:target variance:line information-gain

Ideal probe, least-change update, the run's defaults otherwise (N = 100, R = 40, 10 touches),
no upper bounds (so it is quick). A variant is ``STRATEGY[:SCORE][:key=value,...]`` (strategy
options such as ``aggregate=max`` or ``radius=1``). Per variant it prints the repeats per 10
touches (core.audit), the share of touches whose update moved the weights, the share whose
target was observed, the mean gain after touch 1 (J_1 - J_0), over touches 2-10 (J_K - J_1) and
in all (J_K - J_0) with 95% t-intervals, and, paired with the first variant on the same (object,
seed), the difference of J_K - J_0 with its interval and the Wilcoxon p-value.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import time
from typing import Any

import numpy as np
from scipy import stats

from core.belief import Belief
from core.experiments.config import RunConfig
from core.experiments.inputs import Resolver
from core.experiments.stats import t_interval
from core.explore import explore
from core.probe import IdealProbe
from core.strategies import make_strategy

OBJECTS = ("mug", "can", "bottle", "banana", "bowl", "cup", "drill", "hammer", "horseshoe",
           "pitcher")  # fmt: skip


def parse_variant(text: str) -> tuple[str, dict[str, Any]]:
    parts = text.split(":")
    name, opts = parts[0], {}
    for part in parts[1:]:
        if part in ("line", "target"):
            opts["score"] = part
        else:
            for kv in part.split(","):
                k, v = kv.split("=")
                try:
                    opts[k] = float(v) if "." in v else int(v)
                except ValueError:
                    opts[k] = v
    return name, opts


def one(job: tuple[str, int, str, str, int]) -> dict[str, Any]:
    obj, seed, variant, mode, touches = job
    config = RunConfig(object=obj, seed=seed, weights=mode)  # type: ignore[arg-type]
    inputs = Resolver(config).inputs()
    name, opts = parse_variant(variant)
    if name in ("global-entropy", "expected-global-entropy"):
        opts.setdefault("update", "least-change")
    strategy = make_strategy(name, **opts)
    t0 = time.perf_counter()
    ex = explore(
        Belief(inputs.hypotheses, mode=mode),
        inputs.ground_truth,
        IdealProbe(inputs.ground_truth),
        strategy,
        touches=touches,
        seed=seed,
        hidden=inputs.hidden,
    )
    recs = ex.records
    return {
        "object": obj,
        "seed": seed,
        "variant": variant,
        "jaccard": ex.jaccard,
        "repeats": sum(r.repeat for r in recs),
        "moved": sum(r.weights_moved > 0 for r in recs),
        "target_observed": sum(r.target_observed for r in recs),
        "nothing": ex.nothing_to_learn,
        "touches": len(recs),
        "select_s": float(np.mean([r.select_s for r in recs])) if recs else 0.0,
        "seconds": time.perf_counter() - t0,
    }


def interval(x: np.ndarray) -> str:
    """Mean with its 95% Student-t interval (``core.experiments.stats``)."""
    return t_interval(x).text()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", nargs="*", default=list(OBJECTS))
    ap.add_argument("--seeds", nargs="*", type=int, default=[0, 1, 2])
    ap.add_argument("--variants", nargs="*", default=["variance:target", "variance:line"])
    ap.add_argument("--weights", default="normalized")
    ap.add_argument("--touches", type=int, default=10)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    jobs = [
        (o, s, v, args.weights, args.touches)
        for o in args.objects
        for s in args.seeds
        for v in args.variants
    ]
    with mp.get_context("spawn").Pool(args.workers) as pool:
        rows = pool.map(one, jobs, chunksize=1)
    by: dict[str, dict[tuple[str, int], dict[str, Any]]] = {v: {} for v in args.variants}
    for r in rows:
        by[r["variant"]][(r["object"], r["seed"])] = r
    base = args.variants[0]
    print(f"{len(args.objects)} objects x {len(args.seeds)} seeds, {args.weights}, "
          f"{args.touches} touches")  # fmt: skip
    print("| variant | repeats / run | moved | target seen | nothing | gain J1-J0 | gain JK-J1 "
          "| gain JK-J0 | paired vs first | Wilcoxon p | select s |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for v in args.variants:
        rs = list(by[v].values())
        n = sum(r["touches"] for r in rs)
        j = np.array([r["jaccard"] for r in rs])
        g1, g2, gk = j[:, 1] - j[:, 0], j[:, -1] - j[:, 1], j[:, -1] - j[:, 0]
        keys = sorted(by[v])
        d = np.array([
            (by[v][k]["jaccard"][-1] - by[v][k]["jaccard"][0])
            - (by[base][k]["jaccard"][-1] - by[base][k]["jaccard"][0])
            for k in keys
        ])  # fmt: skip
        p = stats.wilcoxon(d).pvalue if np.any(d != 0) else 1.0
        print(
            f"| {v} | {np.mean([r['repeats'] for r in rs]):.2f} "
            f"| {sum(r['moved'] for r in rs) / n:.0%} "
            f"| {sum(r['target_observed'] for r in rs) / n:.0%} "
            f"| {sum(r['nothing'] for r in rs) / n:.0%} "
            f"| {interval(g1)} | {interval(g2)} | {interval(gk)} "
            f"| {interval(d) if v != base else '-'} | {p:.2g} "
            f"| {np.mean([r['select_s'] for r in rs]):.3f} |"
        )


if __name__ == "__main__":
    main()
