"""Bundled objects: manifest, files, invariants, and that make_objects.py reproduces them."""

from __future__ import annotations

import hashlib
import json
from importlib.resources import files

import numpy as np
import pytest
import trimesh

from core.errors import ConfigError
from core.objects import ObjectMesh, list_objects, load_object, resolve_object

REQUIRED = {"horseshoe", "mug", "bottle", "can", "bowl", "banana", "drill", "box", "hammer"}


def test_at_least_ten_objects_including_the_required_ones():
    names = list_objects()
    assert len(names) >= 10
    assert REQUIRED <= set(names)
    assert len(set(names)) == len(names)


@pytest.mark.parametrize("name", list_objects())
def test_bundled_object_is_a_clean_solid_resting_on_the_table(name):
    obj = load_object(name)
    assert isinstance(obj, ObjectMesh)
    m = obj.mesh
    assert m.is_watertight and m.is_winding_consistent
    assert m.body_count == 1
    assert m.volume > 0
    assert len(m.faces) <= 4000
    # real household sizes: between 5 mm and 40 cm
    assert 0.005 <= m.extents.max() <= 0.4
    assert obj.density > 0 and obj.friction > 0
    assert obj.source == f"bundled:{name}"
    # the rest pose puts the lowest point on z = 0, centred over the origin
    v = m.vertices @ obj.rest_pose[:3, :3].T + obj.rest_pose[:3, 3]
    assert v[:, 2].min() == pytest.approx(0.0, abs=1e-6)
    centre_xy = (v[:, :2].min(axis=0) + v[:, :2].max(axis=0)) / 2
    assert np.allclose(centre_xy, 0.0, atol=1e-6)


def test_manifest_sha256_matches_files():
    root = files("assets")
    doc = json.loads(root.joinpath("manifest.json").read_text())
    for entry in doc["objects"]:
        data = root.joinpath(entry["file"]).read_bytes()
        assert hashlib.sha256(data).hexdigest() == entry["sha256"], entry["name"]
        for key in ("name", "category", "rest_pose", "density", "friction", "description"):
            assert key in entry
        assert np.asarray(entry["rest_pose"]).shape == (4, 4)


def _surface_gap_m(a: trimesh.Trimesh, b: trimesh.Trimesh) -> float:
    """Largest distance from a's vertices and face centres to b's surface, metres."""
    points = np.vstack([a.vertices, a.triangles_center])
    _, distance, _ = trimesh.proximity.closest_point(b, points)
    return float(distance.max())


def test_make_objects_reproduces_the_geometry_of_the_files():
    # geometry, not bytes: another manifold3d version may triangulate the same solid differently
    from assets import make_objects

    built = make_objects.build_all()
    for name in list_objects():
        _, _, rebuilt = built[name]
        shipped = load_object(name).mesh
        assert rebuilt.is_watertight and shipped.is_watertight, name
        assert rebuilt.volume == pytest.approx(shipped.volume, rel=1e-6), name
        gap = max(_surface_gap_m(rebuilt, shipped), _surface_gap_m(shipped, rebuilt))
        assert gap < 1e-6, (name, gap)


def test_horseshoe_is_a_u_shaped_ring():
    m = load_object("horseshoe").mesh
    assert m.euler_number == 2  # one body, no through-hole: the ring is open (a U)
    # the centre of the ring is empty, the ring itself is full
    c = m.bounds.mean(axis=0)
    assert not m.contains([c])[0]
    assert m.extents[2] < 0.3 * m.extents[:2].min()  # lies flat


def test_mug_has_a_cavity_and_a_handle():
    m = load_object("mug").mesh
    assert m.euler_number == 0  # genus 1: the handle's hole
    b = m.bounds
    inside_cup = [0.0 - 0.0075, 0.0, b[1, 2] - 0.02]  # inside the cup, below the rim
    assert not m.contains([inside_cup])[0]


def test_unknown_object_lists_valid_names():
    with pytest.raises(ConfigError, match="horseshoe") as exc:
        load_object("teapot")
    assert "teapot" in str(exc.value)
    with pytest.raises(ConfigError):
        resolve_object()
    with pytest.raises(ConfigError):
        resolve_object(object="mug", mesh="x.obj")
    assert resolve_object(object="can").name == "can"


def test_sha256_is_content_based():
    a, b = load_object("can"), load_object("can")
    assert a.sha256 == b.sha256
    assert a.sha256 != load_object("cup").sha256
