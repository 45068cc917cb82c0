"""``tactile-glances sweep``: objects x strategies x step sizes x weight modes x probes x seeds."""

from __future__ import annotations

import argparse
import sys

from core.choices import ProbeKind, UpdateMethod, WeightMode, values
from core.experiments.config import DEFAULTS, add_run_options, shared_options
from core.strategies import STRATEGIES

HELP = "run a resumable grid of experiments (local process pool, or Ray with --ray)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--objects",
        nargs="+",
        default=[],
        metavar="NAME",
        help="objects (space or comma separated): bundled names, 'all' (every bundled object), "
        "ycb:NAME or 'ycb:all' (the 78 YCB scans, ycb extra)",
    )
    p.add_argument(
        "--meshes", nargs="+", default=[], metavar="PATH", help="mesh files or folders of meshes"
    )
    lists = (
        ("--strategies", "NAME", f"strategies, from {', '.join(STRATEGIES)}", "strategy"),
        ("--step-sizes", "D", "step sizes", "step_size"),
        ("--weights", "MODE", f"weight modes: {', '.join(values(WeightMode))}", "weights"),
        ("--update", "METHOD", f"weight updates: {', '.join(values(UpdateMethod))}", "update"),
        ("--probes", "PROBE", f"probes: {', '.join(values(ProbeKind))}", "probe"),
        ("--seeds", "S", "seeds", "seed"),
    )
    for flag, metavar, text, key in lists:
        default = f"{DEFAULTS[key]:g}" if key == "step_size" else str(DEFAULTS[key])
        p.add_argument(
            flag,
            nargs="+",
            default=[default],
            metavar=metavar,
            help=f"{text} (default: {default})",
        )
    add_run_options(p, lists=True)
    p.add_argument(
        "--workers", type=int, default=None, help="local worker processes (default: min(2, CPUs))"
    )
    p.add_argument(
        "--ray",
        metavar="auto|local|ADDRESS",
        default=None,
        help="run on Ray: 'auto' joins a running cluster, 'local' starts one, "
        "or a cluster address (needs the ray extra)",
    )
    p.add_argument("--out", metavar="DIR", required=True, help="sweep folder")
    p.add_argument("--no-progress", dest="progress", action="store_false", help="no progress bar")


def main(args: argparse.Namespace) -> int:
    from core.experiments.sweep import (  # heavy (sim): loaded when the command runs
        SweepSpec,
        expand_meshes,
        expand_objects,
        parse_list,
        run_sweep,
    )

    spec = SweepSpec(
        objects=expand_objects(parse_list(args.objects)),
        meshes=expand_meshes(parse_list(args.meshes)),
        strategies=parse_list(args.strategies),
        step_sizes=parse_list(args.step_sizes, float),
        weights=parse_list(args.weights),
        updates=parse_list(args.update),
        probes=parse_list(args.probes),
        seeds=parse_list(args.seeds, int),
        base=shared_options(args),
    )
    res = run_sweep(spec, args.out, workers=args.workers, ray=args.ray, progress=args.progress)
    print(
        f"sweep done: {res.root} ({res.computed} computed, {res.skipped} already finished, "
        f"{res.failed} failed, {len(res.rows)} runs; index in {res.root / 'runs.csv'})"
    )
    if res.failed:
        print(
            f"tactile-glances sweep: {res.failed} run(s) failed (see the error column of "
            f"{res.root / 'runs.csv'}); start the sweep again to retry them",
            file=sys.stderr,
        )
        return 1
    return 0
