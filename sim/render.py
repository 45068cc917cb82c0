"""Offscreen pictures of the scene (EGL / OSMesa via ``MUJOCO_GL``): snapshots and a touch film.

:class:`Snapshots` writes one PNG per contact; :class:`TouchFilm` collects one
frame per touch attempt, seen from across the approach line, with the target
(red), the approach line (yellow), the contact (green) and MuJoCo's contact
points and forces drawn and a caption, and writes them as ``touches.gif``
(Pillow) or ``touches.mp4`` (when ``imageio`` with ``imageio-ffmpeg`` is
installed).
"""

from __future__ import annotations

import os
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray
from PIL import Image, ImageDraw

from core.errors import ProbeError

#: Snapshot size (height, width) in pixels.
SIZE = (480, 640)


class Snapshots:
    """Renders the scene to ``directory/touch_NNNN_aK.png`` (touch N, attempt K).

    Args:
        model: The scene's model.
        directory: Where the images go (created).

    Raises:
        ProbeError: No offscreen OpenGL context could be created (a configuration problem).
    """

    def __init__(self, model: mujoco.MjModel, directory: str | os.PathLike[str]) -> None:
        self.directory = Path(directory)
        self._renderer: mujoco.Renderer | None = _renderer(model, "snapshots")
        self.directory.mkdir(parents=True, exist_ok=True)

    def take(
        self, data: mujoco.MjData, lookat: NDArray[np.float64], touch: int, attempt: int = 1
    ) -> str:
        """Render ``data`` looking at ``lookat`` (world) into ``touch_<touch>_a<attempt>.png``."""
        if self._renderer is None:
            raise ProbeError("snapshot taken after the renderer was closed")
        cam = mujoco.MjvCamera()
        cam.lookat[:] = lookat
        cam.distance = 0.35
        cam.azimuth = 135.0
        cam.elevation = -25.0
        self._renderer.update_scene(data, camera=cam)
        img = self._renderer.render()
        path = self.directory / f"touch_{touch:04d}_a{attempt}.png"
        tmp = path.with_suffix(".tmp.png")
        Image.fromarray(img).save(tmp)
        os.replace(tmp, path)
        return str(path)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def _renderer(model: mujoco.MjModel, what: str) -> mujoco.Renderer:
    try:
        return mujoco.Renderer(model, *SIZE)
    except Exception as exc:  # no GL context: a configuration problem, say so
        raise ProbeError(
            f"{what} needs offscreen OpenGL (MUJOCO_GL={os.environ.get('MUJOCO_GL', '')!r}); "
            f"could not create a renderer: {exc}"
        ) from exc


def _add_geom(
    scene: mujoco.MjvScene,
    kind: int,
    size: list[float],
    pos: NDArray[np.float64],
    rgba: list[float],
) -> None:
    if scene.ngeom >= scene.maxgeom:
        return
    g = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(
        g, kind, np.asarray(size, float), pos, np.eye(3).ravel(), np.asarray(rgba, np.float32)
    )
    scene.ngeom += 1


class TouchFilm:
    """One frame per touch attempt, from across the approach line (see the module doc).

    Args:
        model: The scene's model.
        path: ``touches.gif`` or ``touches.mp4``; an ``.mp4`` without imageio-ffmpeg
            installed is written as ``.gif`` beside it.
    """

    def __init__(self, model: mujoco.MjModel, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self._renderer: mujoco.Renderer | None = _renderer(model, "--video")
        self.frames: list[Image.Image] = []
        self.option = mujoco.MjvOption()
        self.option.flags[mujoco.mjtVisFlag.mjVIS_CONTACTPOINT] = True
        self.option.flags[mujoco.mjtVisFlag.mjVIS_CONTACTFORCE] = True
        # contact markers and force arrows at fingertip scale (the sizes are relative to the
        # model's mean body size, which the table makes large); drawing only, no physics
        mean = float(model.stat.meansize)
        model.vis.scale.contactwidth = 0.004 / mean
        model.vis.scale.contactheight = 0.0008 / mean
        model.vis.scale.forcewidth = 0.0015 / mean
        model.vis.map.force = 0.004 / mean  # 1 N is drawn 4 mm long

    def frame(
        self,
        data: mujoco.MjData,
        *,
        entry: NDArray[np.float64],
        direction: NDArray[np.float64],
        target: NDArray[np.float64],
        contact: NDArray[np.float64] | None,
        caption: str,
    ) -> None:
        """Render one frame of the touch along ``entry + t direction`` (world, metres)."""
        if self._renderer is None:
            raise ProbeError("a touch film frame after the renderer was closed")
        side = np.cross(direction, [0.0, 0.0, 1.0])
        if np.linalg.norm(side) < 1e-6:  # a vertical line: look from -y
            side = np.array([0.0, -1.0, 0.0])
        side /= np.linalg.norm(side)
        cam = mujoco.MjvCamera()
        cam.lookat[:] = target
        cam.distance = 0.3
        cam.azimuth = float(np.degrees(np.arctan2(side[1], side[0]))) + 180.0
        cam.elevation = -20.0
        self._renderer.update_scene(data, camera=cam, scene_option=self.option)
        scene = self._renderer.scene
        _add_geom(scene, mujoco.mjtGeom.mjGEOM_SPHERE, [0.003, 0, 0], target, [1, 0, 0, 1])
        for t in np.linspace(0.0, float(np.linalg.norm(target - entry)) + 0.03, 24):
            _add_geom(scene, mujoco.mjtGeom.mjGEOM_SPHERE, [0.0012, 0, 0], entry + t * direction,
                      [1, 0.9, 0, 1])  # fmt: skip
        if contact is not None:
            _add_geom(scene, mujoco.mjtGeom.mjGEOM_SPHERE, [0.0035, 0, 0], contact, [0, 1, 0, 1])
        img = Image.fromarray(self._renderer.render())
        ImageDraw.Draw(img).text((10, 10), caption, fill=(255, 255, 255))
        self.frames.append(img)

    def save(self) -> Path:
        """Write the film (at least one frame per touch attempt); return its path."""
        if not self.frames:
            raise ProbeError("no touch was filmed")
        if self.path.suffix == ".mp4":
            try:
                import imageio.v2 as imageio

                with imageio.get_writer(self.path, fps=2) as writer:
                    for f in self.frames:
                        writer.append_data(np.asarray(f))  # type: ignore[attr-defined, unused-ignore]
                return self.path
            except (ImportError, RuntimeError, OSError):
                self.path = self.path.with_suffix(".gif")
        tmp = self.path.with_suffix(".tmp" + self.path.suffix)
        self.frames[0].save(tmp, save_all=True, append_images=self.frames[1:], duration=600, loop=0)
        os.replace(tmp, self.path)
        return self.path

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
