"""``tactile-glances sweep``: objects x strategies x step sizes x weight modes x probes x seeds."""

from __future__ import annotations

import argparse

from core.commands.run import STRATEGY_CHOICES, add_shared_options

HELP = "run a resumable grid of experiments (local process pool, or Ray with --ray)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--objects",
        nargs="+",
        default=[],
        metavar="NAME",
        help="bundled objects (space or comma separated; 'all' = every bundled object)",
    )
    p.add_argument(
        "--meshes", nargs="+", default=[], metavar="PATH", help="mesh files or folders of meshes"
    )
    p.add_argument(
        "--strategies",
        nargs="+",
        default=["variance"],
        metavar="NAME",
        help=f"strategies, from {', '.join(STRATEGY_CHOICES)} (default: variance)",
    )
    p.add_argument(
        "--step-sizes", nargs="+", default=["1"], metavar="D", help="step sizes (default: 1)"
    )
    p.add_argument(
        "--weights",
        nargs="+",
        default=["normalized"],
        metavar="MODE",
        help="weight modes: normalized, unnormalized (default: normalized)",
    )
    p.add_argument(
        "--probes",
        nargs="+",
        default=["ideal"],
        metavar="PROBE",
        help="probes: ideal, physical (default: ideal)",
    )
    p.add_argument("--seeds", nargs="+", default=["0"], metavar="S", help="seeds (default: 0)")
    add_shared_options(p, lists=True)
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
    import sys
    from pathlib import Path

    from core.errors import ConfigError
    from core.sweep import SweepSpec, parse_list, run_sweep

    objects = parse_list(args.objects)
    if objects == ["all"]:
        from core.objects import list_objects

        objects = [o if isinstance(o, str) else o.name for o in list_objects()]
    meshes: list[str] = []
    for m in parse_list(args.meshes):
        path = Path(m)
        if path.is_dir():
            from core.objects import MESH_SUFFIXES

            found = sorted(str(f) for f in path.iterdir() if f.suffix.lower() in MESH_SUFFIXES)
            if not found:
                raise ConfigError(f"--meshes {path}: folder holds no mesh files")
            meshes += found
        else:
            meshes.append(m)
    base = {
        k: getattr(args, k)
        for k in (
            "touches",
            "object_mode",
            "fingertip",
            "tip_radius",
            "track_object",
            "n",
            "resolution",
            "hypotheses_seed",
            "max_retries",
            "plots",
            "force_threshold",
            "coacd_threshold",
            "coacd_max_hulls",
            "coacd_timeout",
            "base_distance",
            "base_yaw",
        )
    }
    spec = SweepSpec(
        objects=objects,
        meshes=meshes,
        strategies=parse_list(args.strategies),
        step_sizes=parse_list(args.step_sizes, float),
        weights=parse_list(args.weights),
        probes=parse_list(args.probes),
        seeds=parse_list(args.seeds, int),
        base=base,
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
