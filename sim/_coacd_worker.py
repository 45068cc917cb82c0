"""Child-process entry point for :func:`sim.decompose.decompose`.

``python -m sim._coacd_worker IN.npz OUT.npz``: reads ``vertices``, ``faces``
and ``params`` (a dict repr), runs coacd with its log quiet, writes the parts
concatenated (``vertices``, ``faces``, per-part counts ``nv``, ``nf``).
Kept free of mujoco so it starts fast; a crash here only kills this process.
"""

from __future__ import annotations

import ast
import sys

import coacd
import numpy as np

from core.io import atomic_save_npz


def main(argv: list[str]) -> int:
    src, dst = argv[0], argv[1]
    with np.load(src) as z:
        vertices = np.asarray(z["vertices"], dtype=np.float64)
        faces = np.asarray(z["faces"], dtype=np.int32)
        params = ast.literal_eval(str(z["params"]))
    coacd.set_log_level("error")
    parts = coacd.run_coacd(
        coacd.Mesh(vertices, faces),
        threshold=params["threshold"],
        max_convex_hull=params["max_convex_hull"],
        preprocess_resolution=params["preprocess_resolution"],
        resolution=params["resolution"],
        mcts_iterations=params["mcts_iterations"],
        seed=params["seed"],
    )
    vs = [np.asarray(p[0], dtype=np.float64).reshape(-1, 3) for p in parts]
    fs = [np.asarray(p[1], dtype=np.int64).reshape(-1, 3) for p in parts]
    atomic_save_npz(
        dst,
        vertices=np.concatenate(vs) if vs else np.zeros((0, 3)),
        faces=np.concatenate(fs) if fs else np.zeros((0, 3), dtype=np.int64),
        nv=np.array([len(v) for v in vs], dtype=np.int64),
        nf=np.array([len(f) for f in fs], dtype=np.int64),
    )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
