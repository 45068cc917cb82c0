"""Benchmark of the algorithmic core (prints its figures; ratios measured in the same run).

1. One weight update (N = 100, ~400 observed voxels, 40 stages): SLSQP with the
   analytic gradient (working set, and plain over all weights) against the
   same SLSQP driven by finite-difference gradients (the straightforward port
   of the thesis's fmincon call). Target: >= 20x, same or better soft Jaccard.
2. One ``global-entropy`` choice on a 40^3 belief with ~1000 surface voxels:
   the batched look-ahead against the thesis's per-candidate loop (cast, full
   SLSQP ``update_weights``, ``H_all``), the loop timed on a sample of
   candidates and scaled to all of them. Target: >= 200x. Also the brute-force
   loop with the fast path's own semantics (same sample), and how the fast
   look-ahead's ``H_all`` ranks the sample compared with the SLSQP look-ahead.
3. One ``expected-global-entropy`` choice: seconds.

The belief is synthetic (100 perturbed soft ellipsoids around a ground-truth
ellipsoid), built here so the benchmark needs nothing but ``core``.

    python bench/bench_core.py [--sample 12] [--seed 0] [--sections 1,2,3]

(``--sections 2 --fd-sample 0`` is the quick look at the global-entropy figures.)
"""

from __future__ import annotations

import argparse
import os
import time

# one BLAS thread: the machine is shared and the batched code is memory-bound;
# set these variables yourself to measure something else
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402
from scipy.stats import spearmanr  # noqa: E402

from core import Belief, IdealProbe, PartialTruth, approach_vector, make_strategy, update_weights  # noqa: E402
from core.least_change import least_change_weights  # noqa: E402
from core.optimise import optimise_weights, value_and_grad  # noqa: E402
from core.strategies import (  # noqa: E402
    ExpectedGlobalEntropyStrategy,
    GlobalEntropyStrategy,
    candidate_targets,
)


def synthetic_belief(r: int = 40, n: int = 100, seed: int = 0):
    """Ground truth: a rotated ellipsoid; hypotheses: perturbed soft ellipsoids."""
    rng = np.random.default_rng(seed)
    g = np.stack(np.meshgrid(*[np.arange(r) + 0.5] * 3, indexing="ij"), -1)
    c0 = np.full(3, r / 2)
    radii = np.array([13.5, 10.5, 7.5]) * r / 40

    def dist(c, rad, rot):
        q = g - c
        ca, sa = np.cos(rot), np.sin(rot)
        x = ca * q[..., 0] - sa * q[..., 1]
        y = sa * q[..., 0] + ca * q[..., 1]
        return np.sqrt((x / rad[0]) ** 2 + (y / rad[1]) ** 2 + (q[..., 2] / rad[2]) ** 2)

    gt = dist(c0, radii, 0.3) <= 1.0
    h = np.empty((n, r, r, r), np.float32)
    for i in range(n):
        d = dist(
            c0 + rng.normal(0, 1.5, 3), radii * rng.uniform(0.75, 1.3, 3), 0.3 + rng.normal(0, 0.3)
        )
        h[i] = 1.0 / (1.0 + np.exp((d - 1.0) * 8.0))
    h[h < 1e-3] = 0.0
    h[h > 1 - 1e-3] = 1.0
    return h, gt


def truth_from_touches(belief, gt, min_voxels, seed):
    """Random ideal touches until the partial truth has >= min_voxels voxels."""
    rng = np.random.default_rng(seed)
    probe = IdealProbe(gt)
    s = make_strategy("random")
    t = PartialTruth(belief.shape)
    while len(t) < min_voxels:
        sel = s.select(belief, t, rng, ground_truth=gt)
        t.add(probe.touch(sel.target, sel.approach, sel.start))
    return t


def timed(f, repeat=1):
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = f()
        best = min(best, time.perf_counter() - t0)
    return best, out


def bench_update(h, gt, seed):
    print("\n(1) one weight update: N = 100, 40 stages, k 10 -> 7500")
    print(f"{'mode':<13} {'variant':<34} {'seconds':>8} {'ratio':>7} {'J_soft(k_end)':>14}")
    for mode in ("normalized", "unnormalized"):
        b = Belief(h, mode=mode)
        t = truth_from_touches(b, gt, 400, seed)
        s_obs = b.flat_hypotheses[:, t.indices].astype(np.float64)
        o = t.values
        rows = []
        for name, kw in [
            ("SLSQP + finite differences (ref)", {"gradient": "finite-difference"}),
            ("SLSQP + analytic, all weights", {"working_set": False}),
            ("SLSQP + analytic, working set", {}),
        ]:
            sec, w = timed(
                lambda kw=kw, b=b, s_obs=s_obs, o=o, mode=mode: optimise_weights(
                    b.weights, s_obs, o, mode, **kw
                )
            )
            rows.append((name, sec, value_and_grad(w, s_obs, o, 7500.0)[0]))
        sec, res = timed(
            lambda b=b, s_obs=s_obs, o=o, mode=mode: least_change_weights(
                s_obs.T, o, b.weights, mode=mode
            ),
            repeat=5,
        )
        rows.append(
            (
                f"least-change QP ({res.status})",
                sec,
                value_and_grad(res.weights, s_obs, o, 7500.0)[0],
            )
        )
        ref = rows[0][1]
        for name, sec, j in rows:
            print(f"{mode:<13} {name:<34} {sec:8.3f} {ref / sec:6.1f}x {j:14.5f}")
        print(f"{'':<13} ({len(t)} observed voxels, {int(o.sum())} occupied)")


def mid_run_state(h, gt, mode, step, touches, seed):
    """A belief after a few real entropy touches (a state the strategies meet mid-run)."""
    b = Belief(h, mode=mode)
    probe = IdealProbe(gt)
    rng = np.random.default_rng(seed)
    t = PartialTruth(b.shape)
    ent = make_strategy("entropy")
    for _ in range(touches):
        sel = ent.select(b, t, rng)
        t.add(probe.touch(sel.target, sel.approach, sel.start))
        b = update_weights(b, t, step_size=step)
    return b, t


def bench_global(h, gt, seed, sample, fd_sample, touches=2):
    print("\n(2) one global-entropy choice (belief 40^3, N = 100)")
    print(f"{'state':<26} {'variant':<56} {'s/choice':>9} {'ratio':>8}")
    states = []
    for mode, step in (("unnormalized", 1.0), ("normalized", 0.6)):
        b, t = mid_run_state(h, gt, mode, step, touches, seed)
        p, cand = candidate_targets(b, truth=t)
        rng = np.random.default_rng(seed)
        fast = GlobalEntropyStrategy(step_size=step)
        sec_fast, _ = timed(lambda fast=fast, b=b, t=t, rng=rng: fast.select(b, t, rng), repeat=2)
        sub = np.sort(
            np.random.default_rng(seed + 1).choice(cand, min(sample, cand.size), replace=False)
        )
        sec_slsqp, h_slsqp = timed(
            lambda b=b, t=t, p=p, sub=sub, step=step: GlobalEntropyStrategy(
                lookahead="slsqp", step_size=step
            ).scores(b, t, p, sub)
        )
        sec_loop, h_loop = timed(
            lambda b=b, t=t, p=p, sub=sub, step=step: GlobalEntropyStrategy(
                lookahead="loop", step_size=step
            ).scores(b, t, p, sub)
        )
        h_fast = fast.scores(b, t, p, sub)
        per_slsqp = sec_slsqp / sub.size * cand.size
        per_loop = sec_loop / sub.size * cand.size
        label = f"{mode}, step {step:g}"
        print(
            f"{label:<26} {'thesis loop: cast + update_weights (SLSQP) + H_all (ref)':<56} {per_slsqp:9.1f} {1.0:7.1f}x"
        )
        probe = IdealProbe(p)

        def port_loop(cands, gradient, working_set, b=b, t=t, p=p, step=step, probe=probe):
            for f in cands:
                tgt = np.array(np.unravel_index(f, b.shape))
                t2 = t.copy()
                t2.add(probe.touch(tgt, approach_vector(p, tgt), None))
                s_obs = b.flat_hypotheses[:, t2.indices].astype(np.float64)
                w = optimise_weights(
                    b.weights, s_obs, t2.values, b.mode, gradient=gradient, working_set=working_set
                )
                b.with_weights(b.weights + step * (w - b.weights)).global_entropy()

        for name, n_s, grad, ws in (
            ("same loop, SLSQP + analytic gradient over all weights", sample, "analytic", False),
            (
                "same loop, SLSQP + finite differences (fmincon port)",
                fd_sample,
                "finite-difference",
                False,
            ),
        ):
            if n_s <= 0:
                continue
            sec_p, _ = timed(
                lambda n_s=n_s, grad=grad, ws=ws, sub=sub: port_loop(sub[:n_s], grad, ws)
            )
            per_p = sec_p / min(n_s, sub.size) * cand.size
            print(f"{'':<26} {name:<56} {per_p:9.1f} {per_slsqp / per_p:7.2f}x")
        print(
            f"{'':<26} {'fast-path semantics, one candidate at a time':<56} {per_loop:9.1f} {per_slsqp / per_loop:7.1f}x"
        )
        print(
            f"{'':<26} {'batched look-ahead (the global-entropy strategy)':<56} {sec_fast:9.2f} {per_slsqp / sec_fast:7.1f}x"
        )
        rho = spearmanr(h_slsqp, h_fast)[0]
        print(
            f"{'':<26} {cand.size} candidates, {len(t)} observed voxels, H_all now {b.global_entropy():.0f} bits;"
            f" loops timed on {sub.size} candidates and scaled"
        )
        print(
            f"{'':<26} fast vs one-at-a-time: max |dH| {np.abs(h_fast - h_loop).max():.1e} bits;"
            f" fast vs SLSQP look-ahead: Spearman {rho:.2f}, mean |dH| {np.abs(h_fast - h_slsqp).mean():.0f}"
            f" bits (spread of SLSQP's H: {np.std(h_slsqp):.0f})"
        )
        states.append((b, t, step))
    return states


def bench_expected(states):
    print("\n(3) one expected-global-entropy choice (same states)")
    for b, t, step in states:
        s = ExpectedGlobalEntropyStrategy(step_size=step)
        p, cand = candidate_targets(b, truth=t)
        owner, *_ = s.outcomes(b, p, cand)
        sec, _ = timed(lambda s=s, b=b, t=t: s.select(b, t, np.random.default_rng(0)))
        print(
            f"{b.mode:<13} {cand.size} candidates, {owner.size} first-contact outcomes with"
            f" p >= {s.min_probability:g}: {sec:.2f} s per choice"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--sample", type=int, default=12, help="candidates timed in the per-candidate loops"
    )
    ap.add_argument(
        "--fd-sample",
        type=int,
        default=2,
        help="candidates timed in the finite-difference loop (0: skip)",
    )
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--sections", default="1,2,3", help="comma-separated sections to run (1, 2, 3)")
    args = ap.parse_args()
    sections = {int(x) for x in args.sections.split(",") if x.strip()}
    print(f"bench_core: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}")
    h, gt = synthetic_belief(seed=args.seed)
    if 1 in sections:
        bench_update(h, gt, args.seed)
    if sections & {2, 3}:
        states = bench_global(h, gt, args.seed, args.sample, args.fd_sample)
        if 3 in sections:
            bench_expected(states)


if __name__ == "__main__":
    main()
