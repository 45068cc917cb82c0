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

import pytest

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
