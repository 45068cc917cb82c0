"""``tactile-glances run``: one experiment on one object with one probe and strategy."""

from __future__ import annotations

import argparse
from typing import Any

HELP = "run one exploration (one object, probe and strategy) and write its results folder"

# Kept here (not imported) so that --help never imports numpy; checked against
# core.strategies.STRATEGIES when the run starts.
STRATEGY_CHOICES = ("random", "variance", "entropy", "global-entropy", "expected-global-entropy")


def add_object_options(p: argparse.ArgumentParser) -> None:
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument(
        "--object", metavar="NAME", help="a bundled object (see `tactile-glances objects`)"
    )
    src.add_argument(
        "--mesh", metavar="PATH", help="any mesh file (obj, stl, ply, glb, off), metres"
    )


def add_shared_options(p: argparse.ArgumentParser, lists: bool = False) -> None:
    """Options every run has; ``lists`` leaves out those a sweep takes as lists."""
    if not lists:
        p.add_argument(
            "--hypotheses",
            metavar="FILE.npz",
            help="hypotheses file (default: generate N hypotheses from a depth view, cached)",
        )
        p.add_argument(
            "--strategy",
            choices=STRATEGY_CHOICES,
            default="variance",
            help="target strategy (default: variance, the strongest in our measurements; the thesis's example used entropy)",
        )
        p.add_argument(
            "--step-size",
            type=float,
            default=1.0,
            metavar="D",
            help="weight step size delta in (0, 1] (default: 1)",
        )
        p.add_argument(
            "--weights",
            choices=("normalized", "unnormalized"),
            default="normalized",
            help="weight mode (default: normalized)",
        )
        p.add_argument(
            "--seed", type=int, default=0, help="seed of hypotheses and exploration (default: 0)"
        )
    p.add_argument(
        "--touches", type=int, default=10, metavar="K", help="touches per run (default: 10)"
    )
    p.add_argument(
        "--object-mode",
        choices=("fixed", "free"),
        default="fixed",
        help="physical probe: object fixed, or free on the table (default: fixed)",
    )
    p.add_argument(
        "--fingertip",
        choices=("arm", "floating"),
        default="arm",
        help="physical probe: fingertip on the arm, or floating (default: arm)",
    )
    p.add_argument(
        "--tip-radius",
        type=float,
        default=0.005,
        metavar="M",
        help="physical probe: fingertip sphere radius in metres (default: 0.005)",
    )
    p.add_argument(
        "--track-object",
        action="store_true",
        help="physical probe: re-attach the grid to the object's pose before each touch",
    )
    p.add_argument(
        "--force-threshold",
        type=float,
        default=0.5,
        metavar="N",
        help="physical probe: contact force that stops the fingertip, newtons (default: 0.5)",
    )
    p.add_argument(
        "--coacd-threshold",
        type=float,
        default=0.05,
        help="physical probe: coacd concavity threshold (default: 0.05)",
    )
    p.add_argument(
        "--coacd-max-hulls",
        type=int,
        default=-1,
        help="physical probe: coacd maximum number of convex parts (default: -1, no limit)",
    )
    p.add_argument(
        "--coacd-timeout",
        type=float,
        default=120.0,
        metavar="S",
        help="physical probe: seconds before coacd falls back to the convex hull (default: 120)",
    )
    p.add_argument(
        "--base-distance",
        type=float,
        default=0.5,
        metavar="M",
        help="physical probe, arm: distance of the arm's base from the object, metres (default: 0.5)",
    )
    p.add_argument(
        "--base-yaw",
        type=float,
        default=0.0,
        metavar="RAD",
        help="physical probe, arm: where the base stands around the object, radians (0 = -x side)",
    )
    p.add_argument(
        "--n", type=int, default=100, help="number of generated hypotheses (default: 100)"
    )
    p.add_argument(
        "--resolution", type=int, default=40, metavar="R", help="grid resolution R (default: 40)"
    )
    p.add_argument(
        "--hypotheses-seed",
        type=int,
        default=None,
        metavar="S",
        help="seed of the hypothesis generator (default: --seed)",
    )
    p.add_argument(
        "--max-retries",
        type=int,
        default=3,
        help="next-best targets tried after an unreachable one (default: 3)",
    )
    p.add_argument(
        "--no-plots", dest="plots", action="store_false", help="skip PNG plots and shape pictures"
    )


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_object_options(p)
    p.add_argument(
        "--probe",
        choices=("ideal", "physical"),
        default="ideal",
        help="ideal voxel ray cast, or physical MuJoCo fingertip (default: ideal)",
    )
    add_shared_options(p)
    p.add_argument(
        "--snapshots",
        action="store_true",
        help="physical probe: save an offscreen picture at each contact (DIR/snapshots/)",
    )
    p.add_argument("--out", metavar="DIR", required=True, help="results folder")
    p.add_argument(
        "--force", action="store_true", help="recompute a finished run with the same config"
    )
    p.add_argument("--quiet", action="store_true", help="no per-touch progress lines")


def report_done(kind: str, res: Any) -> None:
    s = res.summary
    j = s["jaccard"]
    if isinstance(j, dict):
        text = ", ".join(f"{k} {v[0]:.3f} -> {v[-1]:.3f}" for k, v in j.items())
    else:
        text = f"{j[0]:.3f} -> {j[-1]:.3f}"
    state = "already done" if res.status == "skipped" else "done"
    print(f"{kind} {state}: {res.out} (Jaccard {text})")


def main(args: argparse.Namespace) -> int:
    from core.experiment import config_from_args, run_experiment

    config = config_from_args(args)
    res = run_experiment(config, args.out, force=args.force, quiet=args.quiet)
    report_done("run", res)
    return 0
