"""``tactile-glances sweep``: objects x strategies x step sizes x weight modes x probes x seeds."""

from __future__ import annotations

import argparse
import os
import sys
import tomllib
from pathlib import Path

from core.choices import PriorKind, ProbeKind, UpdateMethod, WeightMode, values
from core.commands.common import options_named, out_folder
from core.errors import ConfigError
from core.experiments.config import DEFAULTS, add_run_options, shared_options
from core.experiments.sweep_spec import SweepSpec, expand_meshes, expand_objects, parse_list
from core.io import atomic_write_bytes
from core.strategies import SCORES, STRATEGIES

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
        (
            "--scores",
            "SCORE",
            f"candidate scoring rules: {', '.join(SCORES)} (strategies without one run once)",
            "score",
        ),
        ("--step-sizes", "D", "step sizes", "step_size"),
        ("--weights", "MODE", f"weight modes: {', '.join(values(WeightMode))}", "weights"),
        ("--update", "METHOD", f"weight updates: {', '.join(values(UpdateMethod))}", "update"),
        ("--probes", "PROBE", f"probes: {', '.join(values(ProbeKind))}", "probe"),
        ("--seeds", "S", "seeds", "seed"),
        ("--priors", "PRIOR", f"hypothesis priors: {', '.join(values(PriorKind))}", "prior"),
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
    p.add_argument(
        "--out",
        metavar="DIR",
        default=None,
        type=out_folder,
        help="sweep folder (required, here or in --config)",
    )
    p.add_argument(
        "--config",
        metavar="FILE.toml",
        default=None,
        help="a TOML file of sweep options (the long option names, - or _ alike; lists as "
        "arrays); options given on the command line win; copied into the sweep folder",
    )
    p.add_argument("--no-progress", dest="progress", action="store_false", help="no progress bar")


def given_options(argv: list[str]) -> set[str]:
    """The destinations of the sweep options ``argv`` gives (at any value, the default's too)."""
    return options_named(add_arguments, argv)


#: the options whose values are paths (a leading ``~`` in a TOML is the home folder)
PATH_OPTIONS = ("meshes", "arm_mjcf", "out")


def apply_config(args: argparse.Namespace) -> bytes | None:
    """Fill the options not given on the command line from ``--config`` (returns its bytes).

    An option counts as given when the command line names it (``args._argv``, set by
    :func:`core.cli.main`), even at its default value (``--warp 2`` over a TOML's
    ``warp = 0``); without ``_argv`` (a namespace built in Python), when it differs from
    the default."""
    if args.config is None:
        return None
    path = Path(args.config)
    try:
        data = path.read_bytes()
        table = tomllib.loads(data.decode("utf-8"))
    except OSError as exc:
        raise ConfigError(f"--config {path}: unreadable ({exc.strerror or exc})") from None
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"--config {path}: not valid TOML ({exc})") from None
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    defaults = vars(parser.parse_args([]))
    negated = {
        a.option_strings[0][2:].replace("-", "_"): a.dest
        for a in parser._actions
        if isinstance(a, argparse._StoreFalseAction) and a.option_strings
    }  # "no_plots" -> "plots": a switch spelled as its flag
    argv = getattr(args, "_argv", None)
    given = given_options(argv) if argv is not None else None
    for key, value in table.items():
        dest = key.replace("-", "_")
        if dest in negated:
            if not isinstance(value, bool):
                raise ConfigError(f"--config {path}: {key} = {value!r}, expected true or false")
            dest, value = negated[dest], not value
        if dest not in defaults or dest == "config":
            raise ConfigError(f"--config {path}: unknown option {key!r}")
        if isinstance(defaults[dest], list) and not isinstance(value, list | str | int | float):
            raise ConfigError(f"--config {path}: {key} = {value!r}, expected a list of values")
        not_given = (
            dest not in given if given is not None else getattr(args, dest) == defaults[dest]
        )
        if dest in PATH_OPTIONS:  # no shell expands a TOML's "~/meshes"
            value = [os.path.expanduser(str(v)) for v in value] if isinstance(value, list) else (
                os.path.expanduser(str(value)))  # fmt: skip
        if not_given:
            lists = isinstance(defaults[dest], list)
            setattr(args, dest, [str(v) for v in value] if lists and isinstance(value, list)
                    else ([str(value)] if lists else value))  # fmt: skip
    return data


def sweep_spec(args: argparse.Namespace) -> SweepSpec:
    """The grid and shared options the sweep options in ``args`` name (after
    :func:`apply_config`)."""
    return SweepSpec(
        objects=expand_objects(parse_list(args.objects)),
        meshes=expand_meshes(parse_list(args.meshes)),
        strategies=parse_list(args.strategies),
        scores=parse_list(args.scores),
        step_sizes=parse_list(args.step_sizes, float),
        weights=parse_list(args.weights),
        updates=parse_list(args.update),
        probes=parse_list(args.probes),
        seeds=parse_list(args.seeds, int),
        priors=parse_list(args.priors),
        base=shared_options(args),
    )


def main(args: argparse.Namespace) -> int:
    from core.experiments.sweep import (  # heavy (sim): loaded when the command runs
        check_sweep_folder,
        run_sweep,
    )

    config_bytes = apply_config(args)
    if args.out is None:
        raise ConfigError("sweep needs an output folder: --out DIR (or out = ... in --config)")
    spec = sweep_spec(args)
    check_sweep_folder(args.out, spec)  # before anything is written into it
    copy, new_folder = None, False
    if config_bytes is not None:
        copy = Path(args.out) / Path(args.config).name
        if copy.is_file():  # an equivalent edit (same grid) keeps the copy it started with
            copy = None
        else:
            new_folder = not copy.parent.exists()
            atomic_write_bytes(copy, config_bytes)
    try:
        res = run_sweep(spec, args.out, workers=args.workers, ray=args.ray,
                        progress=args.progress)  # fmt: skip
    except BaseException:
        if copy is not None and [p.name for p in copy.parent.iterdir()] == [copy.name]:
            copy.unlink()  # refused before it began (a bad mesh): leave no folder behind
            if new_folder:
                copy.parent.rmdir()
        raise
    print(
        f"sweep done: {res.root} ({res.computed} computed, {res.skipped} already finished, "
        f"{res.failed} failed, {len(res.rows)} runs; index in {res.root / 'runs.csv'})"
    )
    if res.failed:
        print(
            f"tactile-glances sweep: {res.failed} run(s) failed (see the error column of "
            f"{res.root / 'runs.csv'}); start the sweep again to retry them (a folder it "
            "refused to overwrite must be moved away first)",
            file=sys.stderr,
        )
        return 1
    return 0
