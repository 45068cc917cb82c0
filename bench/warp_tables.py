"""Tables of docs/study.md's "Hypotheses that follow the contacts": warped runs against the same
runs without the warp, paired on (scan, seed).

    python bench/warp_tables.py results/study_warp \
        --baseline docs/results/study_evidence_runs.csv --csv docs/results/study_warp_runs.csv
    python bench/warp_tables.py results/study_warp_physical \
        --baseline docs/results/study_evidence_physical_runs.csv --probe physical \
        --update tempered --csv docs/results/study_warp_physical_runs.csv

Reads every run folder's summary.json under the sweep folder; the baseline is a per-run CSV
(``weights``, ``object``, ``seed``, ``jaccard`` as space-separated values, ``repeats``) such as
the evidence-step study's, or another sweep folder (``--baseline results/study_warp_prior_fixed``). Prints, per weight mode, the mean J_0, J_1, J_10, the gains at touch
1, over touches 2-10 and in all, the share of repeats and the median number of touches on
which the Jaccard rose, then the paired differences with 95% t intervals and two-sided
Wilcoxon signed-rank p-values.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np
from scipy.stats import wilcoxon

from core.experiments.stats import t_interval


def interval(x: np.ndarray) -> str:
    """Mean with its 95% Student-t interval (``core.experiments.stats``)."""
    return t_interval(x).text()


def p_value(x: np.ndarray) -> str:
    return f"{wilcoxon(x).pvalue:.2g}" if np.any(x != 0) else "1"


def sweep_runs(folder: Path) -> dict[tuple[str, str, int], dict[str, object]]:
    out: dict[tuple[str, str, int], dict[str, object]] = {}
    for f in sorted(folder.glob("runs/*/summary.json")):
        s = json.loads(f.read_text())
        c = s["config"]
        key = (str(c["weights"]), str(c["object"]), int(c["seed"]))
        out[key] = {
            "jaccard": np.asarray(s["jaccard"], dtype=float),
            "repeats": [int(bool(x)) for x in s.get("repeats", [])],
            "commit": s["versions"].get("git_commit", ""),
        }
    return out


def csv_runs(
    path: Path, probe: str | None = None, update: str | None = None
) -> dict[tuple[str, str, int], dict[str, object]]:
    out: dict[tuple[str, str, int], dict[str, object]] = {}
    with path.open() as fh:
        for row in csv.DictReader(fh):
            if probe is not None and row.get("probe", probe) != probe:
                continue
            if update is not None and row.get("update", update) != update:
                continue
            key = (row.get("weights", "normalized"), row["object"], int(row["seed"]))
            out[key] = {
                "jaccard": np.array([float(x) for x in row["jaccard"].split()]),
                "repeats": [int(x) for x in row.get("repeats", "").split()],
            }
    return out


def summary_row(name: str, curves: np.ndarray, repeats: list[list[int]]) -> str:
    rises = np.median((np.diff(curves, axis=1) > 0).sum(axis=1))
    rep = 100.0 * np.mean([x for r in repeats for x in r]) if repeats else float("nan")
    return (
        f"| {name} | {len(curves)} | {curves[:, 0].mean():.3f} | {curves[:, 1].mean():.3f} | "
        f"{curves[:, -1].mean():.3f} | {interval(curves[:, 1] - curves[:, 0])} | "
        f"{interval(curves[:, -1] - curves[:, 1])} | {interval(curves[:, -1] - curves[:, 0])} | "
        f"{rep:.1f}% | {rises:g} |"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("sweep", type=Path, help="the warped sweep's folder")
    ap.add_argument(
        "--baseline", type=Path, required=True,
        help="the runs without the warp: a per-run CSV, or a sweep folder",
    )  # fmt: skip
    ap.add_argument("--csv", type=Path, help="write the warped runs' rows here")
    ap.add_argument("--probe", help="baseline rows of this probe only (a CSV with a probe column)")
    ap.add_argument(
        "--update", help="baseline rows of this update only (a CSV with an update column)"
    )
    args = ap.parse_args(argv)
    warped = sweep_runs(args.sweep)
    if not warped:
        print(f"warp_tables: no run folders under {args.sweep}/runs", file=sys.stderr)
        return 2
    base = (
        sweep_runs(args.baseline)
        if args.baseline.is_dir()
        else csv_runs(args.baseline, args.probe, args.update)
    )
    head = (
        "| weights | hypotheses | runs | J_0 | J_1 | J_10 | gain J_1 - J_0 | gain J_10 - J_1 | "
        "gain J_10 - J_0 | repeats | rises |\n|---|---|---|---|---|---|---|---|---|---|---|"
    )
    pairs = []
    print(head)
    for mode in sorted({k[0] for k in warped}):
        keys = sorted(k for k in warped if k[0] == mode and k in base)
        a = np.array([base[k]["jaccard"] for k in keys])
        b = np.array([warped[k]["jaccard"] for k in keys])
        print(summary_row(f"{mode} | fixed", a, [base[k]["repeats"] for k in keys]))  # type: ignore[misc]
        print(summary_row(f"{mode} | warped", b, [warped[k]["repeats"] for k in keys]))  # type: ignore[misc]
        d10 = b[:, -1] - a[:, -1]
        d1 = (b[:, 1] - b[:, 0]) - (a[:, 1] - a[:, 0])
        d2 = (b[:, -1] - b[:, 1]) - (a[:, -1] - a[:, 1])
        better = 100.0 * float(np.mean(d10 > 0))
        worse = 100.0 * float(np.mean(d10 < 0))
        pairs.append(
            f"| {mode} | {len(keys)} | {interval(d10)} | {p_value(d10)} | {interval(d1)} | "
            f"{interval(d2)} | {p_value(d2)} | {better:.0f}% / {worse:.0f}% |"
        )
    print()
    print(
        "| weights | pairs | J_10 warped - fixed | Wilcoxon p | touch 1 | touches 2-10 | p | "
        "better / worse |\n|---|---|---|---|---|---|---|---|"
    )
    print("\n".join(pairs))
    commits = sorted({str(v["commit"]) for v in warped.values()})
    print(f"\nwarped runs: {len(warped)}; source commits {', '.join(commits)}")
    if args.csv is not None:
        with args.csv.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["weights", "object", "seed", "jaccard", "repeats", "commit"])
            for (mode, obj, seed), v in sorted(warped.items()):
                w.writerow([
                    mode, obj, seed, " ".join(repr(float(x)) for x in v["jaccard"]),  # type: ignore[attr-defined]
                    " ".join(str(x) for x in v["repeats"]), v["commit"],  # type: ignore[attr-defined]
                ])  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
