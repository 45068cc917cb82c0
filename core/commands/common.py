"""Options and messages shared by the ``run``, ``compare``, ``sweep`` and ``hypotheses`` commands."""

from __future__ import annotations

import argparse
from typing import Any

from core.experiments.config import RunConfig


def add_object_options(p: argparse.ArgumentParser) -> None:
    """``--object NAME`` or ``--mesh PATH`` (exactly one), with :class:`RunConfig`'s help."""
    fields = RunConfig.__dataclass_fields__
    src = p.add_mutually_exclusive_group(required=True)
    for name in ("object", "mesh"):
        meta = fields[name].metadata
        src.add_argument(f"--{name}", metavar=meta["metavar"], help=meta["help"])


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
