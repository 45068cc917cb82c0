"""The experiment runner behind ``run``, ``compare`` and ``sweep``.

One run: object -> ground truth + hypotheses (generated, cached, or from a
file) -> belief -> exploration with one probe and one strategy -> results
folder (see :mod:`core.results`). ``compare`` runs the ideal and the physical
probe from the same inputs and seed, each updating its own belief, and casts
every physical touch's line with the ideal probe too so that contact
discrepancies are measured on the same line.

The physical probe lives in ``sim`` and is imported inside
:func:`make_probe` only, so importing this module never imports mujoco.
"""

from __future__ import annotations

import dataclasses
import hashlib
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from core.errors import ConfigError
from core.grid import Grid

PROBES = ("ideal", "physical")
WEIGHT_MODES = ("normalized", "unnormalized")
OBJECT_MODES = ("fixed", "free")
FINGERTIPS = ("arm", "floating")
DEFAULT_STRATEGY = "variance"


def strategy_names() -> tuple[str, ...]:
    """The target strategies (``core.strategies.STRATEGIES``)."""
    try:
        from core.strategies import STRATEGIES

        return tuple(STRATEGIES)
    except ImportError:  # pragma: no cover - before core.strategies exists
        return ("random", "variance", "entropy", "global-entropy", "expected-global-entropy")


# ---------------------------------------------------------------------- config
@dataclass
class RunConfig:
    """Every option of one run. Lengths in metres, angles in radians.

    ``hypotheses_seed`` seeds the hypothesis generator (default: ``seed``);
    ``seed`` also seeds the exploration (``random`` strategy draws).
    ``snapshots`` and ``plots`` change which files are written, not numbers.
    """

    object: str | None = None
    mesh: str | None = None
    hypotheses: str | None = None
    probe: str = "ideal"
    strategy: str = DEFAULT_STRATEGY
    touches: int = 10
    step_size: float = 1.0
    weights: str = "normalized"
    object_mode: str = "fixed"
    fingertip: str = "arm"
    tip_radius: float = 0.005
    track_object: bool = False
    n: int = 100
    resolution: int = 40
    seed: int = 0
    hypotheses_seed: int | None = None
    max_retries: int = 3
    force_threshold: float = 0.5
    coacd_threshold: float = 0.05
    coacd_max_hulls: int = -1
    coacd_timeout: float = 120.0
    base_distance: float = 0.5
    base_yaw: float = 0.0
    snapshots: bool = False
    plots: bool = True

    # -------------------------------------------------------------- checks
    def validate(self) -> RunConfig:
        """Raise :class:`ConfigError` naming the first bad option; return self."""
        if (self.object is None) == (self.mesh is None):
            raise ConfigError("give exactly one of --object NAME or --mesh PATH")
        _choice("probe", self.probe, PROBES)
        _choice("strategy", self.strategy, strategy_names())
        _choice("weights", self.weights, WEIGHT_MODES)
        _choice("object-mode", self.object_mode, OBJECT_MODES)
        _choice("fingertip", self.fingertip, FINGERTIPS)
        if int(self.touches) < 0:
            raise ConfigError(f"--touches must be >= 0, got {self.touches}")
        if not 0.0 < float(self.step_size) <= 1.0:
            raise ConfigError(f"--step-size must be in (0, 1], got {self.step_size}")
        if not 0.0 < float(self.tip_radius) < 0.1:
            raise ConfigError(f"--tip-radius must be in (0, 0.1) metres, got {self.tip_radius}")
        if int(self.n) < 1:
            raise ConfigError(f"--n must be >= 1 hypotheses, got {self.n}")
        if int(self.resolution) < 8:
            raise ConfigError(f"--resolution must be >= 8 voxels, got {self.resolution}")
        if int(self.max_retries) < 0:
            raise ConfigError(f"--max-retries must be >= 0, got {self.max_retries}")
        if not float(self.force_threshold) > 0:
            raise ConfigError(f"--force-threshold must be > 0 N, got {self.force_threshold}")
        if not 0.0 < float(self.coacd_threshold) <= 1.0:
            raise ConfigError(f"--coacd-threshold must be in (0, 1], got {self.coacd_threshold}")
        if not float(self.coacd_timeout) > 0:
            raise ConfigError(f"--coacd-timeout must be > 0 s, got {self.coacd_timeout}")
        if not 0.1 <= float(self.base_distance) <= 2.0:
            raise ConfigError(
                f"--base-distance must be in [0.1, 2] metres, got {self.base_distance}"
            )
        if int(self.seed) < 0:
            raise ConfigError(f"--seed must be >= 0, got {self.seed}")
        return self

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> RunConfig:
        names = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in names})

    def replace(self, **changes: Any) -> RunConfig:
        return dataclasses.replace(self, **changes)

    @property
    def effective_hypotheses_seed(self) -> int:
        return int(self.seed if self.hypotheses_seed is None else self.hypotheses_seed)

    @property
    def label(self) -> str:
        """Short human-readable name of the run."""
        name = self.object or Path(str(self.mesh)).stem
        return (
            f"{name}_{self.strategy}_d{self.step_size:g}_{self.weights}_{self.probe}_s{self.seed}"
        )


def _choice(option: str, value: Any, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise ConfigError(f"--{option}: unknown value {value!r}; choose from {', '.join(choices)}")


def config_from_args(args: Any) -> RunConfig:
    """A :class:`RunConfig` from an argparse namespace (missing options keep defaults)."""
    values = {}
    for f in dataclasses.fields(RunConfig):
        if hasattr(args, f.name):
            values[f.name] = getattr(args, f.name)
    return RunConfig(**values)


# ---------------------------------------------------------------------- inputs
@dataclass
class Inputs:
    """What a run starts from, shared by the two loops of ``compare``.

    Attributes:
        obj: The ground-truth object (``core.objects.ObjectMesh``).
        grid: The run's voxel grid.
        ground_truth: (R,R,R) bool.
        hypotheses: (N,R,R,R) float32 in [0, 1].
        info: JSON-ready description (object, hypotheses source, seconds).
    """

    obj: Any
    grid: Grid
    ground_truth: NDArray[np.bool_]
    hypotheses: NDArray[np.float32]
    view: Any = None
    info: dict[str, Any] = field(default_factory=dict)


def _file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


class Resolver:
    """Resolves a config's object and hypotheses file (kept for the run itself)."""

    def __init__(self, config: RunConfig) -> None:
        from core.objects import resolve_object

        self.config = config.validate()
        self.obj = resolve_object(object=config.object, mesh=config.mesh)
        self.hypothesis_set: Any = None
        self.hypotheses_sha256: str | None = None
        if config.hypotheses is not None:
            from core.hypotheses import load_hypotheses

            path = Path(config.hypotheses)
            if not path.is_file():
                raise ConfigError(f"--hypotheses {path}: no such file (expected an .npz)")
            self.hypothesis_set = load_hypotheses(path)
            self.hypotheses_sha256 = _file_sha256(path)

    def resolved(self) -> dict[str, Any]:
        """Every option, resolved: absolute paths, content hashes, the actual N and R."""
        c = self.config
        d = c.to_dict()
        d["object"] = self.obj.name
        if c.mesh is not None:
            d["mesh"] = str(Path(c.mesh).resolve())
        d["object_sha256"] = self.obj.sha256
        d["hypotheses_seed"] = c.effective_hypotheses_seed
        d["step_size"] = float(c.step_size)
        d["tip_radius"] = float(c.tip_radius)
        if self.hypothesis_set is not None:
            h = np.asarray(self.hypothesis_set.hypotheses)
            d["hypotheses"] = str(Path(c.hypotheses).resolve())
            d["hypotheses_sha256"] = self.hypotheses_sha256
            d["n"] = int(h.shape[0])
            d["resolution"] = int(h.shape[1])
            d["hypotheses_seed"] = None
        else:
            d["hypotheses_sha256"] = None
        return d

    def inputs(self) -> Inputs:
        """Ground truth and hypotheses on the run's grid (generator results are cached)."""
        c = self.config
        t0 = time.perf_counter()
        if self.hypothesis_set is None:
            from core.hypotheses import prepare

            prep = prepare(
                self.obj, resolution=int(c.resolution), n=int(c.n), seed=c.effective_hypotheses_seed
            )
            grid, gt, hyps, view = prep.grid, prep.ground_truth, prep.hypotheses, prep.view
            source = "generated"
            extra = {"cache_key": getattr(prep, "key", None)}
            prepare_info = {
                "prepare_cache_hit": bool(getattr(prep, "cache_hit", False)),
                "prepare_stages_s": dict(getattr(prep, "timings", {}) or {}),
            }
        else:
            from core.voxelize import ground_truth_voxels

            hs = self.hypothesis_set
            grid = hs.grid
            hyps = np.asarray(hs.hypotheses, dtype=np.float32)
            gt = ground_truth_voxels(self.obj.mesh, grid)
            view = None
            source = "file"
            extra = {}
            prepare_info = {}
        seconds = time.perf_counter() - t0
        info = {
            "object": {
                "name": self.obj.name,
                "category": getattr(self.obj, "category", None),
                "source": getattr(self.obj, "source", None),
                "sha256": self.obj.sha256,
                "extents_m": np.asarray(self.obj.mesh.extents, dtype=float).tolist(),
                "ground_truth_voxels": int(np.count_nonzero(gt)),
            },
            "hypotheses": {
                "source": source,
                "path": self.config.hypotheses,
                "n": int(hyps.shape[0]),
                "seed": None if source == "file" else c.effective_hypotheses_seed,
                **extra,
            },
            "prepare_s": seconds,
            "prepare_info": prepare_info,
        }
        return Inputs(self.obj, grid, np.asarray(gt, dtype=bool), hyps, view, info)


# ---------------------------------------------------------------------- probes
def make_probe(config: RunConfig, inputs: Inputs, snapshot_dir: Path | None = None) -> Any:
    """The run's probe: ``IdealProbe`` on the ground truth, or ``sim``'s ``PhysicalProbe``."""
    if config.probe == "ideal":
        from core.probe import IdealProbe

        return IdealProbe(inputs.ground_truth)
    from sim.probe import PhysicalProbe  # lazy: the only place core reaches into sim

    kwargs: dict[str, Any] = {
        "fingertip": config.fingertip,
        "object_mode": config.object_mode,
        "tip_radius": float(config.tip_radius),
        "track_object": bool(config.track_object),
        "force_threshold": float(config.force_threshold),
        "base_distance": float(config.base_distance),
        "base_yaw": float(config.base_yaw),
        "coacd": {
            "threshold": float(config.coacd_threshold),
            "max_convex_hull": int(config.coacd_max_hulls),
            "timeout_s": float(config.coacd_timeout),
        },
    }
    if snapshot_dir is not None:
        kwargs["snapshot_dir"] = snapshot_dir
    return PhysicalProbe(inputs.obj, inputs.grid, **kwargs)


class LineCastingProbe:
    """A probe that also casts every touch's line with the ideal probe.

    ``touch`` returns the wrapped probe's observation unchanged; the ideal
    probe's observation of the same ``(target, approach, start)`` is kept in
    :attr:`calls` so contact discrepancies are measured on the same line.
    """

    def __init__(self, probe: Any, ideal: Any) -> None:
        self.probe = probe
        self.ideal = ideal
        self.name = probe.name
        self.calls: list[tuple[NDArray, NDArray, NDArray, Any, Any]] = []

    def touch(self, target: NDArray, approach: NDArray, start: NDArray) -> Any:
        obs = self.probe.touch(target, approach, start)
        ref = self.ideal.touch(target, approach, start)
        self.calls.append((np.array(target), np.array(approach), np.array(start), obs, ref))
        return obs

    def __getattr__(self, name: str) -> Any:  # decomposition, close(), ...
        return getattr(self.probe, name)


def _decomposition_info(probe: Any) -> dict[str, Any] | None:
    dec = getattr(probe, "decomposition", None)
    if dec is None:
        return None
    info: dict[str, Any] = {}
    for key in ("fallback", "reason", "seconds", "cache_hit", "params"):
        if hasattr(dec, key):
            info[key] = getattr(dec, key)
    parts = getattr(dec, "parts", None)
    if parts is not None:
        try:
            info["n_parts"] = len(parts)
        except TypeError:
            pass
    return info


def _close(probe: Any) -> None:
    close = getattr(probe, "close", None)
    if callable(close):
        try:
            close()
        except Exception:  # noqa: BLE001 - closing must not mask results
            pass


# ---------------------------------------------------------------------- one loop
@dataclass
class LoopResult:
    """One exploration with its inputs and the summary written for it."""

    config: dict[str, Any]
    exploration: Any
    initial_belief: Any
    summary: dict[str, Any]
    #: physical probe: per touch, the final line and both observations (see LineCastingProbe)
    lines: list[tuple[NDArray, NDArray, NDArray, Any, Any]] = field(default_factory=list)


def _say(quiet: bool, msg: str) -> None:
    if not quiet:
        print(msg, file=sys.stderr, flush=True)


def _upper_bounds(belief: Any, gt: NDArray[np.bool_]) -> dict[str, float]:
    """``core.metrics.upper_bounds``, cached on disk by (hypotheses, ground truth, mode).

    The oracle-weights bound optimises the weights against the full ground
    truth (seconds at N = 100, R = 40); every run of a sweep on the same
    object and weight mode shares it.
    """
    import json

    from core.io import atomic_write_json, cache_dir, content_key
    from core.metrics import upper_bounds

    key = content_key(
        "upper_bounds-v2",  # v2: oracle never below the best single hypothesis
        np.ascontiguousarray(belief.hypotheses),
        np.ascontiguousarray(gt, dtype=bool),
        str(belief.mode),
    )
    path = cache_dir() / "upper_bounds" / f"{key}.json"
    try:
        cached = json.loads(path.read_text())
        return {
            "best_single": float(cached["best_single"]),
            "oracle_weights": float(cached["oracle_weights"]),
        }
    except (OSError, ValueError, KeyError, TypeError):
        pass
    ub = upper_bounds(belief, gt)
    out = {"best_single": float(ub["best_single"]), "oracle_weights": float(ub["oracle_weights"])}
    atomic_write_json(path, out)
    return out


def run_loop(
    config: RunConfig,
    resolved: dict[str, Any],
    inputs: Inputs,
    out: Path | None,
    probe: Any,
    quiet: bool = True,
    on_touch: Callable[[Any], None] | None = None,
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
    from core.belief import Belief
    from core.explore import explore
    from core.probe import IdealProbe
    from core.results import clear_progress, versions, write_progress, write_summary
    from core.strategies import make_strategy

    belief0 = Belief(inputs.hypotheses, mode=config.weights)
    strategy = make_strategy(config.strategy)
    label = f"[{config.probe} {config.strategy}]"
    curve: list[float] = []
    lines: list[tuple[NDArray, NDArray, NDArray, Any, Any]] = []
    if getattr(probe, "name", "") != "ideal" and not isinstance(probe, LineCastingProbe):
        probe = LineCastingProbe(probe, IdealProbe(inputs.ground_truth))

    def _on_touch(record: Any, _exploration: Any = None) -> None:
        curve.append(float(record.jaccard))
        if isinstance(probe, LineCastingProbe):
            lines.append(probe.calls[-1])
            probe.calls.clear()
        _say(
            quiet,
            f"{label} touch {record.touch}: {record.outcome} jaccard {record.jaccard:.3f}"
            f" ({record.select_s + record.probe_s + record.update_s:.2f} s)",
        )
        if out is not None:
            write_progress(out, resolved, jaccard=list(curve))
        if on_touch is not None:
            on_touch(record)

    t0 = time.perf_counter()
    exploration = explore(
        belief0,
        inputs.ground_truth,
        probe,
        strategy,
        touches=int(config.touches),
        seed=int(config.seed),
        step_size=float(config.step_size),
        max_retries=int(config.max_retries),
        on_touch=_on_touch,
    )
    explore_s = time.perf_counter() - t0
    t1 = time.perf_counter()
    if upper is None:
        upper = _upper_bounds(belief0, inputs.ground_truth)
    upper_s = time.perf_counter() - t1

    records = list(exploration.records)
    timings = {
        "prepare_s": inputs.info.get("prepare_s"),
        **inputs.info.get("prepare_info", {}),
        "explore_s": explore_s,
        "select_s": float(sum(r.select_s for r in records)),
        "probe_s": float(sum(r.probe_s for r in records)),
        "update_s": float(sum(r.update_s for r in records)),
        "upper_bounds_s": upper_s,
    }
    outcomes = {str(k): int(v) for k, v in dict(exploration.outcomes).items()}
    summary: dict[str, Any] = {
        "config": resolved,
        "versions": versions(),
        "seed": int(config.seed),
        "jaccard": [float(j) for j in exploration.jaccard],
        "global_entropy": [float(h) for h in exploration.global_entropy],
        "upper_bounds": upper,
        "outcomes": outcomes,
        "n_touches": len(records),
        "conflicts": int(getattr(exploration.truth, "conflicts", 0)),
        "retries": int(sum(int(getattr(r, "retries", 0) or 0) for r in records)),
        "final_weights": np.asarray(exploration.belief.weights, dtype=float).tolist(),
        "timings": timings,
        "grid": inputs.grid.to_dict(),
        "object": inputs.info.get("object"),
        "hypotheses": inputs.info.get("hypotheses"),
    }
    line_rows = comparison_rows(records, lines, [], inputs.grid) if lines else []
    if line_rows:
        summary["discrepancy"] = discrepancy_stats(line_rows)
    dec = _decomposition_info(probe)
    if dec is not None:
        summary["decomposition"] = dec
    if out is not None:
        write_run_files(out, config, inputs, belief0, exploration, line_rows)
        write_summary(out, summary)
        clear_progress(out)
    return LoopResult(resolved, exploration, belief0, summary, lines)


def write_run_files(
    out: Path,
    config: RunConfig,
    inputs: Inputs,
    belief0: Any,
    exploration: Any,
    line_rows: list[dict[str, Any]] | None = None,
) -> None:
    """``touches.csv`` and (unless ``config.plots`` is False) the PNG plots and pictures."""
    from core.results import TOUCHES, write_touches_csv

    out.mkdir(parents=True, exist_ok=True)
    same_line = None
    if line_rows:
        same_line = [
            {
                "ideal_outcome_same_line": r["outcome_ideal_same_line"],
                "ideal_contact_voxel_same_line": r["contact_voxel_ideal_same_line"],
                "contact_distance_voxels": r["distance_voxels"],
            }
            for r in line_rows
        ]
    write_touches_csv(out / TOUCHES, exploration.records, same_line)
    history = getattr(exploration, "weights_history", None)
    if history:
        from core.io import atomic_save_npz

        # weights after each touch, row 0 = initial (N = number of hypotheses)
        atomic_save_npz(out / "weights.npz", weights=np.asarray(history, dtype=np.float64))
    if not config.plots:
        return
    from core import plots

    plots.jaccard_plot(
        out / "jaccard.png",
        {config.probe: exploration.jaccard},
        title=f"{inputs.obj.name}: {config.strategy}, {config.weights}, step {config.step_size:g}",
    )
    plots.shape_pictures(
        out / "shape_touch0.png",
        inputs.ground_truth,
        belief0.combined(),
        belief0.projected(),
        title=f"{inputs.obj.name}, touch 0",
    )
    contact, path = _truth_voxels(exploration.truth, inputs.grid)
    plots.shape_pictures(
        out / "shape_final.png",
        inputs.ground_truth,
        exploration.belief.combined(),
        exploration.belief.projected(),
        contact_voxels=contact,
        path_voxels=path,
        title=f"{inputs.obj.name}, after {len(exploration.records)} touches ({config.probe})",
    )


def _truth_voxels(truth: Any, grid: Grid) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    idx = np.asarray(truth.indices, dtype=np.int64)
    val = np.asarray(truth.values)
    return grid.unflat(idx[val >= 0.5]).reshape(-1, 3), grid.unflat(idx[val < 0.5]).reshape(-1, 3)


# ---------------------------------------------------------------------- run
def single_threaded_blas() -> Any:
    """Limit BLAS/OpenMP to one thread while a run computes.

    Reductions in multi-threaded BLAS may sum in a different order depending
    on the thread count, which changes results in the last bits. With one
    thread everywhere, a run gives bit-identical numbers whether it runs
    alone, in a process pool or on a Ray worker (Ray sets its own thread
    counts). Uses threadpoolctl; a no-op if it is missing.
    """
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover
        import contextlib

        return contextlib.nullcontext()
    # threadpoolctl limits only libraries already loaded: load every BLAS first
    import scipy.linalg  # noqa: F401
    import scipy.optimize  # noqa: F401

    return threadpool_limits(limits=1)


@dataclass
class RunResult:
    """``status`` is ``"done"`` (computed now) or ``"skipped"`` (already finished)."""

    status: str
    out: Path | None
    summary: dict[str, Any]
    loop: LoopResult | None = None


def run_experiment(
    config: RunConfig,
    out: str | Path | None = None,
    force: bool = False,
    quiet: bool = True,
) -> RunResult:
    """One run (``tactile-glances run``). Skips a finished run with the same config."""
    from core.results import claim_folder, read_summary

    resolver = Resolver(config)
    resolved = dict(resolver.resolved(), command="run")
    out_path = Path(out) if out is not None else None
    if out_path is not None and claim_folder(out_path, resolved, force=force):
        return RunResult("skipped", out_path, read_summary(out_path))
    with single_threaded_blas():
        inputs = resolver.inputs()
        snap = out_path / "snapshots" if (out_path is not None and config.snapshots) else None
        probe = make_probe(config, inputs, snapshot_dir=snap)
        try:
            loop = run_loop(config, resolved, inputs, out_path, probe, quiet=quiet)
        finally:
            _close(probe)
    return RunResult("done", out_path, loop.summary, loop)


# ---------------------------------------------------------------------- compare
COMPARISON_COLUMNS: tuple[str, ...] = (
    "touch",
    "outcome_physical",
    "outcome_ideal_same_line",
    "contact_voxel_physical",
    "contact_voxel_ideal_same_line",
    "distance_voxels",
    "distance_mm",
    "neighbour",
    "jaccard_ideal",
    "jaccard_physical",
    "target",
    "approach",
    "start",
    "contact_point",
    "contact_point_to_ideal_voxel_mm",
)


def comparison_rows(
    phys_records: list[Any],
    lines: list[tuple[NDArray, NDArray, NDArray, Any, Any]],
    ideal_jaccard: list[float],
    grid: Grid,
) -> list[dict[str, Any]]:
    """Per physical touch: both probes' contact voxels on the physical line and the two Jaccards.

    ``lines[i]`` is the last (successful or final) line cast for touch ``i``;
    ``ideal_jaccard[t]`` is the ideal loop's Jaccard after touch ``t``.
    """
    rows = []
    for rec, (target, approach, start, obs, ref) in zip(phys_records, lines, strict=True):
        t = int(rec.touch)
        cp, ci = obs.contact_voxel, ref.contact_voxel
        dist_vox = dist_mm = neighbour = None
        if cp is not None and ci is not None:
            diff = np.asarray(cp, dtype=float) - np.asarray(ci, dtype=float)
            dist_vox = float(np.linalg.norm(diff))
            dist_mm = dist_vox * grid.pitch * 1000.0
            neighbour = bool(np.max(np.abs(diff)) <= 1)
        point = (obs.extras or {}).get("contact_point")
        point_mm = None
        if point is not None and ci is not None:
            centre = grid.indices_to_points(np.asarray(ci))
            point_mm = float(np.linalg.norm(np.asarray(point, dtype=float) - centre) * 1000.0)
        rows.append(
            {
                "touch": t,
                "outcome_physical": str(obs.outcome),
                "outcome_ideal_same_line": str(ref.outcome),
                "contact_voxel_physical": cp,
                "contact_voxel_ideal_same_line": ci,
                "distance_voxels": dist_vox,
                "distance_mm": dist_mm,
                "neighbour": neighbour,
                "jaccard_ideal": ideal_jaccard[t] if t < len(ideal_jaccard) else None,
                "jaccard_physical": float(rec.jaccard),
                "target": target,
                "approach": approach,
                "start": start,
                "contact_point": point,
                "contact_point_to_ideal_voxel_mm": point_mm,
            }
        )
    return rows


def discrepancy_stats(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Summary of the per-touch contact discrepancies (touches where both made contact)."""
    d = np.array([r["distance_voxels"] for r in rows if r["distance_voxels"] is not None])
    same_outcome = sum(r["outcome_physical"] == r["outcome_ideal_same_line"] for r in rows)
    out: dict[str, Any] = {
        "touches": len(rows),
        "both_contact": int(d.size),
        "same_outcome": int(same_outcome),
    }
    if d.size:
        out.update(
            {
                "equal_voxel": int(np.count_nonzero(d == 0)),
                "within_26_neighbourhood": int(sum(1 for r in rows if r["neighbour"] is True)),
                "fraction_within_26_neighbourhood": float(
                    sum(1 for r in rows if r["neighbour"] is True) / d.size
                ),
                "mean_voxels": float(d.mean()),
                "median_voxels": float(np.median(d)),
                "max_voxels": float(d.max()),
            }
        )
    return out


def compare_experiment(
    config: RunConfig,
    out: str | Path,
    force: bool = False,
    quiet: bool = True,
) -> RunResult:
    """Ideal and physical probe on the same object, hypotheses and seed (``compare``).

    Writes ``out/ideal/`` and ``out/physical/`` (each a complete run folder),
    ``out/comparison.csv`` (:data:`COMPARISON_COLUMNS`), ``out/jaccard.png``,
    ``out/discrepancy.png`` and, last, ``out/summary.json``.
    """
    from core.results import claim_folder, read_summary

    out = Path(out)
    resolver = Resolver(config.replace(probe="physical"))
    resolved = resolver.resolved()
    resolved["command"] = "compare"
    resolved["probe"] = "ideal+physical"
    if claim_folder(out, resolved, force=force):
        return RunResult("skipped", out, read_summary(out))
    ideal_res = dict(resolved, command="run", probe="ideal")
    phys_res = dict(resolved, command="run", probe="physical")
    # the sub-folders must not hold other runs either
    for sub, res in (("ideal", ideal_res), ("physical", phys_res)):
        claim_folder(out / sub, res, force=True)

    with single_threaded_blas():
        return _compare(config, out, resolved, resolver, quiet)


def _compare(
    config: RunConfig, out: Path, resolved: dict[str, Any], resolver: Resolver, quiet: bool
) -> RunResult:
    from core.io import atomic_write_json
    from core.probe import IdealProbe
    from core.results import versions, write_csv

    ideal_cfg = config.replace(probe="ideal")
    phys_cfg = config.replace(probe="physical")
    ideal_res = dict(resolved, command="run", probe="ideal")
    phys_res = dict(resolved, command="run", probe="physical")
    inputs = resolver.inputs()
    t0 = time.perf_counter()
    upper = _upper_bounds(_belief(inputs, config), inputs.ground_truth)
    upper_s = time.perf_counter() - t0

    ideal_loop = run_loop(
        ideal_cfg,
        ideal_res,
        inputs,
        out / "ideal",
        IdealProbe(inputs.ground_truth),
        quiet,
        None,
        upper,
    )
    snap = out / "physical" / "snapshots" if config.snapshots else None
    physical = make_probe(phys_cfg, inputs, snapshot_dir=snap)
    try:
        phys_loop = run_loop(
            phys_cfg, phys_res, inputs, out / "physical", physical, quiet, None, upper
        )
    finally:
        _close(physical)
    lines = phys_loop.lines

    ideal_j = list(ideal_loop.summary["jaccard"])
    rows = comparison_rows(list(phys_loop.exploration.records), lines, ideal_j, inputs.grid)
    write_csv(out / "comparison.csv", rows, COMPARISON_COLUMNS)
    stats = discrepancy_stats(rows)
    if config.plots:
        from core import plots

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


def _belief(inputs: Inputs, config: RunConfig) -> Any:
    from core.belief import Belief

    return Belief(inputs.hypotheses, mode=config.weights)
