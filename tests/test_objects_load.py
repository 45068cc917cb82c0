"""Loading any mesh file: formats, folders, repair, and one-line errors naming the file."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import trimesh
from conftest import box_mesh

from core.errors import MeshError
from core.objects import load_mesh, load_meshes, resolve_object


@pytest.mark.parametrize("ext", ["obj", "stl", "ply", "glb", "off"])
def test_formats_round_trip(tmp_path, ext):
    m = box_mesh()
    m.apply_translation([0.1, 0.2, 0.3])
    path = tmp_path / f"thing.{ext}"
    m.export(path)
    obj = load_mesh(path)
    assert obj.name == "thing"
    assert obj.mesh.is_watertight
    assert obj.mesh.volume == pytest.approx(0.05 * 0.04 * 0.03, rel=1e-6)
    # own frame kept (no recentring); the rest pose lifts its lowest point onto the table
    # and keeps its own x, y (never the full bounds' centre: they include the hidden side)
    assert np.allclose(obj.mesh.bounds.mean(axis=0), [0.1, 0.2, 0.3], atol=1e-6)
    assert np.allclose(obj.rest_pose[:3, 3], [0.0, 0.0, -0.3 + 0.015], atol=1e-6)


def test_gltf_scene_with_two_geometries_is_concatenated(tmp_path):
    a = box_mesh()
    b = box_mesh()
    b.apply_translation([0.2, 0, 0])
    scene = trimesh.Scene([a, b])
    path = tmp_path / "pair.glb"
    scene.export(path)
    obj = load_mesh(path)
    assert obj.mesh.volume == pytest.approx(2 * 0.05 * 0.04 * 0.03, rel=1e-6)


def test_folder_loads_sorted(tmp_path):
    for name in ("b", "a", "c"):
        box_mesh().export(tmp_path / f"{name}.stl")
    (tmp_path / "notes.txt").write_text("not a mesh")
    assert [o.name for o in load_meshes(tmp_path)] == ["a", "b", "c"]
    with pytest.raises(MeshError, match="folder"):
        resolve_object(mesh=tmp_path)
    with pytest.raises(MeshError, match="no such folder"):
        load_meshes(tmp_path / "nothing")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(MeshError, match="no mesh files"):
        load_meshes(empty)


def test_missing_empty_unreadable_unknown(tmp_path):
    with pytest.raises(MeshError, match="no such mesh file") as e:
        load_mesh(tmp_path / "nope.obj")
    assert "nope.obj" in str(e.value)
    (tmp_path / "empty.obj").write_text("")
    with pytest.raises(MeshError, match="empty.obj: empty"):
        load_mesh(tmp_path / "empty.obj")
    (tmp_path / "junk.stl").write_bytes(b"\x00\x01garbage" * 3)
    with pytest.raises(MeshError, match="junk.stl"):
        load_mesh(tmp_path / "junk.stl")
    (tmp_path / "thing.xyz").write_text("1 2 3")
    with pytest.raises(MeshError, match="unknown mesh format"):
        load_mesh(tmp_path / "thing.xyz")
    (tmp_path / "words.obj").write_text("this is not an obj file\n")
    with pytest.raises(MeshError, match="words.obj"):
        load_mesh(tmp_path / "words.obj")


def test_small_hole_is_repaired_big_hole_is_an_error(tmp_path):
    m = trimesh.creation.icosphere(2, radius=0.05)
    one = trimesh.Trimesh(m.vertices, m.faces[1:], process=False)  # a single missing triangle
    one.export(tmp_path / "one.stl")
    obj = load_mesh(tmp_path / "one.stl")
    assert obj.mesh.is_watertight
    assert obj.mesh.volume == pytest.approx(m.volume, rel=0.02)
    keep = m.triangles_center[:, 2] < 0.02  # cut off a whole cap
    open_mesh = trimesh.Trimesh(m.vertices, m.faces[keep], process=False)
    open_mesh.export(tmp_path / "cap.ply")
    with pytest.raises(MeshError, match="cap.ply: not watertight"):
        load_mesh(tmp_path / "cap.ply")


def test_degenerate_flat_mesh(tmp_path):
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], float) * 0.1
    f = np.array([[0, 1, 2], [1, 3, 2], [0, 2, 1], [1, 2, 3]])
    (tmp_path / "flat.obj").write_text(
        "".join(f"v {a} {b} {c}\n" for a, b, c in v)
        + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in f)
    )
    with pytest.raises(MeshError, match="flat.obj: degenerate"):
        load_mesh(tmp_path / "flat.obj")


def test_millimetre_meshes_warn(tmp_path):
    m = trimesh.creation.box((120.0, 80.0, 60.0))
    m.export(tmp_path / "mm.stl")
    with pytest.warns(UserWarning, match="millimetres"):
        obj = load_mesh(tmp_path / "mm.stl")
    assert obj.mesh.extents.max() == pytest.approx(120.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_mesh(_write(tmp_path / "m.stl", box_mesh()))


def test_micrometre_meshes_warn_and_the_camera_says_why_it_saw_nothing(tmp_path):
    # a 1 µm cube at the origin was told to "move the mesh near (0, 0)"
    from core.errors import ConfigError
    from core.pipeline import run_camera

    trimesh.creation.box((1e-6, 1e-6, 1e-6)).export(tmp_path / "tiny.stl")
    with pytest.warns(UserWarning, match="largest extent 0.001 mm is under 5 mm"):
        obj = load_mesh(tmp_path / "tiny.stl")
    with pytest.raises(ConfigError, match="it is 0.001 mm across .*scale it to its real size"):
        run_camera(obj, use_cache=False)


def test_shared_ycb_meshes_load(shared_objects):
    objs = load_meshes(shared_objects)
    assert len(objs) >= 10
    for o in objs:
        assert o.mesh.is_watertight and o.mesh.volume > 0
        assert o.mesh.extents.max() < 0.3


def _write(path, mesh):
    mesh.export(path)
    return path


def test_a_mesh_far_from_the_table_origin_says_where_it_stands(tmp_path, capsys):
    # a scan in its scanner's frame, 1 km away: the survey camera sees nothing of it, and the
    # error said only that, not why
    from core.cli import main

    box = trimesh.creation.box((0.05, 0.06, 0.07))
    box.apply_translation((1000.0, -500.0, 0.0))
    box.export(tmp_path / "far.obj")
    out = tmp_path / "out"
    code = main(["run", "--mesh", str(tmp_path / "far.obj"), "--touches", "1", "--no-bounds",
                 "--no-plots", "--quiet", "--out", str(out)])  # fmt: skip
    assert code == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        "tactile-glances run: error: far: the survey camera saw nothing of it; it stands at "
        "x 999.98 to 1000.02, y -500.03 to -499.97, z 0.00 to 0.07 m on the table, and the camera "
        "looks at the table's origin (about a metre across): move the mesh near (0, 0)"
    ]
    assert not out.exists()
