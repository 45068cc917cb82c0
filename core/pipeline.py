"""The cached pipeline before the first touch: mesh -> grid, ground truth, depth view, hypotheses.

:func:`prepare` and :class:`Prepared` (this module is not named ``core.prepare``:
a submodule of that name would shadow the function ``core.prepare`` that
``from core import prepare`` documents).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from core.errors import ConfigError
from core.grid import Grid
from core.hypotheses.generator import GENERATOR_VERSION, PARAMS, generate_hypotheses
from core.io import DiskCache, content_key
from core.objects import TINY_WARNING_M, ObjectMesh
from core.prior.learned import LearnedPrior, load_learned, resample
from core.view import (
    VIEW_VERSION,
    Camera,
    DepthView,
    aimed_camera,
    capture,
    survey_camera,
    view_bounds,
    voxelise_shot,
)
from core.voxelize import ground_truth_voxels, volume_outside

#: ``cache_dir()/prepared/<first 32 characters of the key>.npz``
PREPARED_CACHE = DiskCache("prepared", ".npz", key_length=32)


@dataclass
class Prepared:
    """Everything a run needs before the first touch.

    Attributes:
        grid: Fitted to what the camera saw (:func:`core.view.view_bounds`), mesh frame.
        ground_truth: (R, R, R) bool.
        view: The depth view the hypotheses were conditioned on.
        hypotheses: (N, R, R, R) float32.
        seconds: Wall time of this call (computing, or loading from the cache).
        cache_hit: Whether it came from the on-disk cache.
        timings: Seconds per stage when computed (ground_truth, view, hypotheses).
        key: The cache key.
        volume_outside: Fraction of the ground truth's volume outside the grid
            (``None`` if it could not be computed).
    """

    grid: Grid
    ground_truth: NDArray[np.bool_]
    view: DepthView
    hypotheses: NDArray[np.float32]
    seconds: float
    cache_hit: bool = False
    timings: dict[str, float] = field(default_factory=dict)
    key: str = ""
    volume_outside: float | None = None


def _reader(key: str) -> Callable[[Path], Prepared]:
    """Reads a cache entry of ``key`` (``seconds`` is set by the caller)."""

    def read(path: Path) -> Prepared:
        with np.load(path, allow_pickle=False) as d:
            grid = Grid.from_dict(json.loads(str(d["grid"])))
            outside = float(d["volume_outside"])
            view = DepthView(
                Camera.from_dict(json.loads(str(d["camera"]))),
                d["depth"],
                d["points"],
                d["view_occupied"],
                d["view_free"],
                d["pixels"],
            )
            return Prepared(
                grid,
                d["ground_truth"],
                view,
                d["hypotheses"],
                0.0,
                True,
                json.loads(str(d["timings"])),
                key,
                None if np.isnan(outside) else outside,
            )

    return read


#: the run cameras (a small JSON each), keyed by the mesh content, rest pose and view version
CAMERA_CACHE = DiskCache("camera", ".json")


def run_camera(obj: ObjectMesh, *, use_cache: bool = True) -> Camera:
    """The camera of a run: aimed at what the fixed survey camera saw of ``obj`` in its rest pose.

    The survey shot (a ray cast of the whole mesh, ~30 ms for a YCB scan) runs once per mesh
    and pose: the camera is cached under ``core.io.cache_dir()/camera/`` (its floats written
    exactly), so a run whose inputs are cached casts no ray before its first touch.
    """
    pose = np.asarray(obj.rest_pose, dtype=float)
    key = content_key("run_camera", VIEW_VERSION, obj.sha256, pose)
    if use_cache:
        hit = CAMERA_CACHE.load(key, lambda path: Camera.from_dict(json.loads(path.read_text())))
        if hit is not None:
            return hit
    points = capture(obj.mesh, survey_camera(pose)).points
    if len(points) == 0:  # say where the object stands, not only that nothing was seen
        table = np.asarray(obj.mesh.vertices, dtype=float) @ pose[:3, :3].T + pose[:3, 3]
        lo, hi = table.min(axis=0), table.max(axis=0)
        where = ", ".join(f"{a} {x:.2f} to {y:.2f}" for a, x, y in zip("xyz", lo, hi, strict=True))
        size = float(np.max(hi - lo))
        if size < TINY_WARNING_M:  # at the origin but too small: moving it would not help
            raise ConfigError(
                f"{obj.name}: the survey camera saw nothing of it; it is {size * 1000:.3g} mm "
                f"across (under {TINY_WARNING_M * 1000:g} mm): meshes are read as metres, "
                "scale it to its real size"
            )
        raise ConfigError(
            f"{obj.name}: the survey camera saw nothing of it; it stands at {where} m on the "
            "table, and the camera looks at the table's origin (about a metre across): move "
            "the mesh near (0, 0)"
        )
    cam = aimed_camera(points, pose)
    if use_cache:
        CAMERA_CACHE.save_json(key, cam.to_dict())
    return cam


def view_and_truth(
    obj: ObjectMesh, camera: Camera, resolution: int, span: int
) -> tuple[Grid, DepthView, NDArray[np.bool_], float | None, dict[str, float]]:
    """The grid fitted to what ``camera`` sees, the depth view, the ground truth on that grid,
    the fraction of the volume outside it, and seconds per stage (view, ground_truth).

    The grid and the view depend on the seen side only; the ground truth is the mesh
    voxelised on that grid (:func:`core.voxelize.ground_truth_voxels`).
    """
    timings: dict[str, float] = {}
    t = time.perf_counter()
    shot = capture(obj.mesh, camera)
    pose = np.asarray(obj.rest_pose, dtype=float)
    grid = Grid.fit(view_bounds(shot, pose), resolution=resolution, span=span)
    view = voxelise_shot(shot, grid)
    timings["view"] = time.perf_counter() - t
    t = time.perf_counter()
    gt = ground_truth_voxels(obj.mesh, grid)
    outside = volume_outside(obj.mesh, grid)
    timings["ground_truth"] = time.perf_counter() - t
    return grid, view, gt, outside, timings


def learned_on_grid(
    model: LearnedPrior,
    obj: ObjectMesh,
    camera: Camera,
    grid: Grid,
    view: DepthView,
    *,
    n: int,
    seed: int,
) -> NDArray[np.float32]:
    """The learned prior's hypotheses for a run whose grid is not the model's R: the same
    camera's view on the grid the model completes (fitted to the view exactly as a run's,
    at the model's R and span), sampled there, resampled onto ``grid``
    (:func:`core.prior.learned.resample`), and the run's own view imposed (1 on its
    seen-occupied voxels, 0 on its seen-free ones)."""
    r = int(model.resolution)
    shot = capture(obj.mesh, camera)
    pose = np.asarray(obj.rest_pose, dtype=float)
    native = Grid.fit(view_bounds(shot, pose), resolution=r, span=int(round(0.8 * r)))
    hyps = resample(model.sample(voxelise_shot(shot, native), native, n=n, seed=seed), native, grid)
    hyps[:, view.view_occupied] = 1.0
    hyps[:, view.view_free] = 0.0
    return hyps


def prepare(
    obj: ObjectMesh,
    resolution: int = 40,
    n: int = 100,
    seed: int = 0,
    *,
    camera: Camera | None = None,
    span: int | None = None,
    use_cache: bool = True,
    prior: str = "generator",
    model: LearnedPrior | None = None,
) -> Prepared:
    """Grid, ground truth, depth view and hypotheses for an :class:`core.objects.ObjectMesh`.

    Only what the camera sees places the camera and the grid: a fixed wide
    survey camera in the table frame (:func:`core.view.survey_camera`) finds the
    object, the view camera is aimed at what it saw (:func:`core.view.aimed_camera`,
    unless ``camera`` is given) and the grid is fitted to the view
    (:func:`core.view.view_bounds`), so a hidden back never changes the grid,
    the view or the hypotheses. ``span`` (voxels spanned by the largest extent)
    defaults to ``round(0.8 * resolution)``: 32 for the default 40.
    Cached under ``core.io.cache_dir()/prepared/`` keyed by the mesh content
    (``obj.sha256``), its rest pose, the camera, resolution and span, the view
    and generator versions and parameters, ``n`` and ``seed``. An unreadable
    cache entry is recomputed, never fatal.

    ``prior="learned"`` samples the hypotheses from the learned network
    (:mod:`core.prior.learned`; ``model``, default the shipped one) instead of the
    generator; its cache key holds the model's sha256 in place of the generator's
    version and parameters.
    """
    t0 = time.perf_counter()
    span = int(round(0.8 * resolution)) if span is None else int(span)
    pose = np.asarray(obj.rest_pose, dtype=float)
    # a fixed survey view finds the object; the camera is aimed from it
    cam = run_camera(obj, use_cache=use_cache) if camera is None else camera
    if prior not in ("generator", "learned"):
        raise ConfigError(f"unknown prior {prior!r}; expected generator or learned")
    if prior == "learned" and model is None:
        model = load_learned()
    # generator keys as they always were; the learned prior's name its model
    source = (
        (GENERATOR_VERSION, VIEW_VERSION, PARAMS)
        if model is None
        else ("learned", model.sha256, VIEW_VERSION)
    )
    key = content_key(
        "prepare",
        *source,
        obj.sha256,
        pose,
        cam.to_dict(),
        int(resolution),
        span,
        int(n),
        int(seed),
    )
    if use_cache:
        out = PREPARED_CACHE.load(key, _reader(key))
        if out is not None:
            out.seconds = time.perf_counter() - t0
            return out
    grid, view, gt, outside, timings = view_and_truth(obj, cam, resolution, span)
    t = time.perf_counter()
    if model is None:
        hyps = generate_hypotheses(view, grid, n=n, seed=seed)
    elif grid.shape == (model.resolution,) * 3:
        hyps = model.sample(view, grid, n=n, seed=seed)
    else:
        hyps = learned_on_grid(model, obj, cam, grid, view, n=n, seed=seed)
    timings["hypotheses"] = time.perf_counter() - t
    if use_cache:
        PREPARED_CACHE.save_npz(
            key,
            ground_truth=gt,
            hypotheses=hyps,
            depth=view.depth,
            points=view.points,
            view_occupied=view.view_occupied,
            view_free=view.view_free,
            pixels=view.pixels,
            camera=np.array(json.dumps(cam.to_dict())),
            grid=np.array(json.dumps(grid.to_dict())),
            volume_outside=np.array(np.nan if outside is None else outside),
            timings=np.array(json.dumps(timings)),
        )
    return Prepared(grid, gt, view, hyps, time.perf_counter() - t0, False, timings, key, outside)
