"""Offscreen snapshots of the scene (EGL / OSMesa via ``MUJOCO_GL``), one PNG per contact."""

from __future__ import annotations

import os
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray
from PIL import Image

from core.errors import ProbeError

#: Snapshot size (height, width) in pixels.
SIZE = (480, 640)


class Snapshots:
    """Renders the scene to ``directory/touch_NNNN.png``.

    Args:
        model: The scene's model.
        directory: Where the images go (created).

    Raises:
        ProbeError: No offscreen OpenGL context could be created (a configuration problem).
    """

    def __init__(self, model: mujoco.MjModel, directory: str | os.PathLike[str]) -> None:
        self.directory = Path(directory)
        try:
            self._renderer: mujoco.Renderer | None = mujoco.Renderer(model, *SIZE)
        except Exception as exc:  # no GL context: a configuration problem, say so
            raise ProbeError(
                f"snapshots need offscreen OpenGL (MUJOCO_GL={os.environ.get('MUJOCO_GL', '')!r}); "
                f"could not create a renderer: {exc}"
            ) from exc
        self.directory.mkdir(parents=True, exist_ok=True)

    def take(self, data: mujoco.MjData, lookat: NDArray[np.float64], index: int) -> str:
        """Render ``data`` looking at ``lookat`` (world) into ``touch_<index>.png``; return its path."""
        if self._renderer is None:
            raise ProbeError("snapshot taken after the renderer was closed")
        cam = mujoco.MjvCamera()
        cam.lookat[:] = lookat
        cam.distance = 0.35
        cam.azimuth = 135.0
        cam.elevation = -25.0
        self._renderer.update_scene(data, camera=cam)
        img = self._renderer.render()
        path = self.directory / f"touch_{index:04d}.png"
        tmp = path.with_suffix(".tmp.png")
        Image.fromarray(img).save(tmp)
        os.replace(tmp, path)
        return str(path)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
