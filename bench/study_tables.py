"""The docs/study.md tables that `tactile-glances report` does not write, from finished sweeps.

    python bench/study_tables.py results/study [--steps results/study_steps]
        [--patch results/study_patch --point results/study_physical]

From the main sweep (docs/study.toml): normalised vs unnormalised weights paired on
(scan, seed) (thesis 5.2); the gain by how good the hypotheses are (tertiles of the best
single hypothesis's Jaccard, 5.3); the share of the gap to the upper bounds the touches
close (5.6); scans whose volume lies partly outside the grid. From the step-size sweep
(docs/study_steps.toml): the gain per step size and paired against step 1 (5.5). From the
patch sweep and its point twin (docs/study_patch.toml, docs/study_physical.toml): patch - point
gain per strategy and probe, and the voxels a patch adds per contact. Means
over runs with 95% Student-t intervals; paired differences with the Wilcoxon p-value.
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

import numpy as np

from core.experiments.results import read_csv
from core.experiments.stats import paired, t_interval


def finished(root: Path) -> list[dict[str, str]]:
    return [r for r in read_csv(root / "runs.csv") if r["status"] == "finished"]


def gain(r: dict[str, str]) -> float:
    return float(r["jaccard_final"]) - float(r["jaccard_0"])


def main_tables(root: Path) -> list[str]:
    rows = finished(root)
    out = ["### 5.2 normalised vs unnormalised (gain, unnormalised - normalised)", ""]
    out += ["| strategy | pairs | difference [95% CI] | Wilcoxon p |", "|---|---|---|---|"]
    by: dict[tuple[str, str], dict[tuple[str, str], float]] = defaultdict(dict)
    for r in rows:
        by[(r["strategy"], r["weights"])][(r["object"], r["seed"])] = gain(r)
    for strategy in sorted({s for s, _ in by}):
        d = paired(by[(strategy, "unnormalized")], by[(strategy, "normalized")])
        if d is not None:
            out.append(
                f"| {strategy} | {d.difference.n} | {d.difference.text()} | {d.p_value:.2g} |"
            )
    best = np.array([float(r["best_single"]) for r in rows])
    cuts = np.quantile(best, [1 / 3, 2 / 3])
    out += ["", "### 5.3 by hypothesis quality (tertiles of the best single hypothesis's Jaccard)"]
    out += ["", f"Tertile bounds: {cuts[0]:.3f}, {cuts[1]:.3f}.", ""]
    out += ["| strategy | weights | low | middle | high |", "|---|---|---|---|---|"]
    groups: dict[tuple[str, str], list[list[float]]] = defaultdict(lambda: [[], [], []])
    for r, b in zip(rows, best, strict=True):
        groups[(r["strategy"], r["weights"])][int(np.searchsorted(cuts, b))].append(gain(r))
    for key in sorted(groups):
        cells = [f"{t_interval(g).text()} (n = {len(g)})" for g in groups[key]]
        out.append(f"| {key[0]} | {key[1]} | " + " | ".join(cells) + " |")
    out += ["", "### 5.6 share of the gap closed after 10 touches", ""]
    out += [
        "| strategy | weights | to the best single hypothesis | to the oracle weights |",
        "|---|---|---|---|",
    ]
    shares: dict[tuple[str, str], list[list[float]]] = defaultdict(lambda: [[], []])
    for r in rows:
        j0, jk = float(r["jaccard_0"]), float(r["jaccard_final"])
        for i, bound in enumerate((float(r["best_single"]), float(r["oracle_weights"]))):
            if bound - j0 > 0.02:  # runs whose start is already at the bound say nothing
                shares[(r["strategy"], r["weights"])][i].append((jk - j0) / (bound - j0))
    for key in sorted(shares):
        a, b = shares[key]
        out.append(
            f"| {key[0]} | {key[1]} | {t_interval(a).text(2)} (n = {len(a)}) "
            f"| {t_interval(b).text(2)} (n = {len(b)}) |"
        )
    outside: dict[str, float] = {}
    for r in rows:
        summary = json.loads((root / r["folder"] / "summary.json").read_text())
        v = summary.get("object", {}).get("volume_outside_grid")
        if v is not None:
            outside[r["object"]] = float(v)
    over = sorted((v, k) for k, v in outside.items() if v > 0.01)
    out += ["", f"Scans with more than 1% of their volume outside the grid: {len(over)} of "
            f"{len(outside)}" + (": " + ", ".join(f"{k} {v:.1%}" for v, k in over[::-1]) if over else "")]  # fmt: skip
    return out


def step_tables(root: Path) -> list[str]:
    rows = finished(root)
    by: dict[float, dict[tuple[str, str], float]] = defaultdict(dict)
    for r in rows:
        by[float(r["step_size"])][(r["object"], r["seed"])] = gain(r)
    out = ["### 5.5 step sizes (variance, normalised, least-change)", ""]
    out += [
        "| step size | runs | gain [95% CI] | minus step 1 [95% CI] | Wilcoxon p |",
        "|---|---|---|---|---|",
    ]
    for step in sorted(by, reverse=True):
        g = t_interval(list(by[step].values()))
        d = paired(by[step], by[1.0]) if step != 1.0 and 1.0 in by else None
        diff = "-" if d is None else d.difference.text()
        p = "-" if d is None else f"{d.p_value:.2g}"
        out.append(f"| {step:g} | {g.n} | {g.text()} | {diff} | {p} |")
    return out


def patch_tables(patch_root: Path, point_root: Path) -> list[str]:
    def gains(root: Path) -> dict[tuple[str, str], dict[tuple[str, str], float]]:
        out: dict[tuple[str, str], dict[tuple[str, str], float]] = defaultdict(dict)
        for r in finished(root):
            out[(r["strategy"], r["probe"])][(r["object"], r["seed"])] = gain(r)
        return out

    patch, point = gains(patch_root), gains(point_root)
    added: dict[str, list[int]] = defaultdict(list)
    for r in finished(patch_root):
        for t in read_csv(patch_root / r["folder"] / "touches.csv"):
            if t.get("patch_occupied"):
                added["occupied"].append(int(t["patch_occupied"]))
                added["free"].append(int(t["patch_free"]))
    out = ["### contact patches (patch - point gain, same scans, seeds, strategy, probe)", ""]
    out += [
        "| strategy | probe | pairs | point gain | patch gain | patch - point [95% CI] | p |",
        "|---|---|---|---|---|---|---|",
    ]
    for key in sorted(patch):
        if key not in point:
            continue
        d = paired(patch[key], point[key])
        if d is None:
            continue
        common = [k for k in patch[key] if k in point[key]]
        gp = t_interval([point[key][k] for k in common]).text()
        gq = t_interval([patch[key][k] for k in common]).text()
        out.append(
            f"| {key[0]} | {key[1]} | {d.difference.n} | {gp} | {gq} "
            f"| {d.difference.text()} | {d.p_value:.2g} |"
        )
    if added["occupied"]:
        out += [
            "",
            f"A patch added {np.mean(added['occupied']):.1f} occupied and "
            f"{np.mean(added['free']):.1f} empty voxels per contact on average "
            f"({len(added['occupied'])} contacts).",
        ]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("study", type=Path)
    ap.add_argument("--steps", type=Path, default=None)
    ap.add_argument("--patch", type=Path, default=None)
    ap.add_argument("--point", type=Path, default=None)
    args = ap.parse_args()
    lines = main_tables(args.study)
    if args.steps is not None:
        lines += [""] + step_tables(args.steps)
    if args.patch is not None and args.point is not None:
        lines += [""] + patch_tables(args.patch, args.point)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
