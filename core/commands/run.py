"""``tactile-glances run``: one experiment on one object with one probe and strategy."""

from __future__ import annotations

import argparse

from core.commands.common import add_object_options, add_output_options, report_done
from core.errors import ConfigError
from core.experiments.config import add_run_options, config_from_args, not_applicable

HELP = "run one exploration (one object, probe and strategy) and write its results folder"


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_object_options(p)
    add_run_options(p)
    add_output_options(
        p,
        out_help="results folder",
        snapshots_help="physical probe: save an offscreen picture at each contact (DIR/snapshots/)",
    )


def main(args: argparse.Namespace) -> int:
    from core.experiments.run import run_experiment  # heavy (sim): loaded when the command runs

    config = config_from_args(args)
    ignored = not_applicable(config.to_dict())
    if ignored:
        raise ConfigError(f"options this run would ignore: {', '.join(ignored)}")
    res = run_experiment(config, args.out, force=args.force, quiet=args.quiet)
    report_done("run", res)
    return 0
