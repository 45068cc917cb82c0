"""``compare``: the ideal and the physical probe on the same object, hypotheses and seed.

Two independent loops, each with its own belief; every physical touch's line
is also cast by the ideal probe, so ``comparison.csv`` measures the contact
discrepancy on the same line.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from core.belief import Belief
from core.choices import ProbeKind
from core.experiments import plots
from core.experiments.config import RunConfig
from core.experiments.folders import claim_folder, holding
from core.experiments.inputs import Resolver
from core.experiments.probes import make_probe, table_support
from core.experiments.results import read_summary, versions, write_csv
from core.experiments.run import (
    VIDEO,
    RunResult,
    cached_upper_bounds,
    run_loop,
    single_threaded_blas,
)
from core.experiments.same_line import COMPARISON_COLUMNS, comparison_rows, discrepancy_stats
from core.io import atomic_write_json
from core.probe import IdealProbe


def compare_experiment(
    config: RunConfig,
    out: str | Path,
    *,
    force: bool = False,
    quiet: bool = True,
) -> RunResult:
    """Ideal and physical probe on the same object, hypotheses and seed (``compare``).

    Writes ``out/ideal/`` and ``out/physical/`` (each a complete run folder),
    ``out/comparison.csv`` (:data:`COMPARISON_COLUMNS`), ``out/jaccard.png``,
    ``out/discrepancy.png`` and, last, ``out/summary.json``.
    """
    out = Path(out)
    resolver = Resolver(config.replace(probe=ProbeKind.PHYSICAL))
    resolved = resolver.resolved()
    resolved["command"] = "compare"
    resolved["probe"] = "ideal+physical"
    if claim_folder(out, resolved, force=force):
        return RunResult("skipped", out, read_summary(out))
    # the sub-folders must not hold other runs either
    for kind in ProbeKind:
        claim_folder(out / kind, dict(resolved, command="run", probe=kind.value), force=True)
    with holding(out), single_threaded_blas():
        return _compare(config, out, resolved, resolver, quiet)


def _compare(
    config: RunConfig, out: Path, resolved: dict[str, Any], resolver: Resolver, quiet: bool
) -> RunResult:
    ideal_cfg = config.replace(probe=ProbeKind.IDEAL)
    phys_cfg = config.replace(probe=ProbeKind.PHYSICAL)
    ideal_res = dict(resolved, command="run", probe="ideal")
    phys_res = dict(resolved, command="run", probe="physical")
    inputs = resolver.inputs()
    t0 = time.perf_counter()
    upper = (
        cached_upper_bounds(Belief(inputs.hypotheses, mode=config.weights), inputs.ground_truth)
        if config.bounds
        else {}
    )
    upper = dict(upper)
    upper_compute_s = upper.pop("seconds", None)
    upper_s = time.perf_counter() - t0

    ideal_loop = run_loop(
        ideal_cfg,
        ideal_res,
        inputs,
        out / "ideal",
        IdealProbe(inputs.ground_truth, support=table_support(ideal_cfg, inputs)),
        quiet=quiet,
        upper=upper,
    )
    snap = out / "physical" / "snapshots" if config.snapshots else None
    film = out / "physical" / VIDEO if config.video else None
    with make_probe(phys_cfg, inputs, snapshot_dir=snap, video_path=film) as physical:
        phys_loop = run_loop(
            phys_cfg, phys_res, inputs, out / "physical", physical, quiet=quiet, upper=upper
        )

    ideal_j = list(ideal_loop.summary["jaccard"])
    rows = comparison_rows(
        list(phys_loop.exploration.records), phys_loop.lines, ideal_j, inputs.grid
    )
    write_csv(out / "comparison.csv", rows, COMPARISON_COLUMNS)
    stats = discrepancy_stats(rows)
    if config.plots:
        plots.jaccard_plot(
            out / "jaccard.png",
            {"ideal": ideal_j, "physical": phys_loop.summary["jaccard"]},
            upper_bounds=upper,
            title=f"{inputs.obj.name}: {config.strategy}, {config.weights}, step {config.step_size:g}",
        )
        plots.discrepancy_histogram(
            out / "discrepancy.png",
            [r["distance_voxels"] for r in rows if r["distance_voxels"] is not None],
            title=f"{inputs.obj.name}: physical vs ideal contact voxel on the same line",
        )
    summary = {
        "config": resolved,
        "versions": versions(),
        "seed": int(config.seed),
        "jaccard": {"ideal": ideal_j, "physical": phys_loop.summary["jaccard"]},
        "global_entropy": {
            "ideal": ideal_loop.summary["global_entropy"],
            "physical": phys_loop.summary["global_entropy"],
        },
        "upper_bounds": upper,
        "outcomes": {
            "ideal": ideal_loop.summary["outcomes"],
            "physical": phys_loop.summary["outcomes"],
        },
        "discrepancy": stats,
        "timings": {
            "prepare_s": inputs.info.get("prepare_s"),
            "upper_bounds_s": upper_s,
            "upper_bounds_compute_s": upper_compute_s,
            "ideal": ideal_loop.summary["timings"],
            "physical": phys_loop.summary["timings"],
        },
        "grid": inputs.grid.to_dict(),
        "object": inputs.info.get("object"),
        "hypotheses": inputs.info.get("hypotheses"),
        "decomposition": phys_loop.summary.get("decomposition"),
        "runs": {"ideal": "ideal", "physical": "physical"},
    }
    atomic_write_json(out / "summary.json", summary)
    return RunResult("done", out, summary, phys_loop)
