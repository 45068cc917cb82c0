"""``tactile-glances compare``: ideal and physical probe side by side on the same object."""

from __future__ import annotations

import argparse

from core.commands.run import add_object_options, add_shared_options, report_done

HELP = (
    "run the ideal and the physical probe on the same object, hypotheses and seed; "
    "measure contact discrepancies on the same lines"
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_object_options(p)
    add_shared_options(p)
    p.add_argument(
        "--snapshots",
        action="store_true",
        help="save an offscreen picture at each physical contact (DIR/physical/snapshots/)",
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        required=True,
        help="results folder (DIR/ideal, DIR/physical, DIR/comparison.csv, DIR/summary.json)",
    )
    p.add_argument("--force", action="store_true", help="recompute a finished comparison")
    p.add_argument("--quiet", action="store_true", help="no per-touch progress lines")


def main(args: argparse.Namespace) -> int:
    from core.experiment import compare_experiment, config_from_args

    config = config_from_args(args)
    res = compare_experiment(config, args.out, force=args.force, quiet=args.quiet)
    report_done("compare", res)
    d = res.summary.get("discrepancy", {})
    if d.get("both_contact"):
        print(
            f"contact voxels on the same line: {d['equal_voxel']}/{d['both_contact']} equal, "
            f"{d['within_26_neighbourhood']}/{d['both_contact']} within the 26-neighbourhood, "
            f"mean distance {d['mean_voxels']:.2f} voxels"
        )
    return 0
