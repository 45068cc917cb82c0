"""Tables of docs/study.md's "Held-out seeds": today's default loop on seeds no setting was
chosen on, against the same scans and seeds without the warp and with the old default.

    python bench/heldout_tables.py results/study_heldout results/study_heldout_least_change \
        results/study_heldout_fixed --csv docs/results/study_heldout_runs.csv

Reads every run folder's summary.json under the sweep folders (``docs/study_heldout.toml``:
variance [line], tempered, ``--warp 2``; ``docs/study_heldout_least_change.toml``: the same
with least-change; ``docs/study_heldout_fixed.toml``: both scores x both updates at ``--warp
0``), keys the runs by (score, update, warp) and (scan, seed), and prints per configuration the mean J_0, J_1, J_10, the gains at touch 1, over touches 2-10 and in
all, the share of repeats, the median number of touches on which the Jaccard rose and the
runs ending below J_0; then the paired differences the issues name, with 95% Student-t
intervals and two-sided Wilcoxon signed-rank p-values. ``--csv`` writes one row per run;
``--probe physical`` reads the physical runs instead (``docs/study_heldout_physical.toml`` at
``--warp 2`` and ``0``).
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np
from scipy.stats import wilcoxon

from core.experiments.stats import holm, paired_by_cluster, t_interval

Config = tuple[str, str, float]  # score, update, warp
#: today's default, its counterpart without the warp, the default before issue 15
DEFAULT: Config = ("line", "tempered", 2.0)
FIXED: Config = ("line", "tempered", 0.0)
OLD: Config = ("target", "least-change", 0.0)
LEAST: Config = ("line", "least-change", 2.0)  # the default with the update before it


def label(c: Config) -> str:
    return f"variance [{c[0]}], {c[1]}, warp {c[2]:g}"


def read(
    folders: list[Path], probe: str = "ideal", weights: str = "normalized"
) -> dict[Config, dict[tuple[str, int], dict[str, object]]]:
    out: dict[Config, dict[tuple[str, int], dict[str, object]]] = {}
    for folder in folders:
        for f in sorted(folder.glob("runs/*/summary.json")):
            s = json.loads(f.read_text())
            c = s["config"]
            if c["weights"] != weights or c["probe"] != probe:
                continue
            key = (str(c["score"]), str(c["update"]), float(c["warp"]))
            out.setdefault(key, {})[(str(c["object"]), int(c["seed"]))] = {
                "jaccard": np.asarray(s["jaccard"], dtype=float),
                "repeats": [int(bool(x)) for x in s.get("repeats", [])],
                "commit": s["versions"].get("git_commit", ""),
            }
    return out


def p_value(x: np.ndarray) -> str:
    return f"{wilcoxon(x).pvalue:.2g}" if np.any(x != 0) else "1"


def summary_row(c: Config, runs: dict[tuple[str, int], dict[str, object]]) -> str:
    j = np.stack([np.asarray(r["jaccard"]) for r in runs.values()])
    rep = np.concatenate([np.asarray(r["repeats"], dtype=float) for r in runs.values()])
    rises = np.median((np.diff(j, axis=1) > 1e-12).sum(axis=1))
    below = float(np.mean(j[:, -1] < j[:, 0] - 1e-12))
    return (
        f"| {label(c)} | {j.shape[0]} | {j[:, 0].mean():.3f} | {j[:, 1].mean():.3f} | "
        f"{j[:, -1].mean():.3f} | {t_interval(j[:, 1] - j[:, 0]).text()} | "
        f"{t_interval(j[:, -1] - j[:, 1]).text()} | {t_interval(j[:, -1] - j[:, 0]).text()} | "
        f"{rep.mean():.0%} | {rises:g} | {below:.0%} |"
    )


def paired_row(
    a: Config, b: Config, runs: dict[Config, dict[tuple[str, int], dict[str, object]]]
) -> tuple[list[str], float]:
    """The row's cells and its J_10 Wilcoxon p (before the Holm column is put in)."""
    keys = sorted(set(runs[a]) & set(runs[b]))
    ja = np.stack([np.asarray(runs[a][k]["jaccard"]) for k in keys])
    jb = np.stack([np.asarray(runs[b][k]["jaccard"]) for k in keys])
    d10 = ja[:, -1] - jb[:, -1]
    d210 = (ja[:, -1] - ja[:, 1]) - (jb[:, -1] - jb[:, 1])
    # the same J_10 difference with each scan's seeds as one value (its mean)
    scan = paired_by_cluster(
        {k: float(x) for k, x in zip(keys, ja[:, -1], strict=True)},
        {k: float(x) for k, x in zip(keys, jb[:, -1], strict=True)},
        lambda key: key[0],
    )
    assert scan is not None
    p10 = float(wilcoxon(d10).pvalue) if np.any(d10 != 0) else 1.0
    cells = [f"{label(a)} - {label(b)}", str(len(keys)), t_interval(d10).text(), f"{p10:.2g}",
             f"{np.mean(d10 > 1e-12):.0%}", t_interval(d210).text(), p_value(d210),
             str(scan.difference.n), scan.difference.text(), f"{scan.p_value:.2g}"]  # fmt: skip
    return cells, p10


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folders", nargs="+", type=Path)
    ap.add_argument("--csv", type=Path, default=None, help="write one row per run here")
    ap.add_argument("--probe", default="ideal", choices=("ideal", "physical"))
    ap.add_argument("--weights", default="normalized", choices=("normalized", "unnormalized"))
    args = ap.parse_args()
    runs = read(args.folders, args.probe, args.weights)
    if not runs:
        sys.exit(f"no finished {args.probe} {args.weights} runs under "
                 f"{', '.join(map(str, args.folders))}")  # fmt: skip
    print("| configuration | runs | J_0 | J_1 | J_10 | gain at touch 1 | gain over touches 2-10 "
          "| gain J_0 -> J_10 | repeats | touches that raise J (median) | runs ending below J_0 |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    order = [c for c in (DEFAULT, LEAST, FIXED, ("line", "least-change", 0.0),
                         ("target", "tempered", 0.0), OLD) if c in runs]  # fmt: skip
    for c in order + sorted(set(runs) - set(order)):
        print(summary_row(c, runs[c]))
    print()
    print(
        "| paired on (scan, seed) | pairs | J_10 difference [95% CI] | p (Wilcoxon) | Holm p | "
        "better in | gain over touches 2-10 difference | p | scans | J_10 difference by scan "
        "(its seeds' mean) | p |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    pairs = [(DEFAULT, OLD), (DEFAULT, FIXED), (DEFAULT, LEAST),
             (LEAST, ("line", "least-change", 0.0)), (FIXED, ("line", "least-change", 0.0)),
             (FIXED, ("target", "tempered", 0.0)), (("line", "least-change", 0.0), OLD)]  # fmt: skip
    made = [paired_row(a, b, runs) for a, b in pairs if a in runs and b in runs]
    # J_10's p Holm-adjusted over this table's comparisons (a family-wise 5%)
    for (cells, _), adjusted in zip(made, holm([p for _, p in made]), strict=True):
        print("| " + " | ".join([*cells[:4], f"{adjusted:.2g}", *cells[4:]]) + " |")
    commits = sorted({str(r["commit"]) for rr in runs.values() for r in rr.values()})
    print(f"\nsource commits: {', '.join(commits)}")
    if args.csv is not None:
        with args.csv.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["score", "update", "warp", "object", "seed", "jaccard", "repeats"])
            for c in sorted(runs):
                for (obj, seed), r in sorted(runs[c].items()):
                    w.writerow([*c, obj, seed, " ".join(f"{x:.6f}" for x in r["jaccard"]),
                                " ".join(map(str, r["repeats"]))])  # fmt: skip
        print(f"wrote {args.csv}")


if __name__ == "__main__":
    main()
