"""``tactile-glances objects``: the bundled objects and their sizes."""

from __future__ import annotations

import argparse

HELP = "list the bundled objects (name, category, extents in mm, faces, volume)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--mesh",
        metavar="PATH",
        help="instead, describe this mesh file or every mesh in this folder",
    )


def main(args: argparse.Namespace) -> int:
    from pathlib import Path

    from core.objects import list_objects, load_mesh, load_meshes, load_object

    if args.mesh:
        p = Path(args.mesh)
        objs = load_meshes(p) if p.is_dir() else [load_mesh(p)]
    else:
        objs = [load_object(name) for name in list_objects()]
    print(
        f"{'name':22s} {'category':9s} {'extents x y z (mm)':>24s} {'faces':>6s} {'volume (cm3)':>12s}"
    )
    for o in objs:
        ext = " ".join(f"{e * 1000:7.1f}" for e in o.mesh.extents)
        print(
            f"{o.name:22s} {o.category:9s} {ext:>24s} {len(o.mesh.faces):6d} {o.mesh.volume * 1e6:12.1f}"
        )
    return 0
