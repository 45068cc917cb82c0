"""Time per choice of the line-scoring strategies at N = 100, R = 40 (bundled objects).

    python bench/bench_lines.py [--objects mug can banana] [--repeat 5]

For each object (generator hypotheses, seed 0) and a partial truth of three ideal touches, it
times ``select`` of: variance with the thesis's target rule (the reference), variance, entropy
and information-gain scored by their lines, each cold (a new strategy: the lines are traversed)
and warm (the same strategy again on an unchanged projected shape: the lines come from its
cache), and global-entropy with the hypotheses' outcomes under both updates. Prints the
median milliseconds per choice and the ratio to the reference. Target (issue "touches that
teach"): information-gain at most 100 ms per choice; issue "the study at scale": the local
choices at most 20 ms. Then, per object, the traversal of every candidate line of that state
(``core.geometry.traverse_many_flat``, as a choice runs it) against the same lines traversed
one at a time (``core.geometry.traverse``), with the ratio, and a check that both give the
same voxels.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from core.belief import Belief
from core.experiments.config import RunConfig
from core.experiments.inputs import Resolver
from core.geometry import (
    approach_lines,
    approach_vector,
    approach_vectors,
    surface_voxels,
    traverse,
    traverse_many_flat,
)
from core.lines import packed_full
from core.probe import IdealProbe
from core.strategies import Strategy, candidate_targets, make_strategy
from core.truth import PartialTruth


def timed(fn: Callable[[], object], repeat: int) -> float:
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return statistics.median(out) * 1000.0


def time_choice(
    name: str, opts: dict[str, object], belief: Belief, truth: PartialTruth, reps: int
) -> tuple[float, float]:
    """Median ms per choice of a new strategy (cold) and of one that chose before (warm)."""
    rng = np.random.default_rng(0)

    def cold() -> Strategy:
        s = make_strategy(name, **opts)
        s.select(belief, truth, rng)
        return s

    ms_cold = timed(cold, reps)
    warm = cold()
    return ms_cold, timed(lambda: warm.select(belief, truth, rng), reps)


def time_traversal(
    belief: Belief, truth: PartialTruth, reps: int
) -> tuple[int, float, float, bool]:
    """The candidate lines of this state (every surface voxel of the projected shape, ending
    where every hypothesis is occupied): batched ms, one-at-a-time ms, the same voxels?"""
    p, _ = candidate_targets(belief, frozenset(), truth)
    targets = np.argwhere(surface_voxels(p))
    entry, d = approach_lines(p.shape, targets, approach_vectors(p, targets))
    stop = packed_full(belief).reshape(p.shape)
    ms_batch = timed(lambda: traverse_many_flat(entry, d, p.shape, stop=stop), reps)
    flats, counts = traverse_many_flat(entry, d, p.shape, stop=stop)

    def one_at_a_time() -> list[NDArray[np.int64]]:
        out = []
        for e, a in zip(entry, d, strict=True):
            v = traverse(e, a, p.shape)  # the whole line, cut at its first stop voxel
            hit = np.flatnonzero(stop[v[:, 0], v[:, 1], v[:, 2]])
            out.append(v[: hit[0] + 1] if hit.size else v)
        return out

    ms_single = timed(one_at_a_time, 1)
    single = one_at_a_time()
    same = all(
        np.array_equal(flats[m, : counts[m]], np.ravel_multi_index(tuple(v.T), p.shape))
        for m, v in enumerate(single)
    )
    return len(targets), ms_batch, ms_single, same


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", nargs="*", default=["mug", "can", "banana"])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    variants: list[tuple[str, dict[str, object]]] = [
        ("variance", {"score": "target"}),
        ("variance", {}),
        ("entropy", {}),
        ("information-gain", {}),
        ("global-entropy", {"update": "least-change"}),
        ("global-entropy", {"update": "thesis"}),
    ]
    traversals: list[tuple[str, int, float, float, bool]] = []
    print("| object | strategy | cold ms | warm ms | cold / variance [target] |")
    print("|---|---|---|---|---|")
    for name in args.objects:
        inputs = Resolver(RunConfig(object=name, seed=0)).inputs()
        belief = Belief(inputs.hypotheses)
        truth = PartialTruth(belief.shape)
        probe = IdealProbe(inputs.ground_truth)
        p, cand = candidate_targets(belief)
        for f in cand[:: max(1, cand.size // 3)][:3]:
            t = np.array(np.unravel_index(f, p.shape))
            truth.add(probe.touch(t, approach_vector(p, t)))
        ref = None
        for strategy_name, opts in variants:
            label = strategy_name + (f" [{opts['score']}]" if "score" in opts else " [line]")
            if "update" in opts:
                label += f" ({opts['update']})"

            reps = 1 if strategy_name == "global-entropy" else args.repeat
            ms_cold, ms_warm = time_choice(strategy_name, opts, belief, truth, reps)
            ref = ms_cold if ref is None else ref
            print(f"| {name} | {label} | {ms_cold:.0f} | {ms_warm:.0f} | {ms_cold / ref:.1f} |")
        traversals.append((name, *time_traversal(belief, truth, args.repeat)))
    print(
        "\n| object | candidate lines | batched ms | one line at a time ms | ratio | same voxels |"
    )
    print("|---|---|---|---|---|---|")
    for name, lines, ms_batch, ms_single, same in traversals:
        print(
            f"| {name} | {lines} | {ms_batch:.1f} | {ms_single:.0f} | {ms_single / ms_batch:.0f} | {same} |"
        )


if __name__ == "__main__":
    main()
