"""The cached pipeline (prepare) and the objects / hypotheses subcommands."""

from __future__ import annotations

import numpy as np
import pytest

from core.cli import main as cli
from core.hypotheses import load_hypotheses
from core.objects import list_objects, load_mesh, load_object
from core.pipeline import prepare, run_camera
from core.view import capture, default_camera, view_bounds


def test_prepare_is_cached_and_keyed(cache_path):
    obj = load_object("cup")
    a = prepare(obj, resolution=20, n=8, seed=4)
    assert not a.cache_hit
    assert a.grid.shape == (20, 20, 20)
    assert a.ground_truth.dtype == bool and a.ground_truth.any()
    assert a.hypotheses.shape == (8, 20, 20, 20)
    assert set(a.timings) == {"ground_truth", "view", "hypotheses"}
    # the grid spans what the view saw (plus the assumed hidden depth) by 16 voxels (0.8 R),
    # centred on it, and holds the whole object
    seen = view_bounds(capture(obj.mesh, a.view.camera), obj.rest_pose)
    assert a.grid.pitch == pytest.approx((seen[1] - seen[0]).max() / 16)
    assert np.allclose(a.grid.centre, seen.mean(axis=0))
    assert a.volume_outside is not None and a.volume_outside <= 0.01
    b = prepare(load_object("cup"), resolution=20, n=8, seed=4)
    assert b.cache_hit and b.key == a.key
    assert np.array_equal(a.hypotheses, b.hypotheses)
    assert np.array_equal(a.ground_truth, b.ground_truth)
    assert np.array_equal(a.view.view_free, b.view.view_free)
    assert np.allclose(a.view.depth, b.view.depth, equal_nan=True)
    assert b.view.camera == a.view.camera
    assert any(cache_path.rglob("*.npz"))
    # every input is in the key
    assert prepare(obj, resolution=20, n=8, seed=5).key != a.key
    assert prepare(obj, resolution=20, n=9, seed=4).key != a.key
    assert prepare(obj, resolution=22, n=8, seed=4).key != a.key
    cam = default_camera(obj.mesh.bounds, elevation_deg=40.0, size=48)
    c = prepare(obj, resolution=20, n=8, seed=4, camera=cam)
    assert c.key != a.key and c.view.camera == cam
    assert prepare(load_object("can"), resolution=20, n=8, seed=4).key != a.key
    fresh = prepare(obj, resolution=20, n=8, seed=4, use_cache=False)
    assert not fresh.cache_hit and np.array_equal(fresh.hypotheses, a.hypotheses)


def test_the_run_camera_is_cached_exactly_and_recomputed_when_unreadable(cache_path):
    obj = load_object("banana")
    fresh = run_camera(obj, use_cache=False)
    before = set((cache_path / "camera").glob("*.json"))
    for old in before:
        old.unlink()  # whatever other tests cached: this one computes and writes
    first = run_camera(obj)
    files = list((cache_path / "camera").glob("*.json"))
    assert len(files) == 1
    again = run_camera(obj)  # read back
    assert fresh == first == again  # every float the same
    files[0].write_text("{not json")
    assert run_camera(obj) == fresh  # an unreadable entry is computed again


def test_objects_command_lists_every_bundled_object(capsys):
    assert cli(["objects"]) == 0
    out = capsys.readouterr().out
    for name in list_objects():
        assert name in out
    assert "faces" in out and "mm" in out


def test_hypotheses_command_writes_a_valid_file(tmp_path, capsys):
    out = tmp_path / "mug.npz"
    assert (
        cli(["hypotheses", "--object", "mug", "--n", "6", "--resolution", "20", "--out", str(out)])
        == 0
    )
    assert "mug" in capsys.readouterr().out
    prep = prepare(load_object("mug"), resolution=20, n=6, seed=0)
    hs = load_hypotheses(out, grid=prep.grid)
    assert np.array_equal(hs.hypotheses, prep.hypotheses)
    assert np.array_equal(hs.view_occupied, prep.view.view_occupied)
    # overwriting is allowed
    assert (
        cli(["hypotheses", "--object", "mug", "--n", "6", "--resolution", "20", "--out", str(out)])
        == 0
    )


def test_hypotheses_command_errors(tmp_path, capsys):
    assert cli(["hypotheses", "--object", "teapot", "--out", str(tmp_path / "x.npz")]) == 2
    err = capsys.readouterr().err
    assert "teapot" in err and "horseshoe" in err and len(err.strip().splitlines()) == 1
    assert (
        cli(
            [
                "hypotheses",
                "--mesh",
                str(tmp_path / "missing.obj"),
                "--out",
                str(tmp_path / "x.npz"),
            ]
        )
        == 2
    )
    assert "missing.obj" in capsys.readouterr().err
    assert cli(["hypotheses", "--object", "mug", "--n", "0", "--out", str(tmp_path / "x.npz")]) == 2


def test_real_scan_end_to_end(shared_objects):
    obj = load_mesh(shared_objects / "025_mug.obj")
    prep = prepare(obj, resolution=28, n=30, seed=0)
    h, gt, view = prep.hypotheses, prep.ground_truth, prep.view
    assert (h[:, view.view_occupied] >= 0.5).all() and (h[:, view.view_free] < 0.5).all()
    mean = h.mean(axis=0) >= 0.5
    j = (mean & gt).sum() / (mean | gt).sum()
    assert 0.3 <= j <= 0.9
    singles = (h >= 0.5).reshape(30, -1)
    g = gt.reshape(-1)
    best = ((singles & g).sum(axis=1) / (singles | g).sum(axis=1)).max()
    assert best < 0.97


def test_a_hidden_back_changes_nothing_the_camera_sees(tmp_path):
    # two objects with the same visible surface: a box, and the box with a low block behind it
    # (hidden from the camera in front and above); same camera, grid and hypothesis files
    import trimesh

    front = trimesh.creation.box(bounds=[[-0.04, -0.03, 0.0], [0.04, 0.03, 0.10]])
    block = trimesh.creation.box(bounds=[[-0.02, 0.029, 0.0], [0.02, 0.06, 0.03]])
    backed = trimesh.boolean.union([front, block], engine="manifold")
    paths = []
    for name, mesh in (("plain", front), ("backed", backed)):
        mesh_path = tmp_path / f"{name}.stl"
        mesh.export(mesh_path)
        out = tmp_path / f"{name}.npz"
        args = ["hypotheses", "--mesh", str(mesh_path), "--n", "6", "--resolution", "20"]
        assert cli([*args, "--out", str(out), "--no-cache"]) == 0
        paths.append(out)
    a, b = (np.load(p) for p in paths)
    for key in ("hypotheses", "origin", "pitch"):
        assert np.array_equal(a[key], b[key]), key
    # the ground truths do differ: the block is there
    assert (
        load_mesh(tmp_path / "backed.stl").mesh.volume
        > load_mesh(tmp_path / "plain.stl").mesh.volume
    )
