"""Free objects at 4 N cannot corrupt the belief, and contact normals match the mesh (real scans).

    python bench/bench_free_object.py [--mesh-dir ../shared/objects] [--touches 20]

Per scan: the floating fingertip touches ``--touches`` surface voxels along
their approach vectors (the thesis's normals), with a 4 N force threshold,
once with the object free on the table and once fixed. Printed per scan and
in total: outcomes, resets (toppled / fallen), the share of all path voxels
given to the belief that lie inside the object where it settled (voxel
centre inside the mesh in the grid's frame; aim <= 1% free, 0 fixed), and the
median angle between each contact's ``contact_normal`` and the normal of the
mesh face nearest to its contact point (aim <= 15 deg).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from core.geometry import approach_vector, surface_voxels
from core.grid import Grid
from core.mesh_ray import MeshRay
from core.objects import load_mesh
from core.voxelize import ground_truth_voxels, inside_voxels
from sim.decompose import decompose
from sim.probe import PhysicalProbe

SHARED = Path(__file__).resolve().parents[2] / "shared" / "objects"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mesh-dir", type=Path, default=SHARED)
    ap.add_argument("--touches", type=int, default=20)
    ap.add_argument("--force", type=float, default=4.0)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    meshes = sorted(args.mesh_dir.glob("*.obj"))
    if not meshes:
        print(f"no *.obj meshes in {args.mesh_dir}")
        return 1
    os.environ.setdefault("TACTILE_GLANCES_CACHE", tempfile.mkdtemp(prefix="tg-bench-free-"))
    totals = {"free": [0, 0], "fixed": [0, 0]}
    all_angles: list[float] = []
    t_start = time.perf_counter()
    print(
        f"{'scan':22s} {'mode':5s} {'outcomes':58s} {'resets':>6s} {'inside/path':>12s} {'normal deg':>10s}"
    )
    for path in meshes:
        obj = load_mesh(path)
        dec = decompose(obj.mesh)
        grid = Grid.fit(obj.mesh.bounds, 40, 32)
        gt = ground_truth_voxels(obj.mesh, grid)
        inside = inside_voxels(obj.mesh, grid)
        ray = MeshRay(obj.mesh, grid)
        surf = np.argwhere(surface_voxels(gt))
        rng = np.random.default_rng(args.seed)
        targets = surf[rng.choice(len(surf), min(args.touches, len(surf)), replace=False)]
        for mode in ("free", "fixed"):
            probe = PhysicalProbe(
                obj,
                grid,
                fingertip="floating",
                object_mode=mode,
                force_threshold=args.force,
                decomposition=dec,
            )
            outcomes: dict[str, int] = {}
            n_path = n_inside = 0
            angles = []
            for k, t in enumerate(targets):
                probe.begin_touch(k + 1, 1)
                o = probe.touch(t, approach_vector(gt, t), None)
                outcomes[str(o.outcome)] = outcomes.get(str(o.outcome), 0) + 1
                pv = o.path_voxels
                n_path += len(pv)
                n_inside += int(inside[tuple(pv.T)].sum()) if len(pv) else 0
                if o.outcome == "contact":
                    ref = ray.face_normals_at(np.asarray(o.extras["contact_point"])[None])[0]
                    cos = float(np.clip(ref @ np.asarray(o.extras["contact_normal"]), -1, 1))
                    angles.append(float(np.degrees(np.arccos(cos))))
            totals[mode][0] += n_inside
            totals[mode][1] += n_path
            if mode == "fixed":
                all_angles += angles
            med = float(np.median(angles)) if angles else float("nan")
            text = ", ".join(f"{k} {v}" for k, v in sorted(outcomes.items()))
            print(
                f"{path.stem[:22]:22s} {mode:5s} {text:58s} {probe.resets:6d} "
                f"{n_inside:5d}/{n_path:<6d} {med:10.2f}",
                flush=True,
            )
    for mode, (n_in, n_all) in totals.items():
        print(
            f"{mode:5s}: {n_in} of {n_all} path voxels inside the object ({n_in / max(n_all, 1):.2%})"
        )
    print(
        f"contact normal vs nearest mesh face (fixed): median {np.median(all_angles):.2f} deg, "
        f"90th percentile {np.percentile(all_angles, 90):.2f} deg over {len(all_angles)} contacts"
    )
    print(f"total {time.perf_counter() - t_start:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
