"""One run: inputs -> belief -> exploration with one probe and one strategy -> results folder.

``run_loop`` explores and writes a run folder (format in
:mod:`core.experiments.results`); ``run_experiment`` is ``tactile-glances run``.
A probe other than the ideal one is wrapped so that every touch's line is
also cast by the ideal probe (:mod:`core.experiments.same_line`).
"""

from __future__ import annotations

import contextlib
import json
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import scipy.linalg  # noqa: F401 - loaded so that threadpoolctl can limit its BLAS
import scipy.optimize  # noqa: F401
from numpy.typing import NDArray
from threadpoolctl import threadpool_limits

from core.audit import effective_hypotheses
from core.belief import Belief
from core.choices import ProbeKind
from core.errors import Terminated
from core.experiments import plots
from core.experiments.config import RunConfig
from core.experiments.folders import claim_folder, holding
from core.experiments.inputs import Inputs, Resolver
from core.experiments.probes import decomposition_info, make_probe, physical_info
from core.experiments.results import (
    OBSERVATIONS,
    TOUCHES,
    clear_progress,
    read_summary,
    versions,
    write_observations,
    write_progress,
    write_summary,
    write_touches_csv,
)
from core.experiments.same_line import (
    LineCall,
    LineCastingProbe,
    comparison_rows,
    discrepancy_stats,
    same_line_columns,
)
from core.explore import Exploration, TouchRecord, explore
from core.grid import Grid
from core.io import DiskCache, atomic_save_npz, content_key
from core.metrics import upper_bounds_and_weights
from core.observation import Probe
from core.probe import IdealProbe
from core.strategies import RandomStrategy, make_run_strategy
from core.surface_metrics import SurfaceScorer
from core.truth import PartialTruth

#: the physical probe's touch film in a run folder (``--video``)
VIDEO = "touches.gif"

#: upper bounds per (hypotheses, ground truth, weight mode); v2: oracle never below best single
UPPER_BOUNDS_CACHE = DiskCache("upper_bounds", ".json")


@dataclass
class LoopResult:
    """One exploration with its inputs and the summary written for it.

    ``lines``: for a non-ideal probe, per touch the final line and both observations.
    """

    config: dict[str, Any]
    exploration: Exploration
    initial_belief: Belief
    summary: dict[str, Any]
    lines: list[LineCall] = field(default_factory=list)


@dataclass
class RunResult:
    """``status`` is ``"done"`` (computed now) or ``"skipped"`` (already finished)."""

    status: str
    out: Path | None
    summary: dict[str, Any]
    loop: LoopResult | None = None


def say(quiet: bool, msg: str) -> None:
    """Print a progress line to stderr unless ``quiet``."""
    if not quiet:
        print(msg, file=sys.stderr, flush=True)


def cached_upper_bounds(belief: Belief, ground_truth: NDArray[np.bool_]) -> dict[str, Any]:
    """``core.metrics.upper_bounds``, cached on disk by (hypotheses, ground truth, mode).

    The oracle-weights bound optimises the weights against the full ground
    truth (about a second at N = 100, R = 40); every run of a sweep on the same
    object and weight mode shares it (a sweep computes it once, before the
    runs). ``seconds`` is what computing it took, when it was computed (for the
    unnormalised mode, with the normalised oracle it starts from when that was not
    cached yet).
    """
    return _cached_bounds(belief, ground_truth)[0]


def _cached_bounds(
    belief: Belief, ground_truth: NDArray[np.bool_]
) -> tuple[dict[str, Any], NDArray[np.float64]]:
    """:func:`cached_upper_bounds` and the oracle's weights (N,), kept in the same entry:
    the unnormalised bound takes the normalised oracle's weights from its entry."""
    key = content_key(
        # v3: best of several starts; v4: core.oracle; v5: its near-boundary economies;
        # v6: coordinate steps on the hard Jaccard after the annealing; v7: the weights
        # kept, the unnormalised bound from the normalised oracle's weights too
        "upper_bounds-v7",
        np.ascontiguousarray(belief.hypotheses),
        np.ascontiguousarray(ground_truth, dtype=bool),
        str(belief.mode),
    )

    def read(path: Path) -> tuple[dict[str, Any], NDArray[np.float64]]:
        cached = json.loads(path.read_text())
        weights = np.asarray(cached["weights"], dtype=np.float64)
        if weights.shape != (belief.n,):
            raise ValueError(f"{weights.shape} weights, expected ({belief.n},)")
        return {
            "best_single": float(cached["best_single"]),
            "oracle_weights": float(cached["oracle_weights"]),
            "oracle_annealed": float(cached["oracle_annealed"]),
            "oracle_starts": int(cached["oracle_starts"]),
            "seconds": float(cached.get("seconds", float("nan"))),
        }, weights

    hit = UPPER_BOUNDS_CACHE.load(key, read)
    if hit is not None:
        return hit
    t0 = time.perf_counter()
    simplex = None
    if belief.mode == "unnormalized":
        simplex = _cached_bounds(Belief(belief.hypotheses, mode="normalized"), ground_truth)[1]
    ub, weights = upper_bounds_and_weights(belief, ground_truth, normalized_weights=simplex)
    out = {
        "best_single": float(ub["best_single"]),
        "oracle_weights": float(ub["oracle_weights"]),
        "oracle_annealed": float(ub["oracle_annealed"]),
        "oracle_starts": int(ub["oracle_starts"]),
        "seconds": time.perf_counter() - t0,
    }
    # the weights round-trip through JSON exactly (repr of a float64)
    UPPER_BOUNDS_CACHE.save_json(key, {**out, "weights": [float(x) for x in weights]})
    return out, weights


def single_threaded_blas() -> contextlib.AbstractContextManager[Any]:
    """Limit BLAS/OpenMP to one thread while a run computes.

    Reductions in multi-threaded BLAS may sum in a different order depending
    on the thread count, which changes results in the last bits. With one
    thread everywhere, a run gives bit-identical numbers whether it runs
    alone, in a process pool or on a Ray worker (Ray sets its own thread
    counts).
    """
    return threadpool_limits(limits=1)


def run_loop(
    config: RunConfig,
    resolved: dict[str, Any],
    inputs: Inputs,
    out: Path | None,
    probe: Probe,
    *,
    quiet: bool = True,
    on_touch: Callable[[TouchRecord], None] | None = None,
    upper: dict[str, float] | None = None,
) -> LoopResult:
    """Explore with ``probe`` and (if ``out``) write the run's folder.

    A probe other than the ideal one is wrapped in :class:`LineCastingProbe`,
    so every touch's line is also cast by the ideal probe: ``touches.csv``
    then has the ideal outcome and contact voxel on the same line and their
    distance, and the summary a ``discrepancy`` block.

    ``touches.csv``, plots and pictures are written first and ``summary.json``
    last, each atomically, so a folder with a summary holds a finished run.
    """
    belief0 = Belief(inputs.hypotheses, mode=config.weights)
    options = {
        "bins": config.bins,
        "score": config.score,
        "step_size": config.step_size,
        "update": config.update,
        "floor": table_floor(inputs),
    }
    strategy = make_run_strategy(config.strategy, **options)
    fallback = make_run_strategy(RandomStrategy.name, **options)
    label = f"[{config.probe} {config.strategy}]"
    curve: list[float] = []
    lines: list[LineCall] = []
    line_caster: LineCastingProbe | None = None
    if probe.name != ProbeKind.IDEAL:
        line_caster = (
            probe
            if isinstance(probe, LineCastingProbe)
            else LineCastingProbe(probe, IdealProbe(inputs.ground_truth))
        )
        probe = line_caster

    # the projected shapes the film strip shows (only with pictures: one bool grid a column)
    shown = set(plots.strip_touches(int(config.touches))) if config.plots and out else set()
    strip: dict[int, NDArray[np.bool_]] = {0: belief0.projected()} if shown else {}

    so_far: list[Exploration] = []  # the exploration as of the last finished touch

    def _on_touch(record: TouchRecord, _exploration: Exploration | None = None) -> None:
        curve.append(float(record.jaccard))
        if _exploration is not None:
            so_far[:] = [_exploration]
        if record.touch in shown and _exploration is not None:
            strip[record.touch] = _exploration.belief.projected().copy()
        if line_caster is not None:
            lines.append(line_caster.calls[-1])
            line_caster.calls.clear()
        say(
            quiet,
            f"{label} touch {record.touch}: {record.outcome} jaccard {record.jaccard:.3f}"
            f" ({record.select_s + record.probe_s + record.update_s:.2f} s)",
        )
        if out is not None:
            write_progress(out, resolved, jaccard=list(curve))
        if on_touch is not None:
            on_touch(record)

    scorer = SurfaceScorer.of(inputs.obj.mesh, inputs.grid)
    provenance = versions()  # before the run: the sources it ran with
    t0 = time.perf_counter()
    try:
        exploration = explore(
            belief0,
            inputs.ground_truth,
            probe,
            strategy,
            touches=int(config.touches),
            seed=int(config.seed),
            step_size=float(config.step_size),
            max_retries=int(config.max_retries),
            update=config.update,
            evidence_step=float(config.evidence_step),
            warp=float(config.warp),
            warp_cap=float(config.warp_cap),
            hidden=inputs.hidden,
            exhausted=config.exhausted,
            surface=scorer,
            fallback=fallback,
            on_touch=_on_touch,
        )
    except BaseException as exc:  # an error or Ctrl-C: keep the touches that were made
        if out is not None and so_far:
            keep_touches_so_far(out, resolved, so_far[0], len(curve), lines, inputs.grid, exc)
        raise
    explore_s = time.perf_counter() - t0
    t1 = time.perf_counter()
    if upper is None:
        upper = cached_upper_bounds(belief0, inputs.ground_truth) if config.bounds else {}
    upper = dict(upper)
    upper_compute_s = upper.pop("seconds", None)
    upper_s = time.perf_counter() - t1

    records = list(exploration.records)
    timings = {
        "prepare_s": inputs.info.get("prepare_s"),
        **inputs.info.get("prepare_info", {}),
        "explore_s": explore_s,
        "select_s": float(sum(r.select_s for r in records)),
        "probe_s": float(sum(r.probe_s for r in records)),
        "update_s": float(sum(r.update_s for r in records)),
        "metrics_s": float(exploration.metrics_s),
        "upper_bounds_s": upper_s,
        # what computing the bounds took when they were computed (this run, a sweep's
        # set-up or an earlier run: upper_bounds_s is then a cache read)
        "upper_bounds_compute_s": upper_compute_s,
    }
    summary: dict[str, Any] = {
        "config": resolved,
        "versions": provenance,
        "seed": int(config.seed),
        "jaccard": [float(j) for j in exploration.jaccard],
        "jaccard_hidden": [None if np.isnan(j) else float(j) for j in exploration.jaccard_hidden],
        "global_entropy": [float(h) for h in exploration.global_entropy],
        "chamfer_mm": [float(c) if np.isfinite(c) else None for c in exploration.chamfer_mm],
        "fscore": [float(f) for f in exploration.fscore],
        "fscore_threshold_mm": scorer.threshold_m * 1000.0,
        "upper_bounds": upper,
        "outcomes": {str(k): int(v) for k, v in exploration.outcomes.items()},
        "n_touches": len(records),
        "repeats": [int(r.repeat) for r in records],
        "effective_hypotheses": [effective_hypotheses(w) for w in exploration.weights_history],
        "weights_moved": [int(r.weights_moved > 0) for r in records],
        "nothing_to_learn": exploration.nothing_to_learn,
        "stopped_before": exploration.stopped_before,
        "conflicts": int(exploration.truth.conflicts),
        "retries": int(sum(r.retries for r in records)),
        "final_weights": np.asarray(exploration.belief.weights, dtype=float).tolist(),
        "timings": timings,
        "grid": inputs.grid.to_dict(),
        "object": inputs.info.get("object"),
        "hypotheses": inputs.info.get("hypotheses"),
        "table": inputs.info.get("table"),
    }
    line_rows = comparison_rows(records, lines, [], inputs.grid) if lines else []
    if line_rows:
        summary["discrepancy"] = discrepancy_stats(line_rows)
    dec = decomposition_info(probe)
    if dec is not None:
        summary["decomposition"] = dec
        summary["physical"] = physical_info(probe)
    if out is not None:
        t2 = time.perf_counter()
        write_run_files(out, config, inputs, belief0, exploration, line_rows, strip)
        timings["write_s"] = time.perf_counter() - t2  # touches, observations, weights, pictures
        write_summary(out, summary)
        clear_progress(out)
    return LoopResult(resolved, exploration, belief0, summary, lines)


def keep_touches_so_far(
    out: Path,
    resolved: dict[str, Any],
    exploration: Exploration,
    n_touches: int,
    lines: list[LineCall],
    grid: Grid,
    exc: BaseException,
) -> None:
    """Write the first ``n_touches`` touches of a run that stopped (``exc``: an error or
    Ctrl-C) as ``touches.csv``, ``observations.npz`` and ``weights.npz``, and say in
    ``progress.json`` after which touch and why; no ``summary.json``, so the folder stays
    an unfinished run that a run with the same config computes again. Never raises: what
    stopped the run is what the caller reports."""
    records = list(exploration.records[:n_touches])
    if isinstance(exc, KeyboardInterrupt):
        reason = "terminated (SIGTERM)" if isinstance(exc, Terminated) else "interrupted"
    else:
        reason = f"{type(exc).__name__}: {exc}".splitlines()[0] if str(exc) else type(exc).__name__
    try:
        rows = comparison_rows(records, lines[:n_touches], [], grid) if lines else []
        same_line = same_line_columns(rows) if len(rows) == len(records) and rows else None
        write_touches_csv(out / TOUCHES, records, same_line)
        write_observations(out / OBSERVATIONS, records)
        atomic_save_npz(
            out / "weights.npz",
            weights=np.asarray(exploration.weights_history[: n_touches + 1], dtype=np.float64),
        )
        jaccard = [float(r.jaccard) for r in records]  # after each touch, as while it ran
        write_progress(out, resolved, jaccard=jaccard, stopped_after_touch=n_touches,
                       stopped_by=reason)  # fmt: skip
    except Exception:  # noqa: BLE001 - the run's own error is the one to report
        pass


def write_run_files(
    out: Path,
    config: RunConfig,
    inputs: Inputs,
    belief0: Belief,
    exploration: Exploration,
    line_rows: list[dict[str, Any]] | None = None,
    strip: dict[int, NDArray[np.bool_]] | None = None,
) -> None:
    """``touches.csv``, ``weights.npz`` and (unless ``config.plots`` is off) the pictures;
    ``strip``: the projected shapes of the film strip ``shape_touches.png`` (touch -> shape)."""
    out.mkdir(parents=True, exist_ok=True)
    same_line = same_line_columns(line_rows) if line_rows else None
    write_touches_csv(out / TOUCHES, exploration.records, same_line)
    write_observations(out / OBSERVATIONS, exploration.records)
    if exploration.weights_history:
        # weights after each touch, row 0 = initial (N = number of hypotheses)
        atomic_save_npz(
            out / "weights.npz", weights=np.asarray(exploration.weights_history, dtype=np.float64)
        )
    if not config.plots:
        return
    name = inputs.obj.name
    plots.jaccard_plot(
        out / "jaccard.png",
        {config.probe: exploration.jaccard},
        title=f"{name}: {config.strategy}, {config.weights}, step {config.step_size:g}",
    )
    plots.shape_pictures(
        out / "shape_touch0.png",
        inputs.ground_truth,
        belief0.combined(),
        belief0.projected(),
        title=f"{name}, touch 0",
    )
    contact, path = truth_voxels(exploration.truth, inputs.grid)
    plots.shape_pictures(
        out / "shape_final.png",
        inputs.ground_truth,
        exploration.belief.combined(),
        exploration.belief.projected(),
        contact_voxels=contact,
        path_voxels=path,
        title=f"{name}, after {len(exploration.records)} touches ({config.probe})",
    )
    if strip:
        records = exploration.records
        plots.touch_strip(
            out / "shape_touches.png",
            inputs.ground_truth,
            strip,
            exploration.jaccard,
            lines={r.touch: strip_line(r) for r in records},
            notes={
                r.touch: plots.strip_note(r.outcome, r.effective_hypotheses, r.repeat)
                for r in records
            },
            title=f"{name}: the projected shape after each touch ({config.probe} "
            f"{config.strategy}, seed {config.seed})",
        )


def strip_line(record: TouchRecord) -> tuple[list[int], list[int] | None, bool]:
    """A film strip column's line: ``(start, end, contact)``, ``end`` the contact voxel or,
    for a touch without one, the last voxel its path observed empty (``None``: none)."""
    if record.contact_voxel is not None:
        return list(record.start), list(record.contact_voxel), True
    obs = record.observation
    path = None if obs is None else np.asarray(obs.path_voxels).reshape(-1, 3)
    end = None if path is None or path.shape[0] == 0 else [int(v) for v in path[-1]]
    return list(record.start), end, False


def table_floor(inputs: Inputs) -> float:
    """The table plane's height in the grid's continuous voxel z coordinate.

    The table is z = 0 in the table frame; the object frame is the table frame
    moved by the rest pose (a translation for every object here; with a
    rotation the floor is not a plane of constant voxel z and ``-inf`` is
    returned: no floor).
    """
    pose = np.asarray(inputs.obj.rest_pose, dtype=float)
    if not np.allclose(pose[:3, :3], np.eye(3)):
        return float("-inf")
    z_object = -float(pose[2, 3])
    return float(inputs.grid.to_voxel_coords(np.array([[0.0, 0.0, z_object]]))[0, 2])


def truth_voxels(truth: PartialTruth, grid: Grid) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Observed-occupied and observed-empty voxel indices (M, 3) of a partial truth."""
    idx = np.asarray(truth.indices, dtype=np.int64)
    val = np.asarray(truth.values)
    return grid.unflat(idx[val >= 0.5]).reshape(-1, 3), grid.unflat(idx[val < 0.5]).reshape(-1, 3)


def run_experiment(
    config: RunConfig,
    out: str | Path | None = None,
    *,
    force: bool = False,
    quiet: bool = True,
    resolver: Resolver | None = None,
) -> RunResult:
    """One run (``tactile-glances run``). Skips a finished run with the same config.
    ``resolver``: ``Resolver(config)`` when the caller already made it (its object and
    hypothesis file are then not read again)."""
    if resolver is None or resolver.config != config:
        resolver = Resolver(config)
    resolved = dict(resolver.resolved(), command="run")
    out_path = Path(out) if out is not None else None
    if out_path is not None and claim_folder(out_path, resolved, force=force):
        return RunResult("skipped", out_path, read_summary(out_path))
    held = holding(out_path) if out_path is not None else contextlib.nullcontext()
    with held, single_threaded_blas():
        inputs = resolver.inputs()
        snap = out_path / "snapshots" if (out_path is not None and config.snapshots) else None
        film = out_path / VIDEO if (out_path is not None and config.video) else None
        with make_probe(config, inputs, snapshot_dir=snap, video_path=film) as probe:
            loop = run_loop(config, resolved, inputs, out_path, probe, quiet=quiet)
    return RunResult("done", out_path, loop.summary, loop)
