"""Pictures of each arm at a touch, whole arm in view (the README's "Robot arms" figure).

    MUJOCO_GL=egl python bench/arm_pictures.py [--out docs/arms.png]

Each arm touches the bundled mug once, on the first of a few fixed lines from above and
the side that it reaches, and is rendered from across the table.
"""

from __future__ import annotations

import argparse

import mujoco
import numpy as np
from PIL import Image, ImageDraw

from core.objects import load_object
from core.pipeline import prepare
from sim.probe import PhysicalProbe


def picture(arm: str) -> Image.Image:
    obj = load_object("mug")
    prep = prepare(obj, n=2, seed=0)
    probe = PhysicalProbe(obj, prep.grid, fingertip="arm", arm=arm)
    target = np.array([20, 20, 24])
    for approach in ([0.6, 0.0, -0.8], [0.8, 0.0, -0.6], [0.0, 0.6, -0.8], [0.0, 0.0, -1.0]):
        obs = probe.touch(target, np.array(approach), None)  # the first line the arm reaches
        if obs.outcome == "contact":
            break
    renderer = mujoco.Renderer(probe.model, 480, 640)
    cam = mujoco.MjvCamera()
    cam.lookat[:] = [-0.22, 0.0, 0.22]
    cam.distance, cam.azimuth, cam.elevation = 1.25, 115.0, -18.0
    renderer.update_scene(probe.data, camera=cam)
    img = Image.fromarray(renderer.render())
    ImageDraw.Draw(img).text((10, 10), f"--arm {arm}: {obs.outcome}", fill=(255, 255, 255))
    renderer.close()
    probe.close()
    return img


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/arms.png")
    args = ap.parse_args()
    imgs = [picture(a) for a in ("builtin", "panda", "jaco")]
    sheet = Image.new("RGB", (sum(i.width for i in imgs), imgs[0].height))
    x = 0
    for i in imgs:
        sheet.paste(i, (x, 0))
        x += i.width
    sheet = sheet.resize((sheet.width // 2, sheet.height // 2))
    sheet.save(args.out)
    print(args.out)


if __name__ == "__main__":
    main()
