"""Grids of runs: objects x strategies x step sizes x weight modes x probes x seeds.

Layout of a sweep folder ``DIR``::

    DIR/sweep.json          the grid and the shared options (written first)
    DIR/runs/<label>_<key>/ one complete run folder per grid point
    DIR/runs.csv            index: one row per grid point, in grid order

Each run's folder is named by its label and :func:`run_key`, a hash of its
config, and is skipped when its ``summary.json`` already holds the same
config. Runs are deterministic given their seed, so a sweep stopped at any
moment and started again ends with the same files (timing columns aside) as
one that never stopped: finished folders are kept, unfinished ones are
recomputed from scratch.

Backends: a local process pool (``workers`` processes, ``spawn`` start
method), or Ray (``ray="auto"`` joins a running cluster, ``"local"`` starts a
local instance, anything else is a cluster address), installed with the
``ray`` extra. On a cluster of several machines ``DIR`` (and, to share
prepared hypotheses and decompositions, ``$TACTILE_GLANCES_CACHE``) must be
on a file system every node sees; the workers get the driver's
``TACTILE_GLANCES_CACHE`` and ``MUJOCO_GL``.

Before the runs, each object's inputs (grid, ground truth, view, hypotheses)
and, for physical runs, its coacd decomposition are built once per distinct
set-up (in the pool), so no two workers build the same object's at once; the
runs then find them in the cache. A run that raises is recorded in ``runs.csv`` (``status`` ``failed`` and its
``error``) without stopping the others, and is retried when the sweep is
started again. Every run limits BLAS to one thread, so results are
bit-identical across backends and worker counts.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tqdm import tqdm

from core.choices import PriorKind, ProbeKind
from core.errors import ConfigError, ResultsError
from core.experiments.cluster import check_ray_address
from core.experiments.config import DEFAULTS, RunConfig
from core.experiments.folders import (  # the file names: where they were, too
    RUNS_CSV,
    SWEEP_JSON,
    check_sweep_root,
    holding,
    read_sweep_json,
)
from core.experiments.results import (
    COMPATIBLE_DEFAULTS,
    LEGACY_VALUES,
    NON_RESULT_KEYS,
    PHYSICAL_ONLY_KEYS,
    config_diff,
    read_csv,
    read_summary,
    versions,
    write_csv,
)
from core.experiments.sweep_spec import SweepSpec, bound_modes, prebuild_keys
from core.experiments.sweep_workers import prebuild_task, row_from_summary, run_indexed, run_one
from core.io import atomic_write_json, cache_dir, content_key, json_default
from core.objects import resolve_object
from core.prior.learned import shipped_model_sha256

#: Columns of ``runs.csv``; ``seconds`` is wall time (differs between identical sweeps).
RUNS_COLUMNS: tuple[str, ...] = (
    "index",
    "object",
    "strategy",
    "step_size",
    "weights",
    "probe",
    "seed",
    "touches",
    "status",
    "jaccard_0",
    "jaccard_final",
    "improvement",
    "best_single",
    "oracle_weights",
    "contacts",
    "folder",
    "key",
    "seconds",
    "error",
    "update",
    "score",
    "repeats",
    "prior",
)

#: Options of a grid point that vary across the sweep.
GRID_KEYS = (
    "object", "prior", "strategy", "score", "step_size", "weights", "update", "probe", "seed",
)  # fmt: skip


def run_key(config: RunConfig) -> str:
    """A short stable hash of the options that change a run's numbers."""
    d = {
        k: v
        for k, v in _key_dict(config).items()
        if k not in NON_RESULT_KEYS
        and not (k in COMPATIBLE_DEFAULTS and v == DEFAULTS[k])
        and not (k in LEGACY_VALUES and v == LEGACY_VALUES[k])
        and not (k in PHYSICAL_ONLY_KEYS and config.probe != ProbeKind.PHYSICAL)
    }
    if config.prior == PriorKind.LEARNED and not config.hypotheses:
        d["prior_model_sha256"] = shipped_model_sha256()  # another model: other runs
    return content_key(d)[:12]


def _key_dict(config: RunConfig) -> dict[str, Any]:
    d = config.to_dict()
    if d.get("mesh"):
        d["mesh"] = str(Path(d["mesh"]).resolve())
    d["step_size"] = float(d["step_size"])
    d["tip_radius"] = float(d["tip_radius"])
    d["hypotheses_seed"] = config.effective_hypotheses_seed
    if d.get("hypotheses"):
        d["hypotheses"] = str(Path(d["hypotheses"]).resolve())
    return d


def run_folder(root: Path, config: RunConfig) -> Path:
    return Path(root) / "runs" / f"{config.label}_{run_key(config)}"


def is_finished(folder: Path, config: RunConfig, object_sha256: str | None = None) -> bool:
    """``folder/summary.json`` exists and holds ``config`` (compared on the options given,
    and on the object's mesh content when ``object_sha256`` is given)."""
    path = folder / "summary.json"
    if not path.is_file():
        return False
    try:
        summary = json.loads(path.read_text())
        existing = summary.get("config", {})
    except (OSError, ValueError, AttributeError):
        return False
    if not isinstance(existing, dict) or (config.bounds and not summary.get("upper_bounds")):
        return False  # not a run's (the run refuses it), or run with --no-bounds: done again
    want = _key_dict(config)
    if config.mesh is not None:
        want.pop("object")  # resolved to the mesh's name
    if config.hypotheses is not None:
        for k in ("n", "resolution", "hypotheses_seed"):  # taken from the file
            want.pop(k)
    if object_sha256 is not None:
        want["object_sha256"] = object_sha256
    # keys it lacks are left out: config_diff fills the compatible ones with their defaults
    mine = {k: existing[k] for k in want if k in existing}
    return existing.get("command", "run") == "run" and not config_diff(mine, want)


# ---------------------------------------------------------------------- driver
@dataclass
class SweepResult:
    """``rows`` are ``runs.csv``; ``failed`` counts runs that raised (retried on restart)."""

    root: Path
    rows: list[dict[str, Any]]
    computed: int
    skipped: int
    failed: int = 0


class _Index:
    """``runs.csv`` of a sweep: each config's folder and key computed once, the file
    rewritten at most every :data:`INDEX_INTERVAL_S` seconds while runs finish (and
    always at the end), so the driver's cost per finished run does not grow with the
    size of the sweep."""

    def __init__(self, root: Path, configs: list[RunConfig]) -> None:
        self.root = root
        self.configs = configs
        self.folders = [run_folder(root, c) for c in configs]
        self.keys = [f.name.rsplit("_", 1)[-1] for f in self.folders]
        self.written = 0.0

    def write(self, done: dict[int, dict[str, Any]], *, force: bool = True) -> None:
        now = time.monotonic()
        if not force and now - self.written < INDEX_INTERVAL_S:
            return
        _write_index(self.root, self.configs, done, self.folders, self.keys)
        self.written = now


#: seconds between rewrites of runs.csv while a sweep runs
INDEX_INTERVAL_S = 5.0


def _write_index(
    root: Path,
    configs: list[RunConfig],
    done: dict[int, dict[str, Any]],
    folders: list[Path] | None = None,
    keys: list[str] | None = None,
) -> None:
    rows = []
    for i, c in enumerate(configs):
        folder = run_folder(root, c) if folders is None else folders[i]
        row: dict[str, Any] = {
            "index": i,
            "object": c.object_name,
            "strategy": c.strategy,
            "step_size": c.step_size,
            "weights": c.weights,
            "update": c.update,
            "score": c.score,
            "prior": c.prior,
            "probe": c.probe,
            "seed": c.seed,
            "touches": c.touches,
            "status": "pending",
            "folder": str(folder.relative_to(root)),
            "key": run_key(c) if keys is None else keys[i],
        }
        if i in done:
            row.update(done[i])
            row["status"] = "failed" if done[i].get("status") == "failed" else "finished"
        rows.append(row)
    write_csv(root / RUNS_CSV, rows, RUNS_COLUMNS)


def check_sweep_folder(root: str | Path, spec: SweepSpec) -> None:
    """Raise :class:`ResultsError` unless ``root`` may receive this sweep: not a file, not a
    run or compare folder, and no sweep of another grid in it (nothing is written)."""
    root = Path(root)
    check_sweep_root(root)  # not a file, a run's folder or another's runs.csv
    _check_sweep_json(root, spec, write=False)


def _check_sweep_json(root: Path, spec: SweepSpec, *, write: bool = True) -> None:
    path = root / SWEEP_JSON
    grid = {"spec": _normalise_spec(spec)}
    if path.is_file():
        existing = read_sweep_json(path, root)
        probes = {str(p) for p in existing.get("spec", {}).get("probes", [])}
        probes |= {str(p) for p in grid["spec"].get("probes", [])}
        diff = config_diff(
            existing.get("spec", {}).get("base", {}),
            grid["spec"]["base"],
            physical="physical" in probes,
        )
        old_spec = dict(existing.get("spec", {}))
        old_spec.setdefault("scores", ["target"])  # sweeps from before --score used that rule
        old_spec.setdefault("priors", ["generator"])  # and from before --prior, the generator
        diff += [k for k in grid["spec"] if k != "base" and old_spec.get(k) != grid["spec"][k]]
        if diff:
            raise ResultsError(
                f"{root} holds a sweep with a different grid ({', '.join(diff)}); "
                "choose another --out or remove it"
            )
        return
    if write:
        atomic_write_json(path, {**grid, "versions": versions()})


def _normalise_spec(spec: SweepSpec) -> dict[str, Any]:
    d = spec.to_dict()
    d["step_sizes"] = [float(s) for s in d["step_sizes"]]
    d["meshes"] = [str(Path(m).resolve()) for m in d["meshes"]]
    return json.loads(json.dumps(d, default=json_default))


def default_workers() -> int:
    return max(1, min(2, os.cpu_count() or 1))


def run_sweep(
    spec: SweepSpec,
    out: str | Path,
    workers: int | None = None,
    ray: str | None = None,
    progress: bool = True,
) -> SweepResult:
    """Run every grid point not finished yet; write ``sweep.json``, run folders, ``runs.csv``."""
    root = Path(out)
    if workers is not None and int(workers) < 1:
        raise ConfigError(f"--workers must be >= 1, got {workers}")
    configs = spec.configs()
    # resolve objects up front so a bad name fails before anything starts
    sha: dict[tuple[str | None, str | None], str] = {}
    for c in configs:
        if (c.object, c.mesh) not in sha:
            sha[(c.object, c.mesh)] = resolve_object(object=c.object, mesh=c.mesh).sha256
    check_sweep_folder(root, spec)
    with holding(root):
        return _sweep(root, spec, configs, sha, workers, ray, progress)


def _sweep(
    root: Path,
    spec: SweepSpec,
    configs: list[RunConfig],
    sha: dict[tuple[str | None, str | None], str],
    workers: int | None,
    ray: str | None,
    progress: bool,
) -> SweepResult:
    _check_sweep_json(root, spec)

    done: dict[int, dict[str, Any]] = {}
    pending: list[int] = []
    index = _Index(root, configs)
    for i, c in enumerate(configs):
        folder = index.folders[i]
        # a run of a since-changed mesh is not finished: the worker then refuses
        # to overwrite its folder (ResultsError naming it and object_sha256)
        if is_finished(folder, c, sha[(c.object, c.mesh)]):
            done[i] = row_from_summary(read_summary(folder), "finished", None)
            done[i]["seconds"] = read_summary(folder).get("timings", {}).get("explore_s")
        else:
            pending.append(i)
    skipped = len(done)
    index.write(done)
    # inputs, decompositions and bounds first, once per object (on Ray: as tasks, first)
    todo = [configs[i] for i in pending]
    tasks = [(c.to_dict(), bound_modes(c, todo)) for c in prebuild_keys(todo)]
    n_workers = workers or default_workers()
    # one process pool for the builds and the runs (each worker imports the project once)
    pool = (
        mp.get_context("spawn").Pool(processes=n_workers)
        if pending and ray is None and n_workers > 1
        else None
    )
    try:
        if pending and ray is None:
            if pool is None:
                for task in tasks:
                    prebuild_task(task)
            else:
                pool.map(prebuild_task, tasks, chunksize=1)
        return _sweep_runs(root, configs, pending, done, skipped, index, workers, ray, tasks,
                           progress, pool)  # fmt: skip
    finally:
        if pool is not None:
            # on Ctrl-C or an error: stop the workers at once (finished run folders are
            # complete, unfinished ones are redone on restart)
            pool.terminate()
            pool.join()


def _sweep_runs(
    root: Path,
    configs: list[RunConfig],
    pending: list[int],
    done: dict[int, dict[str, Any]],
    skipped: int,
    index: _Index,
    workers: int | None,
    ray: str | None,
    tasks: list[tuple[dict[str, Any], tuple[str, ...]]],
    progress: bool,
    pool: Any,
) -> SweepResult:
    bar = tqdm(
        total=len(configs),
        initial=skipped,
        desc="sweep",
        unit="run",
        file=sys.stderr,
        disable=not progress,
        dynamic_ncols=True,
    )
    try:
        if pending:
            if ray is not None:
                _run_ray(root, configs, pending, done, ray, workers, bar, index, tasks)
            else:
                _run_pool(root, configs, pending, done, workers or default_workers(), bar, index,
                          pool)  # fmt: skip
    finally:
        bar.close()
        index.write(done)
    failed = sum(1 for r in done.values() if r.get("status") == "failed")
    return SweepResult(root, read_csv(root / RUNS_CSV), len(pending) - failed, skipped, failed)


def _finish(
    root: Path, configs: list[RunConfig], done: dict, i: int, row: dict, bar: Any,
    index: _Index | None = None,
) -> None:  # fmt: skip
    done[i] = row
    if index is None:
        _write_index(root, configs, done)
    else:
        index.write(done, force=False)
    if row.get("status") == "failed":
        bar.write(f"run failed: {configs[i].label}: {row['error']}", file=sys.stderr)
    else:
        bar.set_postfix_str(
            f"{configs[i].label} J {row['jaccard_0']:.3f}->{row['jaccard_final']:.3f}"
        )
    bar.update(1)


def _run_pool(
    root: Path,
    configs: list[RunConfig],
    pending: list[int],
    done: dict[int, dict[str, Any]],
    workers: int,
    bar: Any,
    index: _Index | None = None,
    pool: Any = None,
) -> None:
    folders = index.folders if index is not None else [run_folder(root, c) for c in configs]
    if workers <= 1:
        for i in pending:
            row = run_one(configs[i].to_dict(), str(folders[i]))
            _finish(root, configs, done, i, row, bar, index)
        return
    tasks = [(i, configs[i].to_dict(), str(folders[i])) for i in pending]
    # A failed run is a row, not an exception; on Ctrl-C the ``with`` block
    # terminates the workers at once (finished run folders are complete,
    # unfinished ones are redone on restart).
    if pool is not None:  # the sweep's pool (its caller terminates it)
        for i, row in pool.imap_unordered(run_indexed, tasks):
            _finish(root, configs, done, i, row, bar, index)
        return
    with mp.get_context("spawn").Pool(processes=workers) as own:
        for i, row in own.imap_unordered(run_indexed, tasks):
            _finish(root, configs, done, i, row, bar, index)


def _run_ray(
    root: Path,
    configs: list[RunConfig],
    pending: list[int],
    done: dict[int, dict[str, Any]],
    address: str,
    workers: int | None,
    bar: Any,
    index: _Index | None = None,
    builds: list[tuple[dict[str, Any], tuple[str, ...]]] | None = None,
) -> None:
    """The pending runs as Ray tasks (one CPU each), after the ``builds`` (inputs,
    decompositions, bounds: :func:`prebuild_task`) have run as tasks. Each node's
    cache is ``$TACTILE_GLANCES_CACHE`` as the driver sets it (forwarded to the
    workers): on a shared filesystem every node reads what any built; on node-local
    disks a node builds what it lacks itself (same values, more time). A task whose
    worker dies is retried by Ray (``max_retries``); its run folder is rewritten
    from scratch, since only a finished run has a ``summary.json``."""
    try:
        import ray
    except ImportError as exc:
        raise ConfigError(
            "--ray needs Ray: pip install 'tactile-glances[ray]' (ray is not importable)"
        ) from exc
    env = {k: os.environ[k] for k in ("TACTILE_GLANCES_CACHE", "MUJOCO_GL") if k in os.environ}
    if env.get("TACTILE_GLANCES_CACHE"):  # as the driver resolves it, not a worker's cwd
        env["TACTILE_GLANCES_CACHE"] = str(cache_dir())
    started = False
    if not ray.is_initialized():
        check_ray_address(address)  # ray.init would retry an unreachable one for minutes
        kwargs: dict[str, Any] = {"runtime_env": {"env_vars": env}, "log_to_driver": False}
        try:
            if address == "local":
                # address "local": a new instance even where a cluster already runs here
                ray.init(address="local", num_cpus=workers or default_workers(), **kwargs)
            else:
                ray.init(address=address, **kwargs)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise ConfigError(
                f"--ray {address}: cannot connect to a Ray cluster ({first}); "
                "use --ray local to start one on this machine"
            ) from exc
        started = True
    try:
        if builds:
            prebuild_remote = ray.remote(num_cpus=1, max_retries=3)(prebuild_task)
            ray.get([prebuild_remote.remote(task) for task in builds])
        remote = ray.remote(num_cpus=1, max_retries=3)(run_one)
        refs = {
            remote.remote(configs[i].to_dict(), str(run_folder(root, configs[i]).resolve())): i
            for i in pending
        }
        remaining = list(refs)
        while remaining:
            ready, remaining = ray.wait(remaining, num_returns=1)
            for ref in ready:
                _finish(root, configs, done, refs[ref], ray.get(ref), bar, index)
    finally:
        if started:
            ray.shutdown()
