"""``tactile-glances run``: one experiment on one object with one probe and strategy."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from core.commands.common import (
    add_object_options,
    add_output_options,
    options_named,
    report_done,
)
from core.errors import ConfigError
from core.experiments.config import FLAT_KEYS, add_run_options, config_from_args, not_applicable
from core.experiments.like import (
    SAME_TOUCHES,
    check_same_inputs,
    config_like,
    curve_differs,
    recorded_config,
)

HELP = "run one exploration (one object, probe and strategy) and write its results folder"


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_object_options(p, like=True)
    add_run_options(p)
    add_output_options(
        p,
        out_help="results folder",
        snapshots_help="physical probe: save an offscreen picture at each contact (DIR/snapshots/)",
    )


def main(args: argparse.Namespace) -> int:
    from core.experiments.inputs import Resolver  # heavy (sim): loaded when the command runs
    from core.experiments.run import run_experiment

    like = Path(args.like) if getattr(args, "like", None) is not None else None
    recorded = None if like is None else recorded_config(like)
    changes: dict[str, object] = {}
    if like is not None and recorded is not None:
        # the options named on the command line win over the recorded ones, at any value
        given = options_named(add_arguments, getattr(args, "_argv", None) or [])
        changes = {k: getattr(args, k) for k in given if k in FLAT_KEYS}
        config = config_like(like, changes, recorded=recorded)
    else:
        config = config_from_args(args)
    ignored = not_applicable(config.to_dict())
    if ignored:
        raise ConfigError(f"options this run would ignore: {', '.join(ignored)}")
    resolver = None
    if like is not None and recorded is not None:
        resolver = Resolver(config)
        check_same_inputs(like, recorded, resolver.resolved())
    res = run_experiment(config, args.out, force=args.force, quiet=args.quiet, resolver=resolver)
    report_done("run", res)
    if like is not None and not set(changes) - SAME_TOUCHES:
        # nothing that changes the touches was changed: the curve must be the recorded one
        differs = curve_differs(like, res.summary)
        if differs is not None:
            print(f"tactile-glances run: warning: {differs}", file=sys.stderr)
    return 0
