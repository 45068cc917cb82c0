"""Behaviour identity check: the README main job and a small sweep, before and after a change.

Runs, for each of two source trees, ``compare --object mug`` (the README's main
job) and a small sweep (two objects x variance/random x ideal/physical, 3
touches), each side in its own cache folder, then compares every
``touches.csv``, ``comparison.csv``, ``summary.json`` and ``weights.npz``
byte for byte apart from wall-time columns/keys and ``versions``.

    python bench/check_identity.py --before HEAD~3            # before = a git ref, after = this tree
    python bench/check_identity.py --before-dir /tmp/identity/before --after-dir ...

A ref is checked out into a temporary ``git worktree`` and run with that
tree first on ``PYTHONPATH``. Prints one line per compared file and exits 1
on any difference.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

JOBS: tuple[tuple[str, list[str]], ...] = (
    ("compare", ["compare", "--object", "mug", "--out", "{out}/compare"]),
    (
        "sweep",
        [
            "sweep",
            "--objects",
            "horseshoe",
            "can",
            "--strategies",
            "variance",
            "random",
            "--probes",
            "ideal",
            "physical",
            "--touches",
            "3",
            "--workers",
            "1",
            "--out",
            "{out}/sweep",
        ],
    ),
)

#: keys whose values are wall times, versions or machine paths
_VOLATILE = ("timings", "versions", "seconds", "wall_time_s", "select_s", "probe_s", "update_s")


def run_tree(tree: Path, out: Path) -> None:
    """Run every job with ``tree``'s sources into ``out`` (own cache folder)."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(tree) + os.pathsep + env.get("PYTHONPATH", "")
    env["TACTILE_GLANCES_CACHE"] = str(out / "cache")
    env.setdefault("MUJOCO_GL", "egl")
    for name, argv in JOBS:
        args = [a.format(out=out) for a in argv]
        cmd = [sys.executable, "-c", "import sys; from core.cli import main; sys.exit(main())"]
        print(f"[{tree.name}] {name}: tactile-glances {' '.join(args)}", flush=True)
        subprocess.run(cmd + args, env=env, cwd=tree, check=True, stdout=subprocess.DEVNULL)


def _scrub(x: Any) -> Any:
    if isinstance(x, dict):
        return {
            k: _scrub(v)
            for k, v in x.items()
            if k not in _VOLATILE and not k.endswith("_s") and k != "path"
        }
    if isinstance(x, list):
        return [_scrub(v) for v in x]
    return x


def _csv_rows(path: Path) -> list[dict[str, str]]:
    rows = list(csv.DictReader(io.StringIO(path.read_text())))
    return [{k: v for k, v in r.items() if not k.endswith("_s")} for r in rows]


def compare_trees(a: Path, b: Path) -> int:
    """Number of differing files between two output folders (prints each)."""
    bad = 0
    files = sorted(
        p.relative_to(a)
        for p in a.rglob("*")
        if p.name in ("summary.json", "touches.csv", "comparison.csv", "weights.npz")
        and "cache" not in p.relative_to(a).parts
    )
    if not files:
        print("no results found under", a)
        return 1
    for rel in files:
        pa, pb = a / rel, b / rel
        if not pb.exists():
            print(f"MISSING  {rel}")
            bad += 1
            continue
        if rel.suffix == ".json":
            same = _scrub(json.loads(pa.read_text())) == _scrub(json.loads(pb.read_text()))
        elif rel.suffix == ".csv":
            same = _csv_rows(pa) == _csv_rows(pb)
        else:
            za, zb = np.load(pa), np.load(pb)
            same = sorted(za.files) == sorted(zb.files) and all(
                np.array_equal(za[k], zb[k]) for k in za.files
            )
        print(f"{'same    ' if same else 'DIFFERS '} {rel}")
        bad += not same
    return bad


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", help="git ref for the 'before' tree")
    ap.add_argument("--before-dir", type=Path, help="existing 'before' results (skip running)")
    ap.add_argument("--after-dir", type=Path, help="existing 'after' results (skip running)")
    ap.add_argument("--work", type=Path, default=None, help="folder for outputs (default: temp)")
    args = ap.parse_args()
    work = args.work or Path(tempfile.mkdtemp(prefix="tg-identity-"))
    before = args.before_dir
    if before is None:
        if not args.before:
            ap.error("give --before REF or --before-dir")
        tree = work / "before-tree"
        if not tree.exists():
            subprocess.run(
                ["git", "worktree", "add", "--detach", str(tree), args.before],
                cwd=ROOT,
                check=True,
            )
        before = work / "before"
        run_tree(tree, before)
    after = args.after_dir
    if after is None:
        after = work / "after"
        run_tree(ROOT, after)
    bad = compare_trees(before, after)
    print("identical" if bad == 0 else f"{bad} file(s) differ")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
