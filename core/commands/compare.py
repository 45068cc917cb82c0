"""``tactile-glances compare``: ideal and physical probe side by side on the same object."""

from __future__ import annotations

import argparse

from core.commands.common import add_object_options, add_output_options, report_done
from core.errors import ConfigError
from core.experiments.config import add_run_options, config_from_args, not_applicable

HELP = (
    "run the ideal and the physical probe on the same object, hypotheses and seed; "
    "measure contact discrepancies on the same lines"
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_object_options(p)
    add_run_options(p, exclude=("probe",))
    add_output_options(
        p,
        out_help="results folder (DIR/ideal, DIR/physical, DIR/comparison.csv, DIR/summary.json)",
        snapshots_help="save an offscreen picture at each physical contact "
        "(DIR/physical/snapshots/)",
    )


def main(args: argparse.Namespace) -> int:
    from core.experiments.compare import compare_experiment  # heavy (sim): loaded when run

    config = config_from_args(args)
    ignored = not_applicable(config.to_dict(), probes=["ideal", "physical"])
    if ignored:
        raise ConfigError(f"options this comparison would ignore: {', '.join(ignored)}")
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
