"""Wasted probe calls of the arm: how many calls end unreachable or obstructed, or are retries.

    python bench/bench_reach.py [--touches 10] [--objects mug can ...] [--scans] [--arm panda]
    python bench/bench_reach.py --sweeps results/study_arm_builtin results/study_arm_panda ...

Runs the physical probe with the arm (fixed object, variance strategy, default options) on
bundled objects and, with ``--scans``, on the YCB scans in ../shared/objects, and prints per
object the probe calls, the wasted ones (retries after unreachable lines + touches that ended
unreachable or obstructed) and the overall fraction (target: at most 20%).

``--sweeps``: per sweep folder of ``docs/study_arms.toml`` (one per arm), from its run
folders: wasted calls, contact voxels within the 26-neighbourhood of the ideal probe's on
the same line (target: at least 95%), the ideal - physical gap in J_10 paired on
(scan, seed) with its 95% interval, and the median probe time per touch (target 0.1 s).
"""

from __future__ import annotations

import argparse
import csv
import json
import tempfile
from collections import Counter
from pathlib import Path

import numpy as np

from core.experiments.config import RunConfig
from core.experiments.run import run_experiment
from core.experiments.stats import paired

ROOT = Path(__file__).resolve().parents[1]
SCANS = ("025_mug", "011_banana", "003_cracker_box", "006_mustard_bottle", "024_bowl",
         "035_power_drill")  # fmt: skip


def wasted(config: RunConfig, out: Path) -> tuple[int, int]:
    res = run_experiment(config, out, quiet=True)
    assert res.loop is not None
    records = res.loop.exploration.records
    calls = sum(r.retries + 1 for r in records)
    bad = sum(r.retries for r in records) + sum(
        r.outcome in ("unreachable", "obstructed") for r in records
    )
    return calls, bad


def wasted_reasons(root: Path) -> Counter[str]:
    """Why the physical runs' calls were wasted: every retried attempt's reason
    (``retry_reasons``) and the last attempt's of unreachable / obstructed touches, with the
    part after the first ':' (which link, how far) dropped."""
    out: Counter[str] = Counter()
    for path in sorted(root.glob("runs/*/touches.csv")):
        with path.open() as fh:
            for r in csv.DictReader(fh):
                if r.get("probe") != "physical":
                    continue
                for reason in filter(None, (r.get("retry_reasons") or "").split(" | ")):
                    out[reason.split(":")[0].strip()] += 1
                if r["outcome"] in ("unreachable", "obstructed"):
                    out[f"{r['outcome']}: " + (r.get("failure_reason") or "?").split(":")[0]] += 1
    return out


def sweep_figures(root: Path) -> dict[str, object]:
    """The ``--sweeps`` figures of one sweep folder."""
    calls = bad = both = within = 0
    probe_s: list[float] = []
    final: dict[str, dict[tuple[str, int], float]] = {"ideal": {}, "physical": {}}
    arm = "?"
    for summary in sorted(root.glob("runs/*/summary.json")):
        d = json.loads(summary.read_text())
        cfg = d["config"]
        probe = str(cfg["probe"])
        final[probe][(str(cfg["object"]), int(cfg["seed"]))] = float(d["jaccard"][-1])
        if probe != "physical":
            continue
        arm = str((d.get("physical") or {}).get("arm", {}).get("name", cfg.get("arm", "builtin")))
        with (summary.parent / "touches.csv").open() as f:
            rows = list(csv.DictReader(f))
        calls += sum(int(r.get("attempts") or 1) for r in rows)
        bad += sum(int(r.get("attempts") or 1) - 1 for r in rows)
        bad += sum(r["outcome"] in ("unreachable", "obstructed") for r in rows)
        probe_s += [float(r["probe_s"]) for r in rows if r.get("probe_s")]
        disc = d.get("discrepancy") or {}
        both += int(disc.get("both_contact", 0))
        within += int(disc.get("within_26_neighbourhood", 0))
    gap = paired(final["ideal"], final["physical"])
    return {
        "arm": arm,
        "runs": len(final["physical"]),
        "wasted": bad / max(calls, 1),
        "calls": calls,
        "within_26": within / max(both, 1),
        "both_contact": both,
        "gap": None if gap is None else gap.difference.text(),
        "median_touch_s": float(np.median(probe_s)) if probe_s else float("nan"),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sweeps", nargs="*", default=None, help="sweep folders (one per arm)")
    ap.add_argument("--arm", default="builtin", help="the arm of the runs made here")
    ap.add_argument("--touches", type=int, default=10)
    ap.add_argument("--objects", nargs="*", default=["mug", "can", "bottle", "drill", "pitcher",
                                                     "banana"])  # fmt: skip
    ap.add_argument("--scans", action="store_true", help="also the YCB scans in ../shared/objects")
    args = ap.parse_args()
    if args.sweeps:
        print(
            "| arm | runs | probe calls | wasted | within 26-nbhd | ideal - physical J_10 [95% CI] | median s / touch |"
        )
        print("|---|---|---|---|---|---|---|")
        for folder in args.sweeps:
            f = sweep_figures(Path(folder))
            print(f"| {f['arm']} | {f['runs']} | {f['calls']} | {f['wasted']:.1%} | "
                  f"{f['within_26']:.1%} of {f['both_contact']} | {f['gap']} | {f['median_touch_s']:.3f} |")  # fmt: skip
        for folder in args.sweeps:
            print(f"\nwasted calls of {folder} by reason:")
            for reason, count in wasted_reasons(Path(folder)).most_common(8):
                print(f"  {count:4d}  {reason}")
        return
    tmp = Path(tempfile.mkdtemp(prefix="bench-reach-"))
    cases = [RunConfig(object=o) for o in args.objects]
    if args.scans:
        folder = ROOT.parent / "shared" / "objects"
        cases += [RunConfig(mesh=str(folder / f"{s}.obj")) for s in SCANS]
    total = bad_total = 0
    for c in cases:
        c = c.replace(probe="physical", touches=args.touches, plots=False, arm=args.arm)
        calls, bad = wasted(c, tmp / c.object_name)
        total += calls
        bad_total += bad
        print(f"{c.object_name:22s} probe calls {calls:3d}  wasted {bad:3d}")
    print(f"wasted fraction {bad_total / max(total, 1):.1%} of {total} calls (target <= 20%)")


if __name__ == "__main__":
    main()
