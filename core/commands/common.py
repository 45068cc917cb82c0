"""Options and messages shared by the ``run``, ``compare``, ``sweep`` and ``hypotheses`` commands."""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
from typing import Any

from core.experiments.config import RunConfig


def add_object_options(p: argparse.ArgumentParser, *, like: bool = False) -> None:
    """``--object NAME`` or ``--mesh PATH`` (exactly one), with :class:`RunConfig`'s help;
    with ``like``, ``--like FOLDER`` is a third choice (:mod:`core.experiments.like`)."""
    fields = RunConfig.__dataclass_fields__
    src = p.add_mutually_exclusive_group(required=True)
    for name in ("object", "mesh"):
        meta = fields[name].metadata
        src.add_argument(f"--{name}", metavar=meta["metavar"], help=meta["help"])
    if like:
        src.add_argument(
            "--like",
            metavar="FOLDER",
            help="every option of the finished run in FOLDER (its summary.json), with pictures; "
            "options given here change it (look at one run of a sweep as it ran)",
        )


def add_output_options(p: argparse.ArgumentParser, *, out_help: str, snapshots_help: str) -> None:
    """``--snapshots``, ``--out``, ``--force`` and ``--quiet`` of ``run`` and ``compare``."""
    p.add_argument("--snapshots", action="store_true", help=snapshots_help)
    p.add_argument(
        "--video",
        action="store_true",
        help="physical probe: write touches.gif, one frame per touch attempt seen across the "
        "approach line (target, line, contact and contact forces drawn)",
    )
    p.add_argument("--out", metavar="DIR", required=True, type=out_folder, help=out_help)
    p.add_argument(
        "--force", action="store_true", help="recompute a finished run with the same config"
    )
    p.add_argument("--quiet", action="store_true", help="no per-touch progress lines")


def report_done(kind: str, res: Any) -> None:
    """One line: where the results went and the Jaccard before -> after."""
    j = res.summary["jaccard"]
    if isinstance(j, dict):
        text = ", ".join(f"{k} {v[0]:.3f} -> {v[-1]:.3f}" for k, v in j.items())
    else:
        text = f"{j[0]:.3f} -> {j[-1]:.3f}"
    state = "already done" if res.status == "skipped" else "done"
    print(f"{kind} {state}: {res.out} (Jaccard {text})")


def out_folder(text: str) -> str:
    """``--out``: a folder name, not an empty one (which would mean the current folder)."""
    if not text.strip():
        raise argparse.ArgumentTypeError(
            "an empty path; expected a folder name (use . to mean here)"
        )
    return text


def int_at_least(low: int) -> Callable[[str], int]:
    """An argparse ``type``: an integer >= ``low`` (``--limit 0`` meant "no limit" before)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"got {text!r}, expected an integer >= {low}"
            ) from None
        if value < low:
            raise argparse.ArgumentTypeError(f"got {value}, expected an integer >= {low}")
        return value

    return parse


def positive_number(text: str) -> float:
    """An argparse ``type``: a finite number > 0 (minutes, say; ``nan`` is not one)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"got {text!r}, expected a number > 0") from None
    if not (value > 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"got {text}, expected a finite number > 0")
    return value


def options_named(
    add_arguments: Callable[[argparse.ArgumentParser], None], argv: Sequence[str]
) -> set[str]:
    """The destinations of the options that ``argv`` names (at any value, the default's too)
    for a command whose options ``add_arguments`` adds: what a command takes from the command
    line rather than from a file (``sweep --config``) or a recorded run (``run --like``)."""
    parser = argparse.ArgumentParser(add_help=False, exit_on_error=False)
    add_arguments(parser)
    for action in parser._actions:
        action.default = argparse.SUPPRESS
    try:
        given, _ = parser.parse_known_args(list(argv))  # the subcommand's name is left over
    except (argparse.ArgumentError, SystemExit):  # the command's own parser has checked argv
        return set()
    return set(vars(given))
