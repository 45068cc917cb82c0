"""Wasted probe calls of the arm: how many calls end unreachable or obstructed, or are retries.

    python bench/bench_reach.py [--touches 10] [--objects mug can ...] [--scans]

Runs the physical probe with the arm (fixed object, variance strategy, default options) on
bundled objects and, with ``--scans``, on the YCB scans in ../shared/objects, and prints per
object the probe calls, the wasted ones (retries after unreachable lines + touches that ended
unreachable or obstructed) and the overall fraction (target: at most 20%).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from core.experiments.config import RunConfig
from core.experiments.run import run_experiment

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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--touches", type=int, default=10)
    ap.add_argument("--objects", nargs="*", default=["mug", "can", "bottle", "drill", "pitcher",
                                                     "banana"])  # fmt: skip
    ap.add_argument("--scans", action="store_true", help="also the YCB scans in ../shared/objects")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench-reach-"))
    cases = [RunConfig(object=o) for o in args.objects]
    if args.scans:
        folder = ROOT.parent / "shared" / "objects"
        cases += [RunConfig(mesh=str(folder / f"{s}.obj")) for s in SCANS]
    total = bad_total = 0
    for c in cases:
        c = c.replace(probe="physical", touches=args.touches, plots=False)
        calls, bad = wasted(c, tmp / c.object_name)
        total += calls
        bad_total += bad
        print(f"{c.object_name:22s} probe calls {calls:3d}  wasted {bad:3d}")
    print(f"wasted fraction {bad_total / max(total, 1):.1%} of {total} calls (target <= 20%)")


if __name__ == "__main__":
    main()
