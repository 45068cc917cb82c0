"""The learned prior against the generator on the same YCB views, by split category (issue 16).

For every YCB scan of the chosen categories (its run view: the pose and camera a
run uses) and seed, both priors sample N = 100 hypotheses of the same view and
:func:`core.prior.quality.prior_quality` measures them: mean-shape J, best and mean
single J, disagreement on hidden voxels, the variance's AUROC for the mean
shape's errors, ECE. It prints per category the means and learned - generator
paired over scans (mean [95% t interval], Wilcoxon p), writes one CSV row per
(scan, seed, prior), the time of 100 samples of each prior on one view (ratio in
the same run), and with ``--pictures DIR`` a grid of samples beside the truth and
a reliability diagram.

Run: ``python bench/bench_prior.py [--model assets/prior/completion.onnx]
[--categories holdout-model,holdout-view,trained-view] [--limit K] [--seeds 0]
[--csv docs/results/prior_eval.csv] [--pictures docs/prior]``.
"""

from __future__ import annotations

import argparse
import csv
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from core.experiments.stats import paired, t_interval
from core.hypotheses.generator import generate_hypotheses
from core.objects import load_ycb
from core.pipeline import prepare
from core.prior.learned import load_learned
from core.prior.quality import prior_quality, reliability
from core.prior.split import load_split

MEASURES = ("mean_shape_j", "best_single_j", "mean_single_j", "disagreement", "auroc", "ece")


def _pictures(folder: Path, examples: list[tuple[str, np.ndarray, dict[str, np.ndarray]]],
              pooled: dict[str, tuple[list, list]]) -> None:  # fmt: skip
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from core.experiments.plots import depth_map

    folder.mkdir(parents=True, exist_ok=True)
    k = 6
    fig, axes = plt.subplots(2 * len(examples), k + 2, figsize=(1.6 * (k + 2), 3.3 * len(examples)))
    for e, (name, truth, by_prior) in enumerate(examples):
        for p, (prior, hyps) in enumerate(by_prior.items()):
            row = axes[2 * e + p]
            shapes = [truth, hyps.mean(0) >= 0.5, *(h >= 0.5 for h in hyps[:k])]
            titles = ["truth", "mean", *(f"sample {i}" for i in range(k))]
            for ax, occ, title in zip(row, shapes, titles, strict=True):
                ax.imshow(
                    depth_map(occ, axis=1, reverse=True).T,
                    origin="lower",
                    cmap="magma",
                    vmin=0,
                    vmax=1,
                )
                ax.set_xticks([])
                ax.set_yticks([])
                ax.set_title(title, fontsize=7)
            row[0].set_ylabel(f"{name}\n{prior}", fontsize=7)
    fig.suptitle("Hypotheses seen from behind (+y, the side the camera does not see)", fontsize=9)
    fig.tight_layout()
    fig.savefig(folder / "prior_samples.png", dpi=90)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(4.2, 4.2))
    ax.plot([0, 1], [0, 1], color="grey", lw=0.8, ls="--")
    for prior, (ps, ys) in pooled.items():
        mean_p, freq, count = reliability(np.concatenate(ps), np.concatenate(ys))
        used = count > 0
        ax.plot(mean_p[used], freq[used], marker="o", label=prior)
    ax.set_xlabel("mean hypothesis probability (hidden voxels)")
    ax.set_ylabel("fraction occupied in the truth")
    ax.set_title("Reliability on hidden voxels", fontsize=9)
    ax.legend()
    fig.tight_layout()
    fig.savefig(folder / "prior_reliability.png", dpi=100)
    plt.close(fig)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", default=None, help="ONNX model (default: the shipped one)")
    ap.add_argument("--categories", default="holdout-model,holdout-view,trained-view")
    ap.add_argument("--limit", type=int, default=None, help="scans per category")
    ap.add_argument("--seeds", default="0")
    ap.add_argument("--n", type=int, default=100)
    ap.add_argument("--csv", default=None)
    ap.add_argument("--pictures", default=None)
    args = ap.parse_args()
    model = load_learned(args.model)
    split = load_split()
    cats = args.categories.split(",")
    seeds = [int(s) for s in args.seeds.split(",")]
    names = sorted(set(split.training_models) | set(split.holdout_models))
    scans: dict[str, list[str]] = defaultdict(list)
    for n in names:
        c = split.category(n)
        if c in cats and (args.limit is None or len(scans[c]) < args.limit):
            scans[c].append(n)
    rows: list[dict] = []
    pooled: dict[str, tuple[list, list]] = {"generator": ([], []), "learned": ([], [])}
    examples = []
    timing: dict[str, list[float]] = defaultdict(list)
    for cat in cats:
        for name in scans[cat]:
            obj = load_ycb(name)
            for seed in seeds:
                gen = prepare(obj, n=args.n, seed=seed)
                t0 = time.perf_counter()
                lrn = prepare(obj, n=args.n, seed=seed, model=model, use_cache=False)
                timing["learned (prepare, view + truth + samples)"].append(time.perf_counter() - t0)
                hidden = gen.view.view_unknown
                by_prior = {"generator": gen.hypotheses, "learned": lrn.hypotheses}
                for prior, hyps in by_prior.items():
                    q = prior_quality(hyps, gen.ground_truth, hidden)
                    rows.append({"scan": name, "category": cat, "seed": seed, "prior": prior, **q})
                    m = hidden.reshape(-1)
                    pooled[prior][0].append(hyps.reshape(len(hyps), -1)[:, m].mean(0))
                    pooled[prior][1].append(gen.ground_truth.reshape(-1)[m])
                if seed == seeds[0] and len(examples) < 3 and cat == cats[0]:
                    examples.append((name, gen.ground_truth, by_prior))
                print(f"{cat:14s} {name:28s} s{seed} " + " ".join(
                    f"{k}={rows[-2][k]:.3f}/{rows[-1][k]:.3f}" for k in MEASURES), flush=True)  # fmt: skip
    # speed: 100 samples of one view, both priors, same process
    obj = load_ycb(scans[cats[0]][0])
    prep = prepare(obj, n=2, seed=0)
    for _ in range(3):
        t = time.perf_counter()
        generate_hypotheses(prep.view, prep.grid, n=100, seed=0)
        timing["generator, 100 samples"].append(time.perf_counter() - t)
        t = time.perf_counter()
        model.sample(prep.view, prep.grid, n=100, seed=0)
        timing["learned, 100 samples"].append(time.perf_counter() - t)
    print("\nlearned vs generator, per category (learned - generator paired over scan x seed)")
    for cat in cats:
        sel = [r for r in rows if r["category"] == cat]
        if not sel:
            continue
        print(f"\n{cat}: {len(sel) // 2} views")
        for k in MEASURES:
            a = {(r["scan"], r["seed"]): r[k] for r in sel if r["prior"] == "learned"}
            b = {(r["scan"], r["seed"]): r[k] for r in sel if r["prior"] == "generator"}
            pr = paired(a, b)
            diff = "-" if pr is None else f"{pr.difference.text()} (p = {pr.p_value:.2g})"
            print(f"  {k:14s} generator {t_interval(list(b.values())).text()}  "
                  f"learned {t_interval(list(a.values())).text()}  diff {diff}")  # fmt: skip
    g, lt = np.median(timing["generator, 100 samples"]), np.median(timing["learned, 100 samples"])
    print(f"\n100 samples, median of 3: generator {g:.2f} s, learned {lt:.2f} s "
          f"(learned / generator = {lt / g:.2f})")  # fmt: skip
    print(f"model {model.path} sha256 {model.sha256[:12]}, {model.meta.get('steps')} steps")
    if args.csv:
        path = Path(args.csv)
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        print(f"rows in {path}")
    if args.pictures:
        _pictures(Path(args.pictures), examples, pooled)
        print(f"pictures in {args.pictures}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
