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

from core.grid import Grid
from core.hypotheses.generator import GENERATOR_VERSION, PARAMS, generate_hypotheses
from core.io import DiskCache, content_key
from core.objects import ObjectMesh
from core.view import VIEW_VERSION, Camera, DepthView, default_camera, render_depth_view
from core.voxelize import ground_truth_voxels

#: ``cache_dir()/prepared/<first 32 characters of the key>.npz``
PREPARED_CACHE = DiskCache("prepared", ".npz", key_length=32)


@dataclass
class Prepared:
    """Everything a run needs before the first touch.

    Attributes:
        grid: Grid.fit(mesh bounds, resolution, span) in the mesh's own frame.
        ground_truth: (R, R, R) bool.
        view: The depth view the hypotheses were conditioned on.
        hypotheses: (N, R, R, R) float32.
        seconds: Wall time of this call (computing, or loading from the cache).
        cache_hit: Whether it came from the on-disk cache.
        timings: Seconds per stage when computed (ground_truth, view, hypotheses).
        key: The cache key.
    """

    grid: Grid
    ground_truth: NDArray[np.bool_]
    view: DepthView
    hypotheses: NDArray[np.float32]
    seconds: float
    cache_hit: bool = False
    timings: dict[str, float] = field(default_factory=dict)
    key: str = ""


def _reader(grid: Grid, key: str) -> Callable[[Path], Prepared]:
    """Reads a cache entry of ``key`` on ``grid`` (``seconds`` is set by the caller)."""

    def read(path: Path) -> Prepared:
        with np.load(path, allow_pickle=False) as d:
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
            )

    return read


def prepare(
    obj: ObjectMesh,
    resolution: int = 40,
    n: int = 100,
    seed: int = 0,
    *,
    camera: Camera | None = None,
    span: int | None = None,
    use_cache: bool = True,
) -> Prepared:
    """Grid, ground truth, depth view and hypotheses for an :class:`core.objects.ObjectMesh`.

    Cached under ``core.io.cache_dir()/prepared/`` keyed by the mesh content
    (``obj.sha256``), the grid, the camera, the generator version and parameters,
    ``n`` and ``seed``. ``span`` (voxels spanned by the largest extent) defaults to
    ``round(0.8 * resolution)``: 32 for the default 40, a 4-voxel margin.
    ``camera`` defaults to :func:`core.view.default_camera` of the mesh bounds.
    An unreadable cache entry is recomputed, never fatal.
    """
    t0 = time.perf_counter()
    span = int(round(0.8 * resolution)) if span is None else int(span)
    grid = Grid.fit(obj.mesh.bounds, resolution=resolution, span=span)
    cam = camera if camera is not None else default_camera(obj.mesh.bounds)
    key = content_key(
        "prepare",
        GENERATOR_VERSION,
        VIEW_VERSION,
        PARAMS,
        obj.sha256,
        grid.to_dict(),
        cam.to_dict(),
        int(n),
        int(seed),
    )
    if use_cache:
        out = PREPARED_CACHE.load(key, _reader(grid, key))
        if out is not None:
            out.seconds = time.perf_counter() - t0
            return out
    timings: dict[str, float] = {}
    t = time.perf_counter()
    gt = ground_truth_voxels(obj.mesh, grid)
    timings["ground_truth"] = time.perf_counter() - t
    t = time.perf_counter()
    view = render_depth_view(obj.mesh, grid, cam)
    timings["view"] = time.perf_counter() - t
    t = time.perf_counter()
    hyps = generate_hypotheses(view, grid, n=n, seed=seed)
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
            timings=np.array(json.dumps(timings)),
        )
    return Prepared(grid, gt, view, hyps, time.perf_counter() - t0, False, timings, key)
