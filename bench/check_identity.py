"""Behaviour identity check: the README main job and a small sweep, before and after a change.

Runs, for each of two source trees, ``compare --object mug`` (the README's main
job) and a small sweep (two objects x variance/random x ideal/physical, 3
touches), each side in its own cache folder, then compares every
``touches.csv``, ``comparison.csv``, ``summary.json`` and ``weights.npz``
byte for byte apart from wall-time columns/keys and ``versions``.

    python bench/check_identity.py --before HEAD~3            # before = a git ref, after = this tree
    python bench/check_identity.py --before-dir /tmp/identity/before --after-dir ...
    python bench/check_identity.py --before HEAD~3 --quick    # also docs/study_quick.toml
    python bench/check_identity.py --before HEAD~1 --ignore upper_bounds  # a bound change only
    python bench/check_identity.py --ray 127.0.0.1:6379       # local pool vs a Ray cluster

``--ray ADDRESS`` runs this tree's sweeps (the small one and, with ``--quick``, the
quick study) twice, on the local process pool (2 workers) and on the Ray cluster at
ADDRESS (started by hand: ``ray start --head`` plus workers), each in its own cache
folder, compares the results the same way and prints the runs per minute of each.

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
import time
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


QUICK = ("quick", ["sweep", "--config", "docs/study_quick.toml", "--workers", "1",
                   "--out", "{out}/quick"])  # fmt: skip


def run_tree(
    tree: Path, out: Path, jobs: tuple[tuple[str, list[str]], ...] = JOBS
) -> dict[str, float]:
    """Run every job with ``tree``'s sources into ``out`` (own cache folder); wall seconds
    per job."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(tree) + os.pathsep + env.get("PYTHONPATH", "")
    env["TACTILE_GLANCES_CACHE"] = str(out / "cache")
    env.setdefault("MUJOCO_GL", "egl")
    walls: dict[str, float] = {}
    for name, argv in jobs:
        args = [a.format(out=out) for a in argv]
        cmd = [sys.executable, "-c", "import sys; from core.cli import main; sys.exit(main())"]
        print(f"[{tree.name}] {name}: tactile-glances {' '.join(args)}", flush=True)
        t0 = time.perf_counter()
        subprocess.run(cmd + args, env=env, cwd=tree, check=True, stdout=subprocess.DEVNULL)
        walls[name] = time.perf_counter() - t0
    return walls


def _on(jobs: tuple[tuple[str, list[str]], ...], backend: list[str]) -> tuple:
    """The sweep jobs with ``--workers 1`` replaced by ``backend`` (the compare job dropped)."""
    out = []
    for name, argv in jobs:
        if argv[0] != "sweep":
            continue
        i = argv.index("--workers")
        out.append((name, argv[:i] + backend + argv[i + 2 :]))
    return tuple(out)


def _runs(folder: Path) -> int:
    return sum(1 for _ in folder.rglob("summary.json")) if folder.exists() else 0


def compare_backends(address: str, work: Path, jobs: tuple) -> int:
    """The sweeps on the local pool (2 workers) and on Ray at ``address``: differing files."""
    pool = run_tree(ROOT, work / "pool", _on(jobs, ["--workers", "2"]))
    ray = run_tree(ROOT, work / "ray", _on(jobs, ["--ray", address]))
    for name in pool:
        n = _runs(work / "pool" / name)
        print(f"{name}: {n} runs; pool (2 workers) {pool[name]:.1f} s = "
              f"{60 * n / pool[name]:.1f} runs/min, Ray {ray[name]:.1f} s = "
              f"{60 * n / ray[name]:.1f} runs/min (empty caches, each)")  # fmt: skip
    return compare_trees(work / "pool", work / "ray")


#: summary.json keys left out of the comparison by ``--ignore`` (e.g. ``upper_bounds`` after a
#: change of the bound's solver only), reported separately
IGNORED: set[str] = set()


def _scrub(x: Any) -> Any:
    if isinstance(x, dict):
        return {
            k: _scrub(v)
            for k, v in x.items()
            if k not in _VOLATILE and k not in IGNORED and not k.endswith("_s") and k != "path"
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
            ja, jb = json.loads(pa.read_text()), json.loads(pb.read_text())
            same = _scrub(ja) == _scrub(jb)
            for key in sorted(IGNORED):
                if isinstance(ja, dict) and ja.get(key) != jb.get(key):
                    print(f"ignored  {rel}: {key} {ja.get(key)} -> {jb.get(key)}")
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
    ap.add_argument("--quick", action="store_true", help="also run docs/study_quick.toml")
    ap.add_argument("--ignore", action="append", default=[], metavar="KEY",
                    help="a summary.json key to leave out of the comparison (printed when it "
                    "differs), e.g. upper_bounds; repeatable")  # fmt: skip
    ap.add_argument("--ray", metavar="ADDRESS", help="compare the local pool with this Ray cluster")
    args = ap.parse_args()
    IGNORED.update(args.ignore)
    work = args.work or Path(tempfile.mkdtemp(prefix="tg-identity-"))
    jobs = JOBS + ((QUICK,) if args.quick else ())
    if args.ray:
        bad = compare_backends(args.ray, work, jobs)
        print("identical" if bad == 0 else f"{bad} file(s) differ")
        return 1 if bad else 0
    before = args.before_dir
    if before is None:
        if not args.before:
            ap.error("give --before REF or --before-dir")
        tree = work / "before-tree"
        known = subprocess.run(["git", "rev-parse", "--verify", "--quiet",
                                f"{args.before}^{{commit}}"], cwd=ROOT, capture_output=True)  # fmt: skip
        if known.returncode != 0:
            ap.error(f"--before {args.before}: not a commit of this repository")
        if not tree.exists():
            subprocess.run(
                ["git", "worktree", "add", "--detach", str(tree), args.before],
                cwd=ROOT,
                check=True,
            )
        before = work / "before"
        run_tree(tree, before, jobs)
    after = args.after_dir
    if after is None:
        after = work / "after"
        run_tree(ROOT, after, jobs)
    bad = compare_trees(before, after)
    print("identical" if bad == 0 else f"{bad} file(s) differ")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
