"""Where a study's time goes, and what docs/study.toml would take (issue 17). Prints its figures.

1. **A profile of one small study** (default ``docs/study_quick.toml``), run from an empty
   cache with the CLI exactly as a user would (``tactile-glances sweep``, the default
   2-worker pool): the wall time of the whole sweep, and from every run folder's
   ``timings`` the seconds per stage summed over runs: preparing inputs (view, ground
   truth, hypotheses), the upper bounds (computed once per inputs and weight mode before
   the runs), selection, probe, update, the per-touch metrics, writing the run's files;
   plus the process start-up (``python -c "import core.cli"``) and what is left over
   (pool hand-offs, runs.csv, waiting), all measured in the same session.
2. **A projection of a full study** (default ``docs/study.toml``): a sample of its grid
   (``--sample K`` scans x its first seed, every strategy / weight mode / score of the
   file), run cold, scaled to the file's runs: (inputs + bounds) per (scan, seed), runs per
   configuration, divided by the workers; printed cold (empty cache) and warm (inputs and
   bounds cached).
3. **The oracle bound**, ``core.oracle`` (its default economies, and its exact ones:
   ``solver="exact"``) against the straightforward solver (``solver="reference"``) on
   ``--oracle-objects`` (bundled objects or ``ycb:`` scans; ``issue``: every bundled object
   and the 12 scans of ``docs/study_physical.toml``, the set issue 17 names), both weight modes (the
   reference through ``scipy.optimize.minimize``, as before ``core.slsqp``): seconds,
   ratio and the difference of the bound (the issue asks for 20x, within 1e-3); with
   ``--reversed`` also the reference on the same problem with the hypotheses in reverse order,
   which shows how far the reference's own value moves where its path is chaotic; with
   ``--filed REV`` also the bound as the tree at commit ``REV`` computes it (checked out in a
   temporary git worktree, run in a subprocess on the same hypotheses and truth, one thread):
   issue 17 asks for 20x against the bound of the day it was filed (c3aad06). The fast bound
   is timed with its coordinate steps on the hard Jaccard (``core.hard_jaccard``, the default)
   and without them; the exact and reference solvers run without them (the annealed path as
   the issue measured it), so "bound" compares the default bound with the old one (it may
   only be higher, by what the steps add) and "annealed" the two annealed paths.

Run: ``python bench/bench_study.py [--config docs/study_quick.toml] [--project docs/study.toml]
[--sample 2] [--oracle-objects mug,banana,bowl] [--workers 2] [--filed c3aad06]``.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
import tomllib
from collections.abc import Iterator
from pathlib import Path

from core.errors import TactileGlancesError
from core.experiments.inputs import resolve_object

STAGES = ("select_s", "probe_s", "update_s", "metrics_s", "write_s")


def _sweep(config: Path, out: Path, cache: Path, workers: int) -> float:
    """Run ``tactile-glances sweep`` from the CLI; its wall seconds."""
    env = {**os.environ, "TACTILE_GLANCES_CACHE": str(cache), "MUJOCO_GL": "egl"}
    cmd = [sys.executable, "-m", "core.cli", "sweep", "--config", str(config), "--out", str(out),
           "--workers", str(workers), "--no-progress"]  # fmt: skip
    t0 = time.perf_counter()
    subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def _timings(out: Path) -> list[dict]:
    return [
        json.loads(p.read_text())["timings"] for p in sorted((out / "runs").glob("*/summary.json"))
    ]


def _profile(label: str, rows: list[dict], wall: float, workers: int) -> dict[str, float]:
    """Print the stage sums of ``rows`` and return them with the inputs' and bounds' cost."""
    sums: dict[str, float] = {}
    inputs: dict[str, float] = {}
    bounds: dict[str, float] = {}
    for t in rows:
        for key in STAGES:
            sums[key] = sums.get(key, 0.0) + float(t.get(key) or 0.0)
        # the stages' seconds when the inputs were built (kept in the cache): one entry each
        stages = t.get("prepare_stages_s") or {}
        key = json.dumps(stages, sort_keys=True)
        if stages and key not in inputs:
            inputs[key] = float(sum(stages.values()))
            for name, v in stages.items():
                sums[f"prepare:{name}"] = sums.get(f"prepare:{name}", 0.0) + float(v)
        c = t.get("upper_bounds_compute_s")
        if c is not None:
            bounds[f"{c:.9f}"] = float(c)  # one entry per computed bound
    sums["inputs (prepare, each once)"] = sum(inputs.values())
    sums["upper bounds (each once)"] = sum(bounds.values())
    busy = sum(v for k, v in sums.items() if not k.startswith("prepare:"))
    print(f"\n{label}: {len(rows)} runs, wall {wall:.1f} s with {workers} workers")
    for key, v in sums.items():
        print(f"  {key:32s} {v:8.2f} s")
    explore = sum(float(t.get("explore_s") or 0.0) for t in rows)
    print(f"  {'explore (all touches)':32s} {explore:8.2f} s")
    print(f"  {'left over (start-up, pool, csv)':32s} {wall * workers - busy:8.2f} s "
          f"(wall x workers - the stages)")  # fmt: skip
    sums["explore"] = explore
    sums["n_bounds"] = float(len(bounds))
    return sums


def _sample_config(project: Path, k: int, folder: Path) -> tuple[Path, int, int]:
    """A copy of ``project`` on its first ``k`` objects and first seed; (path, runs, inputs)
    of the full file."""
    table = tomllib.loads(project.read_text(encoding="utf-8"))
    from core.experiments.sweep_spec import expand_objects

    objects = expand_objects(table.get("objects", []))
    seeds = table.get("seeds", [0])
    per_input = 1
    for key in ("strategies", "weights", "scores", "update", "probes", "priors", "step_sizes"):
        per_input *= max(1, len(table.get(key, [None])))
    table["objects"] = objects[:k]
    table["seeds"] = seeds[:1]
    lines = []
    for key, v in table.items():
        lines.append(f"{key} = {json.dumps(v)}")
    path = folder / "sample.toml"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    n_inputs = len(objects) * len(seeds)
    return path, n_inputs * per_input, n_inputs


@contextlib.contextmanager
def _minimize_slsqp() -> Iterator[None]:
    """Every SLSQP solve through ``scipy.optimize.minimize`` (``core.slsqp.solve(...,
    direct=False)``): the reference is timed as it was before the direct driver (the same
    weights bit for bit, tests/test_core_slsqp.py), so its ratio is against the solver the
    issue measured, not against a reference that got faster too."""
    from core import slsqp

    solve = slsqp.solve
    slsqp.solve = functools.partial(solve, direct=False)  # type: ignore[assignment]
    try:
        yield
    finally:
        slsqp.solve = solve  # type: ignore[assignment]


#: what the worktree's subprocess runs: its own ``core.metrics.oracle_weights`` on the saved
#: problem, one thread, timed around the call only (imports and loading are not counted)
_FILED_SCRIPT = """
import json, sys, time
import numpy as np
from threadpoolctl import threadpool_limits
from core.belief import Belief
from core.metrics import oracle_weights
d = np.load(sys.argv[1])
b = Belief(d["h"], mode=sys.argv[2])
with threadpool_limits(limits=1):
    t0 = time.perf_counter()
    _, j = oracle_weights(b, d["g"])
    t = time.perf_counter() - t0
print(json.dumps({"j": float(j), "t": t}))
"""


@contextlib.contextmanager
def _worktree(rev: str) -> Iterator[Path]:
    """The tree at ``rev`` checked out in a temporary git worktree (removed afterwards)."""
    repo = Path(__file__).resolve().parent.parent
    with tempfile.TemporaryDirectory() as tmp:
        tree = Path(tmp) / "tree"
        made = subprocess.run(["git", "-C", str(repo), "worktree", "add", "--detach", "--quiet",
                               str(tree), rev], capture_output=True, text=True)  # fmt: skip
        if made.returncode != 0:
            raise SystemExit(f"--filed {rev}: git could not check it out in a worktree "
                             f"({made.stderr.strip().splitlines()[-1] if made.stderr.strip() else 'no message'})")  # fmt: skip
        try:
            yield tree
        finally:
            subprocess.run(["git", "-C", str(repo), "worktree", "remove", "--force", str(tree)],
                           check=False)  # fmt: skip


def _filed_bound(tree: Path, problem: Path, mode: str) -> tuple[float, float]:
    """(bound, seconds) of the tree at ``tree`` on the saved ``problem``."""
    env = {**os.environ, "PYTHONPATH": str(tree), "OPENBLAS_NUM_THREADS": "1",
           "OMP_NUM_THREADS": "1"}  # fmt: skip
    out = subprocess.run([sys.executable, "-c", _FILED_SCRIPT, str(problem), mode], cwd=tree,
                         env=env, check=True, capture_output=True, text=True).stdout  # fmt: skip
    row = json.loads(out.strip().splitlines()[-1])
    return float(row["j"]), float(row["t"])


def _oracle(objects: list[str], reversed_too: bool = False, filed: str | None = None) -> None:
    with contextlib.ExitStack() as stack:
        tree = scratch = None
        if filed:
            tree = stack.enter_context(_worktree(filed))
            scratch = Path(stack.enter_context(tempfile.TemporaryDirectory()))
        _oracle_in(objects, reversed_too, filed, tree, scratch)


def _oracle_in(
    objects: list[str],
    reversed_too: bool,
    filed: str | None,
    tree: Path | None,
    scratch: Path | None,
) -> None:
    """The oracle table; with ``tree`` (the ``filed`` revision's worktree) also its bound,
    on problems saved under ``scratch``."""
    import numpy as np
    from threadpoolctl import threadpool_limits

    from core.belief import Belief
    from core.experiments.config import RunConfig
    from core.experiments.inputs import Resolver
    from core.metrics import oracle_weights

    print("\noracle bound: core.oracle vs the reference solver (one thread, same session)")
    ratios, diffs, path_diffs, rises = [], [], [], []
    totals = [0.0, 0.0, 0.0]  # fast, exact, reference
    annealed_total = 0.0
    filed_ratios, filed_diffs, filed_total = [], [], 0.0
    with threadpool_limits(limits=1):
        for name in objects:
            inp = Resolver(RunConfig(object=name)).inputs()
            if tree is not None and scratch is not None:  # one problem file, both modes
                problem = scratch / "problem.npz"
                np.savez(problem, h=inp.hypotheses, g=np.asarray(inp.ground_truth))
            w_simplex = None
            for mode in ("normalized", "unnormalized"):
                b = Belief(inp.hypotheses, mode=mode)
                # the box bound takes the normalised oracle's weights as a sweep does (from
                # the bound cache, computed once for both modes); the paths below without them
                t0 = time.perf_counter()
                w_fast, jf = oracle_weights(b, inp.ground_truth, normalized_weights=w_simplex)
                tf = time.perf_counter() - t0
                w_simplex = w_fast
                t0 = time.perf_counter()
                _, ja = oracle_weights(b, inp.ground_truth, polish=False, from_simplex=False)
                ta = time.perf_counter() - t0
                t0 = time.perf_counter()
                _, je = oracle_weights(
                    b, inp.ground_truth, solver="exact", polish=False, from_simplex=False
                )
                te = time.perf_counter() - t0
                t0 = time.perf_counter()
                with _minimize_slsqp():  # the straightforward solver as the issue found it
                    _, jr = oracle_weights(
                        b, inp.ground_truth, solver="reference", polish=False, from_simplex=False
                    )
                tr = time.perf_counter() - t0
                # the same problem with the hypotheses in reverse order: what the reference's
                # own value is worth where its annealed path is sensitive to rounding
                extra = ""
                if reversed_too:
                    rev = Belief(inp.hypotheses[::-1].copy(), mode=mode)
                    _, jrev = oracle_weights(
                        rev, inp.ground_truth, solver="reference", polish=False,
                        from_simplex=False,
                    )  # fmt: skip
                    extra = f"  (reference, hypotheses reversed: {jrev - jr:+.1e})"
                if tree is not None and scratch is not None:
                    jd, td = _filed_bound(tree, problem, mode)
                    filed_ratios.append(td / tf)
                    filed_diffs.append(jf - jd)
                    filed_total += td
                    extra += (f"  (filed {filed}: {td:6.2f} s, x{td / tf:5.1f}, bound "
                              f"{jf - jd:+.1e})")  # fmt: skip
                ratios.append(tr / tf)
                diffs.append(jf - jr)
                path_diffs.append(ja - jr)
                rises.append(jf - ja)
                annealed_total += ta
                totals = [x + y for x, y in zip(totals, (tf, te, tr), strict=True)]
                print(f"  {name:20s} {mode:12s} fast {tf:6.2f} s (annealed {ta:6.2f} s)  exact "
                      f"{te:6.2f} s  reference {tr:6.2f} s  x{tr / tf:5.1f}  bound {jf:.5f} - "
                      f"{jr:.5f} = {jf - jr:+.1e}  (steps {jf - ja:+.1e}; annealed "
                      f"{ja - jr:+.1e}, exact {je - jr:+.1e}){extra}", flush=True)  # fmt: skip
    print(f"  median speed-up x{statistics.median(ratios):.1f} (min x{min(ratios):.1f}, "
          f"all bounds x{totals[2] / totals[0]:.1f}: fast {totals[0]:.1f} s (annealed only "
          f"{annealed_total:.1f} s), exact {totals[1]:.1f} s, reference {totals[2]:.1f} s); "
          f"largest shortfall {min(0.0, min(diffs)):+.1e}, of the annealed path "
          f"{min(0.0, min(path_diffs)):+.1e}; the coordinate steps (unnormalised: and the "
          f"normalised oracle's weights, given as a sweep's cache gives them) raised "
          f"{sum(r > 0 for r in rises)} of {len(rises)} bounds, by up to {max(rises):+.1e} "
          f"(mean {statistics.mean(rises):+.1e})")  # fmt: skip
    if filed_ratios:
        print(f"  against the tree at {filed} (the bound when issue 17 was filed): median "
              f"x{statistics.median(filed_ratios):.1f} (min x{min(filed_ratios):.1f}, all bounds "
              f"x{filed_total / totals[0]:.1f}: {filed_total:.1f} s against {totals[0]:.1f} s); "
              f"largest shortfall {min(0.0, min(filed_diffs)):+.1e}, largest rise "
              f"{max(filed_diffs):+.1e}")  # fmt: skip


def _oracle_objects(spec: str) -> list[str]:
    """The comma list of ``--oracle-objects``; ``issue`` stands for every bundled object and
    the scans of docs/study_physical.toml."""
    names: list[str] = []
    for item in (s.strip() for s in spec.split(",")):
        if item == "issue":
            from core.objects import list_objects

            repo = Path(__file__).resolve().parent.parent
            physical = tomllib.loads((repo / "docs" / "study_physical.toml").read_text())
            names += list(list_objects()) + list(physical["objects"])
        elif item:
            resolve_object(object=item)  # an unknown name fails here, in one line
            names.append(item)
    return names


#: the parts ``--skip`` may name
PARTS = ("profile", "project", "oracle")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--config", default="docs/study_quick.toml")
    ap.add_argument("--project", default="docs/study.toml")
    ap.add_argument("--sample", type=int, default=2, help="scans of --project to run")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--oracle-objects", default="mug,banana,bowl")
    ap.add_argument(
        "--skip", default="", help="comma list of parts to skip: profile,project,oracle"
    )
    ap.add_argument("--reversed", action="store_true",
                    help="also the reference on the hypotheses in reverse order (its own spread)")  # fmt: skip
    ap.add_argument("--filed", default=None, metavar="REV",
                    help="also time the bound of the tree at commit REV (issue 17: c3aad06)")  # fmt: skip
    args = ap.parse_args()
    skip = set(filter(None, args.skip.split(",")))
    if skip - set(PARTS):
        ap.error(
            f"--skip: unknown part {sorted(skip - set(PARTS))[0]!r}; parts: {', '.join(PARTS)}"
        )
    try:  # one line for a bad object name or config, as the CLI gives
        objects = _oracle_objects(args.oracle_objects) if "oracle" not in skip else []
    except TactileGlancesError as exc:
        ap.error(str(exc))

    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", "import core.cli"], check=True)
    print(f"process start-up (python -c 'import core.cli'): {time.perf_counter() - t0:.2f} s")
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        if "profile" not in skip:
            wall = _sweep(Path(args.config), root / "quick", root / "cache_quick", args.workers)
            _profile(f"{args.config}, empty cache", _timings(root / "quick"), wall, args.workers)
            warm = _sweep(Path(args.config), root / "quick2", root / "cache_quick", args.workers)
            print(f"  the same study again, inputs and bounds cached: {warm:.1f} s")
        if "project" not in skip:
            sample, n_runs, n_inputs = _sample_config(Path(args.project), args.sample, root)
            cold = _sweep(sample, root / "sample", root / "cache_sample", args.workers)
            _profile(f"{args.project}: sample of {args.sample} scans x 1 seed",
                     _timings(root / "sample"), cold, args.workers)  # fmt: skip
            warm = _sweep(sample, root / "sample2", root / "cache_sample", args.workers)
            rows = len(_timings(root / "sample2"))
            print(f"  the same sample again, inputs and bounds cached: {warm:.1f} s")
            # warm: runs only; cold - warm: inputs, decompositions and bounds, once each
            warm_s = n_runs * warm / rows
            cold_s = warm_s + n_inputs * max(0.0, cold - warm) / args.sample
            per_run = warm * args.workers / rows
            per_input = max(0.0, cold - warm) * args.workers / args.sample
            print(f"\nprojected {args.project} ({n_runs} runs, {n_inputs} inputs) on "
                  f"{args.workers} workers: {cold_s / 60:.1f} min from an empty cache, "
                  f"{warm_s / 60:.1f} min with inputs and bounds cached "
                  f"(a run {per_run:.2f} s of a worker, all included; an input "
                  f"{per_input:.2f} s)")  # fmt: skip
    if "oracle" not in skip:
        _oracle(objects, args.reversed, args.filed)


if __name__ == "__main__":
    main()
