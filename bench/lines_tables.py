"""Tables of the "touches that teach" study from sweep folders (docs/study.md, "Lines, not targets").

    python bench/lines_tables.py results/study_lines results/study_lines_unnormalized \
        [--baseline "variance [target]"] [--default "variance [line]"]

Per (weights, strategy [score], and the update where it is not least-change) over runs
(scan x seed): repeats (share of touches whose
contact lay within 2 voxels of an earlier one with approaches < 25 deg apart), the share of
touches that moved the weights, the mean gain at touch 1 (J_1 - J_0), over touches 2..K
(J_K - J_1) and in all (J_K - J_0), each with a 95% Student-t interval. Then, paired on
(scan, seed) with the two-sided Wilcoxon signed-rank p-value: every group minus the baseline,
and each line-scored strategy minus its target-scored self.
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from core.experiments.labels import strategy_label
from core.experiments.results import write_csv
from core.experiments.stats import holm, t_interval


def interval(x: np.ndarray) -> str:
    """Mean with its 95% Student-t interval (``core.experiments.stats``)."""
    return t_interval(x).text()


def load(folders: list[Path]) -> dict[tuple[str, str], dict[tuple[str, int], dict[str, Any]]]:
    groups: dict[tuple[str, str], dict[tuple[str, int], dict[str, Any]]] = defaultdict(dict)
    for folder in folders:
        for path in sorted(folder.rglob("summary.json")):
            data = json.loads(path.read_text())
            cfg = data.get("config", {})
            if cfg.get("command", "run") != "run":
                continue
            update = str(cfg.get("update", "least-change"))
            label = strategy_label(cfg) + ("" if update == "least-change" else f" ({update})")
            key = (str(cfg["weights"]), label)
            groups[key][(str(cfg["object"]), int(cfg["seed"]))] = data
    return groups


def write_runs(
    path: Path, groups: dict[tuple[str, str], dict[tuple[str, int], dict[str, Any]]]
) -> None:
    """One row per run: weights, strategy label, object, seed, the Jaccard curve, and the
    per-touch repeats and weight moves (space-separated), for paired re-analysis."""
    rows = []
    for (weights, strategy), runs in sorted(groups.items()):
        for (obj, seed), r in sorted(runs.items()):
            rows.append({
                "weights": weights,
                "strategy": strategy,
                "object": obj,
                "seed": seed,
                "jaccard": r["jaccard"],
                "repeats": r.get("repeats", []),
                "weights_moved": r.get("weights_moved", []),
                "nothing_to_learn": r.get("nothing_to_learn", 0),
                "select_s": r.get("timings", {}).get("select_s"),
                "commit": r.get("versions", {}).get("git_commit"),
            })  # fmt: skip
    write_csv(path, rows, list(rows[0]) if rows else [])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="+", type=Path)
    ap.add_argument("--baseline", default="variance [target]")
    ap.add_argument(
        "--csv", type=Path, default=None, help="also write one row per run (curves, audit) here"
    )
    args = ap.parse_args()
    groups = load(args.folders)
    if args.csv is not None:
        write_runs(args.csv, groups)
    print("| weights | strategy | runs | repeats | weights moved | gain J_1 - J_0 "
          "| gain J_K - J_1 | gain J_K - J_0 | nothing to learn | effective hypotheses J_K |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|---|")
    for (weights, strategy), runs in sorted(groups.items()):
        rs = list(runs.values())
        j = np.array([r["jaccard"] for r in rs])
        touches = sum(len(r["jaccard"]) - 1 for r in rs)
        reps = sum(sum(r.get("repeats", [])) for r in rs)
        moved = sum(sum(r.get("weights_moved", [])) for r in rs)
        nothing = sum(int(r.get("nothing_to_learn", 0)) for r in rs)
        eff = [r["effective_hypotheses"][-1] for r in rs if r.get("effective_hypotheses")]
        print(
            f"| {weights} | {strategy} | {len(rs)} | {reps / touches:.1%} | {moved / touches:.0%} "
            f"| {interval(j[:, 1] - j[:, 0])} | {interval(j[:, -1] - j[:, 1])} "
            f"| {interval(j[:, -1] - j[:, 0])} | {nothing / touches:.1%} "
            f"| {np.median(eff) if eff else float('nan'):.0f} |"
        )
    print()
    print("| weights | comparison | pairs | gain difference [95% CI] | Wilcoxon p | Holm p "
          "| J_K - J_1 difference | p |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|")
    made: list[tuple[list[str], float]] = []
    for (weights, strategy), runs in sorted(groups.items()):
        others = []
        if strategy != args.baseline and (weights, args.baseline) in groups:
            others.append(args.baseline)
        if strategy.endswith("[line]"):
            target = strategy.replace("[line]", "[target]")
            if target != args.baseline and (weights, target) in groups:
                others.append(target)
        for other in others:
            base = groups[(weights, other)]
            common = sorted(set(runs) & set(base))
            d_all = np.array([
                (runs[k]["jaccard"][-1] - runs[k]["jaccard"][0])
                - (base[k]["jaccard"][-1] - base[k]["jaccard"][0])
                for k in common
            ])  # fmt: skip
            d_late = np.array([
                (runs[k]["jaccard"][-1] - runs[k]["jaccard"][1])
                - (base[k]["jaccard"][-1] - base[k]["jaccard"][1])
                for k in common
            ])  # fmt: skip
            p_all = stats.wilcoxon(d_all).pvalue if np.any(d_all != 0) else 1.0
            p_late = stats.wilcoxon(d_late).pvalue if np.any(d_late != 0) else 1.0
            cells = [weights, f"{strategy} - {other}", str(len(common)), interval(d_all),
                     f"{p_all:.2g}", interval(d_late), f"{p_late:.2g}"]  # fmt: skip
            made.append((cells, float(p_all)))
    # the gain's p Holm-adjusted over this table's comparisons (a family-wise 5%)
    for (cells, _), adjusted in zip(made, holm([p for _, p in made]), strict=True):
        print("| " + " | ".join([*cells[:5], f"{adjusted:.2g}", *cells[5:]]) + " |")


if __name__ == "__main__":
    main()
