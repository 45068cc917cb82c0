"""Look-ahead fidelity and cost: the batched global-entropy look-ahead against the exact loop.

    python bench/bench_lookahead.py [--states 6] [--times]

(1) Fidelity, N = 20, R = 20, thesis update: for several objects and states (after 0-2
    variance touches), the batched look-ahead's predicted H_all per candidate against the
    exact per-candidate loop (cast on P, full SLSQP update, H_all): same choice, the rank of
    the batched choice in the exact ranking (1 = as good as the exact best; ties count as
    the same choice), Spearman correlation over candidates.
(2) With --times: seconds per choice at N = 100, R = 40 for global-entropy and
    expected-global-entropy under both updates (one BLAS thread).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.stats import spearmanr
from threadpoolctl import threadpool_limits

from core import Belief, IdealProbe, explore, load_object, make_strategy, prepare
from core.strategies import ExpectedGlobalEntropyStrategy, candidate_targets
from core.strategies.global_entropy import REFINE, GlobalEntropyStrategy

OBJECTS = ("mug", "can", "banana", "horseshoe", "bottle", "bowl")


def state(name: str, r: int, n: int, touches: int, mode: str):
    prep = prepare(load_object(name), resolution=r, n=n, seed=0)
    belief = Belief(prep.hypotheses, mode=mode)
    gt = prep.ground_truth
    ex = explore(
        belief, gt, IdealProbe(gt), make_strategy("variance"), touches=touches, seed=0,
        update="thesis",
    )  # fmt: skip
    return ex.belief, ex.truth


def fidelity(states: int) -> None:
    print("(1) batched vs exact look-ahead, global-entropy, thesis update, N = 20, R = 20")
    print(f"{'object':10s} {'mode':13s} {'touches':>7s} {'cands':>5s} {'same':>5s} "
          f"{'rank':>5s} {'spearman':>8s} {'batched s':>9s} {'exact s':>8s} "
          f"{'refined rank':>12s} {'refine s':>8s}")  # fmt: skip
    ranks = []
    ranks_refined = []
    cases = [(o, m, t) for o in OBJECTS for m in ("normalized", "unnormalized") for t in (0, 2)]
    for name, mode, touches in cases[:states]:
        belief, truth = state(name, 20, 20, touches, mode)
        p, cand = candidate_targets(belief, frozenset(), truth)
        t0 = time.perf_counter()
        fast = GlobalEntropyStrategy().scores(belief, truth, p, cand)
        t1 = time.perf_counter()
        exact = GlobalEntropyStrategy(lookahead="slsqp").scores(belief, truth, p, cand)
        t2 = time.perf_counter()
        rank = int(np.sum(exact < exact[int(np.argmin(fast))] - 1e-9)) + 1
        ranks.append(rank)
        strategy = GlobalEntropyStrategy()  # the default: batched, then the best REFINE exactly
        refined = strategy.refined_scores(belief, truth, p, cand, fast)
        t3 = time.perf_counter()
        strategy.refined_scores(belief, truth, p, cand, fast)
        refine_s = time.perf_counter() - t3
        rank_r = int(np.sum(exact < exact[int(np.argmin(refined))] - 1e-9)) + 1
        ranks_refined.append(rank_r)
        rho = spearmanr(fast, exact).statistic
        print(f"{name:10s} {mode:13s} {touches:7d} {cand.size:5d} "
              f"{'yes' if rank == 1 else 'no':>5s} {rank:5d} "
              f"{rho:8.3f} {t1 - t0:9.2f} {t2 - t1:8.1f} {rank_r:12d} {refine_s:8.2f}")  # fmt: skip
    r = np.array(ranks)
    print(f"batched choice = exact choice in {np.mean(r == 1):.0%}, among the exact top 3 in "
          f"{np.mean(r <= 3):.0%} of {r.size} states")  # fmt: skip
    rr = np.array(ranks_refined)
    print(f"refined (best {REFINE} rescored exactly): exact choice in {np.mean(rr == 1):.0%}, "
          f"among the exact top 3 in {np.mean(rr <= 3):.0%}")  # fmt: skip


def times() -> None:
    print("\n(2) seconds per choice, N = 100, R = 40 (after 2 variance touches)")
    for name in ("mug", "banana"):
        for mode in ("normalized", "unnormalized"):
            belief, truth = state(name, 40, 100, 2, mode)
            for cls in (GlobalEntropyStrategy, ExpectedGlobalEntropyStrategy):
                for update in ("thesis", "least-change"):
                    s = cls(update=update)
                    t0 = time.perf_counter()
                    sel = s.select(belief, truth, np.random.default_rng(0))
                    dt = time.perf_counter() - t0
                    print(f"{name:8s} {mode:13s} {s.name:24s} {update:12s} {dt:7.2f} s"
                          f"{'' if sel.informative else '  (nothing left to learn)'}")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--states", type=int, default=14, help="states (object, mode, touches)")
    ap.add_argument("--times", action="store_true", help="also time N = 100, R = 40 choices")
    args = ap.parse_args()
    with threadpool_limits(limits=1):
        fidelity(args.states)
        if args.times:
            times()


if __name__ == "__main__":
    main()
