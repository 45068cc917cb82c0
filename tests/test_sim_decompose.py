"""sim.decompose: coacd in a child process, disk cache, convex-hull fallback."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from core.errors import ConfigError, MeshError
from sim.decompose import decompose, decomposition_fidelity


def _l_shape() -> trimesh.Trimesh:
    """A concave L made of two boxes (volume known exactly)."""
    a = trimesh.creation.box((0.10, 0.04, 0.04))
    b = trimesh.creation.box((0.04, 0.04, 0.08))
    b.apply_translation((0.03, 0.0, 0.06))
    return trimesh.boolean.union([a, b])


def test_concave_mesh_splits_into_convex_parts_covering_its_volume():
    mesh = _l_shape()
    exact = 0.10 * 0.04 * 0.04 + 0.04 * 0.04 * 0.08  # the overlap-free union of the two boxes
    assert mesh.volume == pytest.approx(exact, rel=1e-6)
    d = decompose(mesh, threshold=0.05)
    assert not d.fallback, d.reason
    assert d.n_parts >= 2  # the L is not convex: one hull would fill the corner
    assert mesh.convex_hull.volume > 1.2 * exact
    for p in d.parts:
        assert p.is_convex or p.volume == pytest.approx(p.convex_hull.volume, rel=1e-6)
    total = sum(p.volume for p in d.parts)
    assert total == pytest.approx(exact, rel=0.1)  # parts tile the L (small overlaps allowed)
    # the parts' union covers points sampled inside the mesh
    pts = trimesh.sample.volume_mesh(mesh, 400)
    inside_any = np.zeros(len(pts), dtype=bool)
    for p in d.parts:
        inside_any |= p.contains(pts)
    assert inside_any.mean() > 0.97


def test_second_run_is_a_cache_hit(tmp_path, monkeypatch):
    monkeypatch.setenv("TACTILE_GLANCES_CACHE", str(tmp_path))
    mesh = _l_shape()
    first = decompose(mesh, seed=3)
    assert not first.cache_hit and not first.fallback
    assert list((tmp_path / "coacd").glob("*.npz"))
    second = decompose(mesh, seed=3)
    assert second.cache_hit
    assert second.seconds < 0.5 * first.seconds
    assert second.n_parts == first.n_parts
    for a, b in zip(first.parts, second.parts, strict=True):
        np.testing.assert_allclose(a.vertices, b.vertices)
    # other parameters are another cache entry
    third = decompose(mesh, seed=3, threshold=0.2)
    assert not third.cache_hit


def test_timeout_falls_back_to_the_convex_hull_with_a_reason():
    mesh = _l_shape()
    d = decompose(mesh, timeout_s=0.01, cache=False)
    assert d.fallback
    assert "timed out" in d.reason
    assert d.n_parts == 1
    assert d.parts[0].volume == pytest.approx(mesh.convex_hull.volume, rel=1e-6)
    assert d.summary()["fallback"] is True


def test_child_crash_falls_back(monkeypatch):
    import sim.decompose as dec

    monkeypatch.setattr(dec.sys, "executable", "/bin/false")
    d = dec.decompose(trimesh.creation.box((0.05, 0.05, 0.05)), cache=False)
    assert d.fallback and "exited with code" in d.reason


def test_bad_input_raises_specific_errors():
    with pytest.raises(MeshError):
        decompose(trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=int)))
    with pytest.raises(ConfigError):
        decompose(trimesh.creation.box((0.05, 0.05, 0.05)), threshold=0.0)
    with pytest.raises(ConfigError):
        decompose(trimesh.creation.box((0.05, 0.05, 0.05)), max_convex_hull=0)


def test_fidelity_of_a_box_one_millimetre_too_big():
    mesh = trimesh.creation.box((0.1, 0.1, 0.1))
    big = trimesh.creation.box((0.102, 0.102, 0.102))
    f = decomposition_fidelity(mesh, [big], np.random.default_rng(0))
    assert f.iou == pytest.approx(1 / 1.02**3, abs=0.005)
    assert f.volume_ratio == pytest.approx(1.02**3, abs=0.01)
    # face points are 1 mm away; only those within 1 mm of an edge (~4%) are farther (<= sqrt 2)
    assert f.outer_to_mesh_mean_mm == pytest.approx(1.0, abs=0.02)
    assert 0.99 < f.outer_to_mesh_p95_mm < 1.1
    assert f.mesh_to_outer_p95_mm == pytest.approx(1.0, abs=0.01)


def test_fidelity_ignores_cut_faces_between_parts():
    mesh = trimesh.creation.box((0.1, 0.1, 0.1))
    halves = []
    for x in (-0.025, 0.025):
        h = trimesh.creation.box((0.05, 0.1, 0.1))
        h.apply_translation((x, 0.0, 0.0))
        halves.append(h)
    f = decomposition_fidelity(mesh, halves, np.random.default_rng(1))
    assert f.iou > 0.999 and f.volume_ratio == pytest.approx(1.0, abs=0.002)
    # the shared face at x = 0 lies 50 mm inside the mesh; it must not count
    assert f.outer_to_mesh_p95_mm < 1e-6
    assert f.mesh_to_outer_p95_mm < 1e-6


def test_fidelity_sees_a_bridged_concavity():
    mesh = _l_shape()
    hull = mesh.convex_hull
    f = decomposition_fidelity(mesh, [hull], np.random.default_rng(2))
    assert f.iou == pytest.approx(mesh.volume / hull.volume, abs=0.01)
    # the hull's face across the corner is far from the L's inner faces: the
    # deepest bridged point is the inner corner, 40 mm from the diagonal face
    assert f.outer_to_mesh_p95_mm > 5.0
    with pytest.raises(MeshError):
        decomposition_fidelity(mesh, [], np.random.default_rng(0))
