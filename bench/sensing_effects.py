"""What contact patches and each sensing imperfection do to the ideal-vs-physical comparison.

    python bench/sensing_effects.py --out results/sensing [--workers 2]   # runs (resumable), table
    python bench/sensing_effects.py --out results/sensing --report   # the table from finished runs

One sweep folder per variant under ``--out`` (objects x seeds, the random strategy,
so that the ideal and the physical probe touch the same lines: common random
numbers). Variants: the ideal probe with point and patch observations; the
physical probe (fixed object, floating fingertip unless named) with exact
sensing, patches, a wrist force/torque sensor, force noise with a threshold and
with a CUSUM detector, detection latency, a forward-kinematics offset; and the
arm with exact and with joint-torque sensing, encoder noise, and encoder noise with the
path filter (``--path-filter-steps``). Every variant runs with :data:`PINNED_UPDATE` and
:data:`PINNED` (the settings of the README's table).

Per variant the table gives: the mean distance (voxels) between the physical
contact voxel and the ideal probe's on the same line, over touches where both
touched, and the share of those more than one voxel apart; the share of
touches whose outcome differs from the ideal probe's on the same line; the
share of false alarms; the mean final Jaccard; and, paired on (object,
seed), the Jaccard gap to the ideal probe with the same observation kind
(final Jaccard, physical - ideal) with a 95% t interval and the Wilcoxon p.
Patches: paired (patch - point) final Jaccard, ideal and physical.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from core.experiments.results import read_csv
from core.experiments.stats import paired, t_interval
from core.experiments.sweep import run_sweep
from core.experiments.sweep_spec import SweepSpec

OBJECTS = ["ycb:025_mug", "ycb:011_banana", "ycb:006_mustard_bottle"]
FLOAT = {"fingertip": "floating"}
#: variant name -> (probe, shared options)
VARIANTS: dict[str, tuple[str, dict[str, Any]]] = {
    "ideal point": ("ideal", {}),
    "ideal patch": ("ideal", {"observation": "patch"}),
    "exact": ("physical", FLOAT),
    "exact patch": ("physical", {**FLOAT, "observation": "patch"}),
    "wrench (F/T)": ("physical", {**FLOAT, "sensing": "wrench"}),
    "noise 0.1 N": ("physical", {**FLOAT, "force_noise": 0.1}),
    "noise 0.1 N + CUSUM": ("physical", {**FLOAT, "force_noise": 0.1, "detector": "cusum"}),
    "noise 0.3 N": ("physical", {**FLOAT, "force_noise": 0.3}),
    "noise 0.3 N + CUSUM": ("physical", {**FLOAT, "force_noise": 0.3, "detector": "cusum"}),
    "noise 0.3 N + CUSUM drift 0.5 N": (
        "physical",
        {**FLOAT, "force_noise": 0.3, "detector": "cusum", "cusum_drift": 0.5},
    ),
    "noise 0.3 N + filter 25 steps": (
        "physical",
        {**FLOAT, "force_noise": 0.3, "filter_steps": 25},
    ),
    "latency 20 steps": ("physical", {**FLOAT, "latency_steps": 20}),
    "latency 100 steps": ("physical", {**FLOAT, "latency_steps": 100}),
    "FK offset 2 mm": ("physical", {**FLOAT, "fk_offset_mm": 2.0}),
    "FK offset 5 mm": ("physical", {**FLOAT, "fk_offset_mm": 5.0}),
    "arm exact": ("physical", {"fingertip": "arm"}),
    "arm joint-torque": ("physical", {"fingertip": "arm", "sensing": "joint-torque"}),
    "arm encoder noise 0.5 deg": ("physical", {"fingertip": "arm", "encoder_noise_deg": 0.5}),
    "arm encoder noise 0.5 deg + path filter 100 steps": (
        "physical",
        {"fingertip": "arm", "encoder_noise_deg": 0.5, "path_filter_steps": 100},
    ),
}
#: the settings the README's table was measured with (2026-12-16), pinned so that the table
#: reproduces though the defaults have moved since: the least-change update, the prior's
#: hypotheses as they are, the fingertip's motion of then (40 mm/s, a waypoint every mm)
PINNED_UPDATE = "least-change"
PINNED: dict[str, Any] = {
    "warp": 0.0,
    "approach_speed": 0.04,
    "waypoint_spacing": 0.001,
}


def folder(root: Path, name: str) -> Path:
    return root / name.replace(" ", "_").replace("/", "").replace("(", "").replace(")", "")


def run(root: Path, objects: list[str], seeds: list[int], touches: int, workers: int) -> None:
    for name, (probe, options) in VARIANTS.items():
        t0 = time.perf_counter()
        spec = SweepSpec(
            objects=objects,
            strategies=["random"],
            updates=[PINNED_UPDATE],
            probes=[probe],
            seeds=seeds,
            base={"touches": touches, "plots": False, "bounds": False, **PINNED, **options},
        )
        res = run_sweep(spec, folder(root, name), workers=workers, progress=False)
        print(
            f"{name}: {res.computed} computed, {res.skipped} done before, {res.failed} failed "
            f"({time.perf_counter() - t0:.0f} s)",
            flush=True,
        )


def runs_of(root: Path, name: str) -> dict[tuple[str, str], Path]:
    index = folder(root, name) / "runs.csv"
    if not index.is_file():
        return {}
    rows = [r for r in read_csv(index) if r["status"] == "finished"]
    return {(r["object"], r["seed"]): folder(root, name) / r["folder"] for r in rows}


def final_jaccard(run: Path) -> float:
    return float(json.loads((run / "summary.json").read_text())["jaccard"][-1])


def touch_stats(runs: dict[tuple[str, str], Path]) -> dict[str, float]:
    """Over all touches of the runs: mean contact distance (voxels) where both probes
    touched, the share of those more than one voxel apart, the share of touches whose
    outcome differs from the ideal probe's on the same line, and of false alarms."""
    dist, differ, alarms, n = [], 0, 0, 0
    for run in runs.values():
        for r in read_csv(run / "touches.csv"):
            n += 1
            differ += r["outcome"] != r.get("ideal_outcome_same_line", r["outcome"])
            alarms += r.get("false_alarm") == "true"
            if r.get("contact_distance_voxels"):
                dist.append(float(r["contact_distance_voxels"]))
    d = np.asarray(dist)
    return {
        "distance": float(d.mean()) if d.size else float("nan"),
        "far": float(np.mean(d > 1.0 + 1e-9)) if d.size else float("nan"),
        "differ": differ / max(n, 1),
        "alarms": alarms / max(n, 1),
    }


def report(root: Path) -> str:
    finals = {
        name: {k: final_jaccard(p) for k, p in runs_of(root, name).items()} for name in VARIANTS
    }
    lines = [
        "| variant | runs | contact distance, mean (voxels) | > 1 voxel | outcome differs "
        "| false alarms | final Jaccard | gap to ideal (physical - ideal), 95% CI | p |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, (probe, options) in VARIANTS.items():
        runs = runs_of(root, name)
        if not runs:
            continue
        mean = t_interval(list(finals[name].values())).mean
        if probe == "ideal":
            lines.append(f"| {name} | {len(runs)} | - | - | - | - | {mean:.3f} | - | - |")
            continue
        st = touch_stats(runs)
        ideal = "ideal patch" if options.get("observation") == "patch" else "ideal point"
        gap = paired(finals[name], finals[ideal])
        gap_text = "-" if gap is None else gap.difference.text()
        p_text = "-" if gap is None else f"{gap.p_value:.2g}"
        lines.append(
            f"| {name} | {len(runs)} | {st['distance']:.2f} | {st['far']:.0%} | {st['differ']:.0%} "
            f"| {st['alarms']:.0%} | {mean:.3f} | {gap_text} | {p_text} |"
        )
    lines += ["", "| patches (patch - point), final Jaccard | pairs | mean, 95% CI | p |"]
    lines += ["|---|---|---|---|"]
    for patch, point in (("ideal patch", "ideal point"), ("exact patch", "exact")):
        d = paired(finals[patch], finals[point])
        if d is not None:
            lines.append(
                f"| {patch.split()[0]} | {d.difference.n} | {d.difference.text()} | {d.p_value:.2g} |"
            )
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--objects", nargs="+", default=OBJECTS)
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--touches", type=int, default=10)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--report", action="store_true", help="only the table, from finished runs")
    args = ap.parse_args()
    if not args.report:
        run(args.out, args.objects, args.seeds, args.touches, args.workers)
    table = report(args.out)
    (args.out / "sensing_effects.md").write_text(table + "\n")
    print(table)


if __name__ == "__main__":
    main()
