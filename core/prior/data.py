"""Training pairs for the learned prior, made only through the project's own view pipeline.

A pair is what a run's prior sees and what it should have predicted: the
occupied and free voxels of one depth view on the view-fitted grid
(:func:`core.pipeline.view_and_truth`, the same camera as a run:
:func:`core.pipeline.run_camera`) and the ground-truth voxels of that grid. The
network never sees anything a run would not.

Sources (:func:`dataset_items`):

* ``urdf:NNN`` - pybullet's procedural ``random_urdfs`` (1,000 unions of convex
  parts, in the ``pybullet`` package; read as files, pybullet is never
  imported). The parts are concatenated; the voxeliser's crossing count makes
  their union solid. Scaled by the URDFs' own 0.015.
* ``ycb:NAME`` - the training models of :mod:`core.prior.split`, in their trained
  views only.

A view is (stable pose index, yaw in degrees) about the table's vertical: the
``pose``-th most probable stable pose of the mesh (trimesh's
``compute_stable_poses``; 0 keeps a YCB scan in the pose runs use). Pairs are
stored bit-packed in shards of :data:`SHARD_SIZE` under
``cache_dir()/prior_data/<data hash>/``, written atomically, so
``tactile-glances prior data`` can stop and resume anywhere and run in parallel.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from core.errors import ConfigError
from core.io import CACHE_READ_ERRORS, atomic_save_npz, atomic_write_json, cache_dir, content_key
from core.objects import ObjectMesh, load_ycb
from core.pipeline import run_camera, view_and_truth
from core.prior.split import PriorSplit
from core.view import VIEW_VERSION

DATA_VERSION = 1
SHARD_SIZE = 64
URDF_SCALE = 0.015
URDF_COUNT = 1000
PYBULLET_EXTRA = "pip install 'tactile-glances[train]'"


@dataclass(frozen=True)
class DataItem:
    """One (object, view) pair to make.

    Attributes:
        source: ``urdf:NNN`` or ``ycb:NAME``.
        pose: Stable-pose index (0: most probable).
        yaw: Turn about the table's vertical, degrees.
        role: ``train`` or ``val``.
    """

    source: str
    pose: int
    yaw: float
    role: str = "train"

    @property
    def label(self) -> str:
        return f"{self.source}@{self.pose},{self.yaw:g}"


@dataclass(frozen=True)
class DataSpec:
    """What the data set holds (the ``[data]`` table of ``docs/prior.toml``).

    Attributes:
        resolution: Grid voxels per axis (R).
        urdf_views: Views per procedural object.
        urdf_val: The last this many procedural objects are validation, not training.
        urdf_count: How many of the 1,000 procedural objects to use.
        ycb: Whether the split's training models (trained views) are included.
        seed: Seed of the procedural objects' yaws and poses.
    """

    resolution: int = 40
    urdf_views: int = 3
    urdf_val: int = 50
    urdf_count: int = URDF_COUNT
    ycb: bool = True
    seed: int = 0

    @property
    def span(self) -> int:
        return int(round(0.8 * self.resolution))


def random_urdfs_folder() -> Path:
    """``pybullet_data``'s ``random_urdfs`` folder, found without importing pybullet.

    Raises:
        ConfigError: the ``pybullet`` package is not installed (names the extra).
    """
    from importlib.util import find_spec

    spec = find_spec("pybullet_data")
    if spec is None or not spec.submodule_search_locations:
        raise ConfigError(f"the procedural training objects need pybullet: {PYBULLET_EXTRA}")
    folder = Path(list(spec.submodule_search_locations)[0]) / "random_urdfs"
    if not folder.is_dir():
        raise ConfigError(f"{folder}: pybullet_data has no random_urdfs folder")
    return folder


def dataset_items(spec: DataSpec, split: PriorSplit) -> list[DataItem]:
    """Every pair of the data set, in a fixed order (deterministic in ``spec``)."""
    rng = np.random.default_rng(spec.seed)
    items: list[DataItem] = []
    count = min(int(spec.urdf_count), URDF_COUNT)
    for i in range(count):
        role = "val" if i >= count - int(spec.urdf_val) else "train"
        yaws = rng.uniform(0.0, 360.0, size=spec.urdf_views)
        for k in range(spec.urdf_views):
            items.append(DataItem(f"urdf:{i:03d}", k % 2, round(float(yaws[k]), 1), role))
    if spec.ycb:
        for name in split.training_models:
            for pose, yaw in split.trained_views(name):
                items.append(DataItem(f"ycb:{name}", pose, float(yaw)))
    return items


def data_hash(spec: DataSpec, items: list[DataItem]) -> str:
    """Content hash of the data set's definition (items, grid, view code version)."""
    return content_key(
        "prior-data",
        DATA_VERSION,
        VIEW_VERSION,
        spec.resolution,
        spec.span,
        [(it.source, it.pose, it.yaw, it.role) for it in items],
    )[:16]


def _source_mesh(source: str):
    """The mesh of ``urdf:NNN`` or ``ycb:NAME`` in its own (pose 0) frame."""
    import trimesh

    kind, _, name = source.partition(":")
    if kind == "ycb":
        return load_ycb(name).mesh.copy()
    if kind == "urdf":
        path = random_urdfs_folder() / name / f"{name}.obj"
        mesh = trimesh.load(path, force="mesh", process=True)
        mesh.apply_scale(URDF_SCALE)
        return mesh
    raise ConfigError(f"unknown data source {source!r}; expected urdf:NNN or ycb:NAME")


def stable_rotations(mesh) -> list[NDArray[np.float64]]:
    """The rotations (3, 3) of ``mesh``'s stable poses, most probable first (trimesh's
    ``compute_stable_poses`` on the convex hull)."""
    import trimesh

    poses, prob = trimesh.poses.compute_stable_poses(mesh.convex_hull)
    order = np.argsort(-np.asarray(prob), kind="stable")
    return [np.asarray(poses[int(i)])[:3, :3] for i in order]


def posed_object(
    mesh, pose: int, yaw: float, name: str, rotations: list[NDArray[np.float64]] | None = None
) -> ObjectMesh:
    """``mesh`` in its ``pose``-th most probable stable pose (0: as it is for a YCB scan,
    the most probable for others), turned ``yaw`` degrees about the vertical, on the table.
    ``rotations``: :func:`stable_rotations` of ``mesh``, if already known."""
    import trimesh

    mesh = mesh.copy()
    if pose > 0 or name.startswith("urdf:"):
        rots = stable_rotations(mesh) if rotations is None else rotations
        rotation = np.eye(4)
        rotation[:3, :3] = rots[min(pose, len(rots) - 1)]
        mesh.apply_transform(rotation)
    turn = trimesh.transformations.rotation_matrix(np.deg2rad(yaw), [0.0, 0.0, 1.0])
    mesh.apply_transform(turn)
    return ObjectMesh.from_trimesh(mesh, name=name)


def make_pair(
    item: DataItem,
    resolution: int = 40,
    mesh=None,
    rotations: list[NDArray[np.float64]] | None = None,
) -> tuple[NDArray[np.bool_], NDArray[np.bool_], NDArray[np.bool_]]:
    """(view_occupied, view_free, ground truth), each (R, R, R) bool, of one item
    (``mesh``, ``rotations``: the source's mesh and stable rotations, if already loaded)."""
    raw = _source_mesh(item.source) if mesh is None else mesh
    obj = posed_object(raw, item.pose, item.yaw, item.source, rotations)
    span = int(round(0.8 * resolution))
    _, view, truth, _, _ = view_and_truth(obj, run_camera(obj), resolution, span)
    return view.view_occupied, view.view_free, truth


def data_folder(digest: str) -> Path:
    return cache_dir() / "prior_data" / digest


def _shard_path(folder: Path, index: int) -> Path:
    return folder / f"shard_{index:05d}.npz"


def _make_shard(args: tuple[list[DataItem], int, str, int]) -> tuple[int, int, float]:
    """Make and store one shard; returns (index, pairs made, seconds). Runs in a worker."""
    items, resolution, folder, index = args
    t0 = time.perf_counter()
    occ, free, truth, ok = [], [], [], []
    current: tuple[str, object, list | None] = ("", None, None)  # source, mesh, rotations
    for item in items:
        try:
            if item.source != current[0]:
                raw = _source_mesh(item.source)
                current = (item.source, raw, None)
            if current[2] is None and (item.pose > 0 or item.source.startswith("urdf:")):
                current = (current[0], current[1], stable_rotations(current[1]))
            o, f, t = make_pair(item, resolution, current[1], current[2])
            good = bool(o.any()) and bool(t.any())
        except Exception:  # noqa: BLE001 - a degenerate source mesh is skipped, counted below
            o = f = t = np.zeros((resolution,) * 3, dtype=bool)
            good = False
        occ.append(np.packbits(o.reshape(-1)))
        free.append(np.packbits(f.reshape(-1)))
        truth.append(np.packbits(t.reshape(-1)))
        ok.append(good)
    atomic_save_npz(
        _shard_path(Path(folder), index),
        occupied=np.stack(occ),
        free=np.stack(free),
        truth=np.stack(truth),
        ok=np.asarray(ok),
        labels=np.asarray([it.label for it in items]),
        roles=np.asarray([it.role for it in items]),
    )
    return index, int(sum(ok)), time.perf_counter() - t0


def make_dataset(
    spec: DataSpec,
    split: PriorSplit,
    workers: int = 2,
    limit: int | None = None,
    progress: Callable[[str], None] | None = None,
) -> Path:
    """Make (or finish making) the data set; returns its folder.

    Shards already on disk are kept; the rest are made by ``workers`` processes.
    ``limit`` caps the number of items (a quick look, a test). A ``manifest.json``
    in the folder records the spec, the data hash and the item count.
    """
    items = dataset_items(spec, split)
    if limit is not None:
        items = items[: int(limit)]
    digest = data_hash(spec, items)
    folder = data_folder(digest)
    folder.mkdir(parents=True, exist_ok=True)
    atomic_write_json(
        folder / "manifest.json",
        {
            "data_version": DATA_VERSION,
            "data_hash": digest,
            "spec": spec.__dict__,
            "items": len(items),
            "shard_size": SHARD_SIZE,
            "split_seed": split.seed,
        },
    )
    chunks = [items[i : i + SHARD_SIZE] for i in range(0, len(items), SHARD_SIZE)]
    todo = [i for i in range(len(chunks)) if not _readable(_shard_path(folder, i))]
    say = progress or (lambda _m: None)
    say(f"{len(chunks) - len(todo)} of {len(chunks)} shards already made in {folder}")
    jobs = [(chunks[i], spec.resolution, str(folder), i) for i in todo]
    t0 = time.perf_counter()
    done = 0
    if workers <= 1:
        results: Iterator[tuple[int, int, float]] = map(_make_shard, jobs)
        for index, good, seconds in results:
            done += 1
            say(
                f"shard {index}: {good}/{len(chunks[index])} pairs in {seconds:.1f} s ({done}/{len(jobs)})"
            )
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            for index, good, seconds in pool.map(_make_shard, jobs):
                done += 1
                say(
                    f"shard {index}: {good}/{len(chunks[index])} pairs in {seconds:.1f} s "
                    f"({done}/{len(jobs)}, {time.perf_counter() - t0:.0f} s)"
                )
    return folder


def _readable(path: Path) -> bool:
    if not path.is_file():
        return False
    try:
        with np.load(path, allow_pickle=False) as d:
            return "truth" in d.files
    except CACHE_READ_ERRORS:
        return False


@dataclass
class PairSet:
    """Pairs in memory, bit-packed: ``occupied``, ``free``, ``truth`` (P, R^3 / 8) uint8."""

    occupied: NDArray[np.uint8]
    free: NDArray[np.uint8]
    truth: NDArray[np.uint8]
    labels: NDArray[np.str_]
    roles: NDArray[np.str_]
    resolution: int

    def __len__(self) -> int:
        return len(self.labels)

    def unpack(self, rows: NDArray[np.int64]) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """(inputs (B, 2, R, R, R): occupied, free; truth (B, R, R, R)) as float32."""
        r = self.resolution
        m = r**3
        occ = np.unpackbits(self.occupied[rows], axis=1, count=m).reshape(-1, r, r, r)
        free = np.unpackbits(self.free[rows], axis=1, count=m).reshape(-1, r, r, r)
        truth = np.unpackbits(self.truth[rows], axis=1, count=m).reshape(-1, r, r, r)
        return np.stack([occ, free], axis=1).astype(np.float32), truth.astype(np.float32)

    def select(self, role: str) -> PairSet:
        keep = self.roles == role
        return PairSet(
            self.occupied[keep],
            self.free[keep],
            self.truth[keep],
            self.labels[keep],
            self.roles[keep],
            self.resolution,
        )


def load_dataset(folder: str | os.PathLike) -> PairSet:
    """Every good pair of a data folder (degenerate items dropped).

    Raises:
        ConfigError: the folder has no manifest, or lacks a shard its manifest counts, or
            holds one that cannot be read (a data set stopped half made is never trained
            on as if it were whole: ``prior data`` finishes it).
    """
    folder = Path(folder)
    try:
        manifest = json.loads((folder / "manifest.json").read_text(encoding="utf-8"))
        shards = -(-int(manifest["items"]) // int(manifest["shard_size"]))
        resolution = int(manifest["spec"]["resolution"])
    except (OSError, json.JSONDecodeError, KeyError, TypeError, ValueError):
        raise ConfigError(
            f"{folder}: no prior data here (make it with `tactile-glances prior data`)"
        ) from None
    parts: dict[str, list[np.ndarray]] = {
        k: [] for k in ("occupied", "free", "truth", "labels", "roles")
    }
    missing: list[str] = []
    for index in range(shards):
        path = _shard_path(folder, index)
        try:
            with np.load(path, allow_pickle=False) as d:
                ok = np.asarray(d["ok"], dtype=bool)
                for k in parts:
                    parts[k].append(np.asarray(d[k])[ok])
        except CACHE_READ_ERRORS:
            missing.append(path.name)
    if missing:
        raise ConfigError(
            f"{folder}: the prior data is not all made: {shards - len(missing)} of {shards} "
            f"shards readable ({missing[0]} not); finish it with `tactile-glances prior data` "
            "and the same config"
        )
    if not parts["truth"]:
        raise ConfigError(f"{folder}: no readable shard of prior data")
    joined = {k: np.concatenate(v) for k, v in parts.items()}
    return PairSet(
        occupied=joined["occupied"],
        free=joined["free"],
        truth=joined["truth"],
        labels=joined["labels"],
        roles=joined["roles"],
        resolution=resolution,
    )
