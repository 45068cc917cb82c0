"""Shared pytest fixtures for the whole suite.

* ``MUJOCO_GL=egl`` is set before anything imports mujoco, so offscreen
  rendering works headless.
* An autouse session fixture points ``TACTILE_GLANCES_CACHE`` at a fresh
  temporary folder, so tests never read or write the user's cache and the
  cache starts empty every session (it is shared by all tests in the session,
  subprocesses included, since they inherit the environment).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import trimesh

os.environ.setdefault("MUJOCO_GL", "egl")

#: the project root (this file is tests/conftest.py)
ROOT = Path(__file__).resolve().parents[1]
#: real scanned YCB meshes, beside the project (``../shared/objects``), when present
SHARED_OBJECTS = ROOT.parent / "shared" / "objects"


@pytest.fixture(scope="session", autouse=True)
def _tactile_glances_cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """A session-wide temporary cache folder (``$TACTILE_GLANCES_CACHE``)."""
    path = tmp_path_factory.mktemp("tg-cache")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("TACTILE_GLANCES_CACHE", str(path))
        mp.setenv("MUJOCO_GL", "egl")
        yield path


@pytest.fixture(scope="session")
def cache_path(_tactile_glances_cache: Path) -> Path:
    """The session's cache folder (same as ``$TACTILE_GLANCES_CACHE``)."""
    return _tactile_glances_cache


@pytest.fixture(scope="session")
def shared_objects() -> Path:
    """Folder of real scanned YCB meshes; skips the test when it is absent."""
    if not SHARED_OBJECTS.is_dir() or not any(SHARED_OBJECTS.glob("*.obj")):
        pytest.skip(f"{SHARED_OBJECTS} with real YCB meshes is not available")
    return SHARED_OBJECTS


# ---------------------------------------------------------------------- shared helpers
# Plain functions (``from conftest import box_voxels``): tests build small known cases
# with them, so the same recipe is not written in every module.
def voxel_centres(r: int) -> np.ndarray:
    """(r, r, r, 3) continuous voxel coordinates of every voxel centre (i + 0.5, ...)."""
    return np.stack(np.meshgrid(*[np.arange(r) + 0.5] * 3, indexing="ij"), -1)


def box_voxels(shape: tuple[int, int, int], lo, hi) -> np.ndarray:
    """Bool voxels of shape ``shape`` set on the index box ``lo <= (i, j, k) < hi``."""
    p = np.zeros(shape, bool)
    p[lo[0] : hi[0], lo[1] : hi[1], lo[2] : hi[2]] = True
    return p


def box_mesh(extents=(0.05, 0.04, 0.03)) -> trimesh.Trimesh:
    """A watertight box mesh centred on the origin, extents in metres."""
    return trimesh.creation.box(extents)


def soft_blobs(seed: int, r: int = 12, n: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """``n`` soft spheres of random centre (4-8 voxels) and radius (2-4.5) on an r^3 grid as
    hypotheses (N, r, r, r) float32 (steepness 2 per voxel), and the sphere of radius 3.5
    about (6, 6, 6) as the ground truth: problems where the oracle's annealed path can end
    on a poor vertex."""
    rng = np.random.default_rng(seed)
    ax = np.arange(r) + 0.5
    x, y, z = np.meshgrid(ax, ax, ax, indexing="ij")
    centres = rng.uniform(4, 8, size=(n, 3))
    radii = rng.uniform(2, 4.5, size=n)
    d = np.sqrt((x - centres[:, 0, None, None, None]) ** 2 + (y - centres[:, 1, None, None, None]) ** 2
                + (z - centres[:, 2, None, None, None]) ** 2)  # fmt: skip
    h = (1.0 / (1.0 + np.exp(2.0 * (d - radii[:, None, None, None])))).astype(np.float32)
    return h, np.sqrt((x - 6) ** 2 + (y - 6) ** 2 + (z - 6) ** 2) < 3.5


def soft_spheres(r: int = 12, n: int = 10, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``n`` soft spheres of different radii and centres on an r^3 grid as hypotheses
    (N, r, r, r) float32, and a sphere ground truth (r, r, r) bool."""
    rng = np.random.default_rng(seed)
    g = voxel_centres(r)
    h = np.empty((n, r, r, r), np.float32)
    for i in range(n):
        c = r / 2 + rng.normal(0, 0.8, 3)
        rad = rng.uniform(0.2, 0.38) * r
        h[i] = 1 / (1 + np.exp((np.linalg.norm(g - c, axis=-1) - rad) * 2.5))
    h[h < 0.02] = 0.0
    return h, np.linalg.norm(g - r / 2, axis=-1) <= 0.3 * r
