"""``tactile-glances hypotheses``: sample N hypotheses from one depth view and save them."""

from __future__ import annotations

import argparse

from core.choices import PriorKind, values
from core.commands.common import add_object_options
from core.experiments.config import DEFAULTS, RunConfig

HELP = "render one depth view of an object, sample N shape hypotheses from it, save them (.npz)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_object_options(parser)
    n, r, seed = DEFAULTS["n"], DEFAULTS["resolution"], DEFAULTS["seed"]
    parser.add_argument("--n", type=int, default=n, help=f"number of hypotheses (default: {n})")
    parser.add_argument(
        "--resolution", type=int, default=r, help=f"voxels per grid side (default: {r})"
    )
    parser.add_argument("--seed", type=int, default=seed, help=f"generator seed (default: {seed})")
    parser.add_argument(
        "--prior",
        choices=values(PriorKind),
        default=DEFAULTS["prior"],
        help="the hand-made generator, or the learned MC-dropout network (learned extra; "
        f"default: {DEFAULTS['prior']})",
    )
    parser.add_argument(
        "--out",
        required=True,
        metavar="FILE.npz",
        help="output file (a hypothesis file there is replaced atomically; any other file is kept)",
    )
    parser.add_argument(
        "--no-cache", action="store_true", help="do not read or write the on-disk cache"
    )


def main(args: argparse.Namespace) -> int:
    from core.hypotheses import prepare, save_hypotheses
    from core.hypotheses.files import writable_hypothesis_file
    from core.metrics import jaccard
    from core.objects import resolve_object
    from core.prior.learned import load_learned

    # the same ranges and memory check as a run's options
    RunConfig(object="x", n=args.n, resolution=args.resolution, seed=args.seed).validate()
    obj = resolve_object(object=args.object, mesh=args.mesh)
    writable_hypothesis_file(args.out)  # before the sampling: a bad --out fails at once
    model = load_learned() if args.prior == PriorKind.LEARNED else None
    prep = prepare(
        obj,
        resolution=args.resolution,
        n=args.n,
        seed=args.seed,
        use_cache=not args.no_cache,
        model=model,
    )
    path = save_hypotheses(args.out, prep.hypotheses, prep.grid, prep.view)
    mean_j = jaccard(prep.hypotheses.mean(axis=0) >= 0.5, prep.ground_truth)
    g = prep.grid
    print(
        f"{obj.name}: {args.n} hypotheses ({args.prior} prior) on a {g.resolution}^3 grid (pitch {g.pitch * 1000:.2f} mm) "
        f"-> {path}; mean shape Jaccard {mean_j:.3f}; "
        f"{'cached' if prep.cache_hit else 'computed'} in {prep.seconds:.1f} s"
    )
    return 0
