"""Model the bundled household objects and write ``assets/<name>.obj`` + ``manifest.json``.

Run as a script to (re)build every bundled object::

    python assets/make_objects.py            # writes into the assets/ folder
    python assets/make_objects.py --check    # rebuild in memory, compare sha256 with the manifest

Every object is modelled by this file from trimesh primitives, surfaces of
revolution, extruded 2-D outlines and manifold3d booleans, at real sizes in
metres. Objects are modelled *upright in their rest orientation*: z up, the
lowest point at z = 0 and the footprint centred on x = y = 0, so each rest
pose (object frame -> table frame) is the identity. Each mesh is checked to
be watertight, consistently wound, one body and of positive volume, and to
stay so after the OBJ round trip, before it is written.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh
from shapely.geometry import Point, Polygon, box
from shapely.ops import unary_union

HERE = Path(__file__).resolve().parent
MAX_FACES = 4000


# --------------------------------------------------------------------------- helpers
def revolve(profile: list[tuple[float, float]], sections: int = 48) -> trimesh.Trimesh:
    """Solid of revolution about z from a closed (r, z) outline.

    ``profile`` runs counter-clockwise in the (r, z) half-plane; an outline that
    starts and ends on the axis (r = 0) gives a solid without a hole.
    """
    pts = np.asarray(profile, dtype=float)
    if pts[0, 0] != 0.0 or pts[-1, 0] != 0.0:
        pts = np.vstack([pts, pts[:1]])  # closed ring (e.g. a torus-like outline)
    return trimesh.creation.revolve(pts, sections=sections)


def extrude(poly: Polygon, height: float, z0: float = 0.0) -> trimesh.Trimesh:
    """Extrude a 2-D outline (x, y) from z0 to z0 + height."""
    mesh = trimesh.creation.extrude_polygon(poly.simplify(2e-4), height)
    mesh.apply_translation([0, 0, z0])
    return mesh


def union(*meshes: trimesh.Trimesh) -> trimesh.Trimesh:
    return trimesh.boolean.union(list(meshes), engine="manifold")


def difference(a: trimesh.Trimesh, *b: trimesh.Trimesh) -> trimesh.Trimesh:
    return trimesh.boolean.difference([a, *b], engine="manifold")


def rounded_rect(w: float, h: float, r: float) -> Polygon:
    """Axis-aligned w x h rectangle centred at 0 with corner radius r."""
    return box(-w / 2 + r, -h / 2 + r, w / 2 - r, h / 2 - r).buffer(r, quad_segs=6)


def tube(spine: np.ndarray, radii: np.ndarray, sides: int = 20) -> trimesh.Trimesh:
    """A closed tube along a 3-D spine (T, 3) with radius (T,); radius 0 ends become poles.

    Rings are placed in planes normal to the spine using a rotation-minimising
    frame, so the tube does not twist.
    """
    spine = np.asarray(spine, dtype=float)
    t = np.gradient(spine, axis=0)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    ref = np.array([0.0, 0.0, 1.0]) if abs(t[0, 2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    normals = [np.cross(np.cross(t[0], ref), t[0])]
    normals[0] /= np.linalg.norm(normals[0])
    for i in range(1, len(spine)):
        n = normals[-1] - np.dot(normals[-1], t[i]) * t[i]
        normals.append(n / np.linalg.norm(n))
    n = np.asarray(normals)
    b = np.cross(t, n)
    ang = np.linspace(0, 2 * np.pi, sides, endpoint=False)
    inner = slice(1, len(spine) - 1)
    ring = spine[inner, None, :] + radii[inner, None, None] * (
        np.cos(ang)[None, :, None] * n[inner, None, :]
        + np.sin(ang)[None, :, None] * b[inner, None, :]
    )
    rings = ring.shape[0]
    verts = np.vstack([spine[:1], ring.reshape(-1, 3), spine[-1:]])
    faces = []
    idx = lambda r, s: 1 + r * sides + (s % sides)  # noqa: E731
    for s in range(sides):
        faces.append([0, idx(0, s + 1), idx(0, s)])
        last = len(verts) - 1
        faces.append([last, idx(rings - 1, s), idx(rings - 1, s + 1)])
        for r in range(rings - 1):
            faces.append([idx(r, s), idx(r, s + 1), idx(r + 1, s + 1)])
            faces.append([idx(r, s), idx(r + 1, s + 1), idx(r + 1, s)])
    mesh = trimesh.Trimesh(verts, np.asarray(faces), process=True)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


# --------------------------------------------------------------------------- objects
def horseshoe() -> trimesh.Trimesh:
    """The thesis's horseshoe (section 5.1): a thick U-shaped ring lying flat."""
    ring = (
        Point(0, 0).buffer(0.060, quad_segs=16).difference(Point(0, 0).buffer(0.036, quad_segs=12))
    )
    gap = Polygon([(0, 0.0), (-0.06, -0.075), (0.06, -0.075)])  # opening at -y, about 70 degrees
    shoe = ring.difference(gap)
    ends = unary_union(
        [
            Point(x * 0.048 * np.sin(0.6), -0.048 * np.cos(0.6)).buffer(0.012, quad_segs=8)
            for x in (-1, 1)
        ]
    )
    shoe = unary_union([shoe, ends]).intersection(Point(0, 0).buffer(0.062, quad_segs=16))
    return extrude(shoe, 0.018)


def mug() -> trimesh.Trimesh:
    """A mug with a ring handle: wall 4 mm, bottom 6 mm, 95 mm tall."""
    outer = trimesh.creation.cylinder(radius=0.040, height=0.095, sections=40)
    outer.apply_translation([0, 0, 0.0475])
    inner = trimesh.creation.cylinder(radius=0.036, height=0.095, sections=40)
    inner.apply_translation([0, 0, 0.0475 + 0.006])
    body = difference(outer, inner)
    handle = trimesh.creation.torus(
        major_radius=0.026, minor_radius=0.0055, major_sections=28, minor_sections=10
    )
    handle.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    handle.apply_translation([0.040, 0, 0.050])
    core = trimesh.creation.cylinder(radius=0.037, height=0.095, sections=40)
    core.apply_translation([0, 0, 0.0475 + 0.006])
    return union(body, difference(handle, core))


def bottle() -> trimesh.Trimesh:
    """A closed drink bottle, 24 cm tall, 7 cm body diameter, with a neck and cap."""
    profile = [
        (0.0, 0.0), (0.032, 0.0), (0.035, 0.004), (0.035, 0.150), (0.030, 0.175),
        (0.018, 0.200), (0.0135, 0.212), (0.0135, 0.226), (0.015, 0.226), (0.015, 0.240),
        (0.0, 0.240),
    ]  # fmt: skip
    return revolve(profile, sections=40)


def can() -> trimesh.Trimesh:
    """A food can: 66 mm diameter, 102 mm tall, with rims."""
    profile = [
        (0.0, 0.0), (0.030, 0.0), (0.033, 0.004), (0.0325, 0.010), (0.0325, 0.092),
        (0.033, 0.098), (0.031, 0.102), (0.0, 0.102),
    ]  # fmt: skip
    return revolve(profile, sections=40)


def bowl() -> trimesh.Trimesh:
    """A bowl: 16 cm across, 6 cm tall, walls 3 mm, with a foot ring."""
    a = np.linspace(0, np.pi / 2, 10)
    outer = [(0.030 + 0.050 * np.sin(t), 0.008 + 0.052 * (1 - np.cos(t))) for t in a]
    inner = [(0.030 + 0.047 * np.sin(t), 0.011 + 0.049 * (1 - np.cos(t))) for t in a[::-1]]
    profile = [(0.0, 0.004), (0.026, 0.004), (0.027, 0.0), (0.032, 0.0), *outer[1:], (0.080, 0.060)]
    profile += [(0.077, 0.060), *inner[:-1], (0.030, 0.011), (0.0, 0.011)]
    return revolve(profile, sections=48)


def banana() -> trimesh.Trimesh:
    """A banana-like body: a capsule bent along an arc, 18 cm long, lying flat."""
    s = np.linspace(0, 1, 40)
    arc = np.deg2rad(80) * (s - 0.5)
    radius_of_arc = 0.13
    spine = np.stack(
        [radius_of_arc * np.sin(arc), radius_of_arc * (1 - np.cos(arc)), np.zeros_like(s)], 1
    )
    spine[:, 2] += 0.004 * np.sin(np.pi * s) ** 2  # slight lift of the middle
    r = 0.018 * np.sin(np.pi * s) ** 0.45
    r[0] = r[-1] = 0.0
    mesh = tube(spine, r, sides=18)
    return mesh


def drill() -> trimesh.Trimesh:
    """A drill-like L shape standing on its battery: handle, horizontal body, chuck."""
    battery = trimesh.creation.box([0.075, 0.060, 0.035])
    battery.apply_translation([0.0, 0.0, 0.0175])
    handle = trimesh.creation.box([0.035, 0.045, 0.125])
    handle.apply_transform(trimesh.transformations.rotation_matrix(np.deg2rad(-12), [0, 1, 0]))
    handle.apply_translation([-0.005, 0.0, 0.035 + 0.055])
    body = trimesh.creation.cylinder(radius=0.028, height=0.150, sections=28)
    body.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    body.apply_translation([0.030, 0.0, 0.175])
    chuck = trimesh.creation.cylinder(radius=0.013, height=0.045, sections=20)
    chuck.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    chuck.apply_translation([0.125, 0.0, 0.175])
    return union(battery, handle, body, chuck)


def box_() -> trimesh.Trimesh:
    """A cereal-box-like cuboid, 16 x 6 x 22 cm, standing up."""
    mesh = trimesh.creation.box([0.160, 0.060, 0.220])
    mesh.apply_translation([0, 0, 0.110])
    return mesh


def hammer() -> trimesh.Trimesh:
    """A claw-less hammer lying flat: 30 cm handle along x, steel head along y."""
    handle = trimesh.creation.cylinder(radius=0.014, height=0.290, sections=20)
    handle.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    handle.apply_translation([-0.010, 0.0, 0.014])
    head = trimesh.creation.box([0.032, 0.060, 0.028])
    head.apply_translation([0.150, 0.010, 0.014])
    face = trimesh.creation.cylinder(radius=0.014, height=0.022, sections=20)
    face.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    face.apply_translation([0.150, -0.030, 0.014])
    peen = Polygon([(-0.016, 0.038), (0.016, 0.038), (0.004, 0.070), (-0.004, 0.070)])
    wedge = extrude(peen, 0.022, 0.003)
    wedge.apply_translation([0.150, 0.0, 0.0])
    return union(handle, head, face, wedge)


def cup() -> trimesh.Trimesh:
    """A tapered drinking cup without handle: 7 cm top, 5 cm bottom, 10 cm tall, wall 3 mm."""
    profile = [
        (0.0, 0.0), (0.025, 0.0), (0.035, 0.100), (0.032, 0.100), (0.0226, 0.005), (0.0, 0.005),
    ]  # fmt: skip
    return revolve(profile, sections=40)


def pitcher() -> trimesh.Trimesh:
    """A jug with a D-shaped handle: 19 cm tall, walls 4 mm."""
    profile = [
        (0.0, 0.0), (0.045, 0.0), (0.050, 0.060), (0.046, 0.140), (0.042, 0.190),
        (0.038, 0.190), (0.042, 0.140), (0.046, 0.060), (0.041, 0.006), (0.0, 0.006),
    ]  # fmt: skip
    body = revolve(profile, sections=40)
    handle_outline = rounded_rect(0.070, 0.120, 0.025).difference(rounded_rect(0.046, 0.096, 0.013))
    handle_outline = handle_outline.intersection(box(0.0, -0.1, 0.1, 0.1))
    handle = extrude(handle_outline, 0.012, -0.006)
    handle.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    handle.apply_translation([0.040, 0.0, 0.105])
    core = revolve(
        [(0.0, 0.006), (0.041, 0.006), (0.046, 0.060), (0.042, 0.140), (0.038, 0.2), (0.0, 0.2)], 40
    )
    return union(body, difference(handle, core))


def donut() -> trimesh.Trimesh:
    """A torus (a doughnut or tape roll), 11 cm across, 4 cm thick, lying flat."""
    mesh = trimesh.creation.torus(
        major_radius=0.035, minor_radius=0.020, major_sections=40, minor_sections=20
    )
    mesh.apply_translation([0, 0, 0.020])
    return mesh


def spray_bottle() -> trimesh.Trimesh:
    """A spray bottle: oval body, neck and a trigger head with a nozzle, 25 cm tall."""
    body = extrude(rounded_rect(0.085, 0.050, 0.022), 0.170)
    neck = trimesh.creation.cylinder(radius=0.016, height=0.030, sections=24)
    neck.apply_translation([0.0, 0.0, 0.180])
    head = extrude(
        Polygon([(-0.025, 0), (0.030, 0), (0.055, 0.030), (0.055, 0.050), (-0.025, 0.050)]),
        0.030,
        -0.015,
    )
    head.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    head.apply_translation([0.0, 0.0, 0.195])
    trigger = trimesh.creation.box([0.012, 0.014, 0.040])
    trigger.apply_translation([0.030, 0.0, 0.185])
    return union(body, neck, head, trigger)


def wrench() -> trimesh.Trimesh:
    """A flat open-ended spanner, 20 cm long, 6 mm thick, lying flat."""
    handle = rounded_rect(0.150, 0.016, 0.006)
    left = Point(-0.080, 0).buffer(0.020, quad_segs=10)
    right = Point(0.082, 0).buffer(0.016, quad_segs=10)
    jaw_l = box(-0.115, -0.0065, -0.080, 0.0065)
    jaw_r = Polygon([(0.082, 0), (0.110, 0.022), (0.118, 0.012)])
    ring_hole = Point(0.082, 0).buffer(0.008, quad_segs=8)
    outline = (
        unary_union([handle, left, right]).difference(jaw_l).difference(jaw_r).difference(ring_hole)
    )
    if outline.geom_type != "Polygon":
        outline = max(outline.geoms, key=lambda g: g.area)
    return extrude(outline, 0.006)


@dataclass(frozen=True)
class Spec:
    name: str
    build: Callable[[], trimesh.Trimesh]
    category: str
    density: float  # kg/m^3 of the solid as modelled
    friction: float
    description: str


SPECS: tuple[Spec, ...] = (
    Spec(
        "horseshoe",
        horseshoe,
        "tool",
        7800.0,
        0.6,
        "Thick U-shaped ring lying flat, 12 cm across (thesis 5.1).",
    ),
    Spec(
        "mug", mug, "mug", 2300.0, 0.8, "Ceramic mug with a ring handle, 8 cm across, 9.5 cm tall."
    ),
    Spec("bottle", bottle, "bottle", 400.0, 0.7, "Closed drink bottle, 7 cm body, 24 cm tall."),
    Spec("can", can, "can", 1100.0, 0.6, "Food can with rims, 66 mm diameter, 102 mm tall."),
    Spec("bowl", bowl, "bowl", 2300.0, 0.8, "Bowl 16 cm across, 6 cm tall, 3 mm walls, foot ring."),
    Spec(
        "banana", banana, "fruit", 950.0, 0.9, "Curved banana-like capsule, 18 cm long, lying flat."
    ),
    Spec(
        "drill",
        drill,
        "tool",
        1200.0,
        0.8,
        "Drill-like L shape standing on its battery, 21 cm tall.",
    ),
    Spec("box", box_, "box", 300.0, 0.6, "Cereal-box-like cuboid 16 x 6 x 22 cm, standing."),
    Spec(
        "hammer", hammer, "tool", 2500.0, 0.7, "Hammer lying flat: 29 cm handle, 11 cm steel head."
    ),
    Spec(
        "cup",
        cup,
        "cup",
        1000.0,
        0.8,
        "Tapered cup without handle, 7 cm top, 10 cm tall, 3 mm wall.",
    ),
    Spec(
        "pitcher", pitcher, "pitcher", 1200.0, 0.8, "Jug with a D handle, 19 cm tall, 4 mm walls."
    ),
    Spec("donut", donut, "toy", 600.0, 0.9, "Torus 11 cm across and 4 cm thick, lying flat."),
    Spec(
        "spray_bottle",
        spray_bottle,
        "bottle",
        500.0,
        0.7,
        "Spray bottle with oval body and trigger head, 23 cm.",
    ),
    Spec("wrench", wrench, "tool", 7800.0, 0.5, "Flat open-ended spanner, 20 cm long, 6 mm thick."),
)


def finish(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Rest it on z = 0, centred in x, y; merge vertices; check the invariants."""
    mesh = trimesh.Trimesh(mesh.vertices, mesh.faces, process=True)
    mesh.merge_vertices()
    b = mesh.bounds
    mesh.apply_translation([-(b[0, 0] + b[1, 0]) / 2, -(b[0, 1] + b[1, 1]) / 2, -b[0, 2]])
    trimesh.repair.fix_normals(mesh)
    mesh.vertices = np.round(mesh.vertices, 7)  # stable text, sub-micron rounding
    return mesh


def obj_text(mesh: trimesh.Trimesh) -> str:
    """A deterministic minimal OBJ (vertices and triangles only)."""
    v = "\n".join(f"v {x:.7f} {y:.7f} {z:.7f}" for x, y, z in mesh.vertices)
    f = "\n".join(f"f {a + 1} {b + 1} {c + 1}" for a, b, c in mesh.faces)
    return f"# tactile-glances bundled object (assets/make_objects.py)\n{v}\n{f}\n"


def check(name: str, mesh: trimesh.Trimesh) -> None:
    problems = []
    if not mesh.is_watertight:
        problems.append("not watertight")
    if not mesh.is_winding_consistent:
        problems.append("inconsistent winding")
    if mesh.body_count != 1:
        problems.append(f"{mesh.body_count} bodies")
    if not mesh.volume > 0:
        problems.append(f"volume {mesh.volume}")
    if len(mesh.faces) > MAX_FACES:
        problems.append(f"{len(mesh.faces)} faces > {MAX_FACES}")
    if problems:
        raise RuntimeError(f"{name}: " + ", ".join(problems))


def build_all() -> dict[str, tuple[Spec, str, trimesh.Trimesh]]:
    out = {}
    for spec in SPECS:
        mesh = finish(spec.build())
        text = obj_text(mesh)
        back = trimesh.load(trimesh.util.wrap_as_stream(text), file_type="obj", force="mesh")
        check(spec.name, mesh)
        check(spec.name + " (after OBJ round trip)", back)
        out[spec.name] = (spec, text, mesh)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--out", type=Path, default=HERE, help="folder to write into (default: assets/)"
    )
    parser.add_argument(
        "--check", action="store_true", help="compare with the manifest, write nothing"
    )
    args = parser.parse_args(argv)
    built = build_all()
    manifest = []
    for name, (spec, text, mesh) in built.items():
        digest = hashlib.sha256(text.encode()).hexdigest()
        manifest.append(
            {
                "name": name,
                "category": spec.category,
                "file": f"{name}.obj",
                "sha256": digest,
                "rest_pose": np.eye(4).tolist(),
                "density": spec.density,
                "friction": spec.friction,
                "description": spec.description,
                "faces": int(len(mesh.faces)),
                "extents_m": [round(float(e), 5) for e in mesh.extents],
                "volume_m3": float(f"{mesh.volume:.4e}"),
            }
        )
        print(f"{name:14s} faces {len(mesh.faces):5d}  extents mm {np.round(mesh.extents * 1000, 1)}  "
              f"volume cm3 {mesh.volume * 1e6:8.1f}")  # fmt: skip
    if args.check:
        old = {
            m["name"]: m["sha256"]
            for m in json.loads((args.out / "manifest.json").read_text())["objects"]
        }
        bad = [m["name"] for m in manifest if old.get(m["name"]) != m["sha256"]]
        print("reproduced exactly" if not bad else f"differ from manifest: {bad}")
        return 1 if bad else 0
    args.out.mkdir(parents=True, exist_ok=True)
    for name, (_, text, _) in built.items():
        (args.out / f"{name}.obj").write_text(text)
    doc = {
        "about": "Bundled objects modelled by assets/make_objects.py; metres; z up; rest_pose maps object->table.",
        "objects": manifest,
    }
    (args.out / "manifest.json").write_text(json.dumps(doc, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
