"""Grid conventions, atomic IO and the core/sim import boundary."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from core import Grid, GridError
from core.io import atomic_write_json, content_key


def test_fit_spans_32_voxels_and_centres_bounds():
    bounds = np.array([[0.0, -0.1, 0.2], [0.32, 0.1, 0.3]])
    grid = Grid.fit(bounds, resolution=40, span=32)
    assert grid.shape == (40, 40, 40)
    assert grid.pitch == pytest.approx(0.32 / 32)
    np.testing.assert_allclose(grid.centre, bounds.mean(axis=0))
    # margin of 4 voxels each side along the largest extent
    lo = grid.points_to_indices(bounds[0])
    hi = grid.points_to_indices(bounds[1] - 1e-9)
    assert lo[0] == 4 and hi[0] == 35


def test_index_point_roundtrip_and_coords():
    grid = Grid.cube(10, origin=(1.0, 2.0, 3.0), pitch=0.01)
    idx = np.array([[0, 0, 0], [9, 3, 5]])
    pts = grid.indices_to_points(idx)
    np.testing.assert_allclose(pts[0], [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(grid.points_to_indices(pts), idx)
    # voxel i spans [i, i+1) in continuous coordinates: centre at i + 0.5
    np.testing.assert_allclose(grid.to_voxel_coords(pts), idx + 0.5)
    np.testing.assert_allclose(grid.from_voxel_coords(idx + 0.5), pts)
    # voxel 1 spans [0.005, 0.015) m from the origin along x
    assert grid.points_to_indices([1.0051, 2.0, 3.0])[0] == 1
    assert grid.points_to_indices([1.0049, 2.0, 3.0])[0] == 0
    np.testing.assert_array_equal(grid.unflat(grid.flat(idx)), idx)
    assert grid.contains([[0, 0, 0], [10, 0, 0], [-1, 2, 2]]).tolist() == [True, False, False]


def test_transform_matches_indices_to_points():
    grid = Grid.cube(8, origin=(0.1, -0.2, 0.05), pitch=0.02)
    idx = np.array([3, 1, 7])
    hom = grid.transform @ np.append(idx, 1.0)
    np.testing.assert_allclose(hom[:3], grid.indices_to_points(idx))


@pytest.mark.parametrize(
    "kwargs",
    [
        {"shape": (0, 4, 4), "origin": (0, 0, 0), "pitch": 0.1},
        {"shape": (4, 4, 4), "origin": (0, 0), "pitch": 0.1},
        {"shape": (4, 4, 4), "origin": (0, 0, 0), "pitch": -1.0},
        {"shape": (4, 4, 4), "origin": (0, np.nan, 0), "pitch": 0.1},
    ],
)
def test_bad_grids_raise_grid_error(kwargs):
    with pytest.raises(GridError):
        Grid(**kwargs)


def test_check_array_names_the_array():
    grid = Grid.cube(4, (0, 0, 0), 0.1)
    with pytest.raises(GridError, match="hypotheses"):
        grid.check_array(np.zeros((2, 5, 4, 4)), "hypotheses", leading=1)


def test_atomic_write_leaves_no_temp_files(tmp_path):
    target = tmp_path / "sub" / "a.json"
    atomic_write_json(target, {"x": np.float32(1.5), "y": np.arange(3)})
    assert json.loads(target.read_text()) == {"x": 1.5, "y": [0, 1, 2]}
    assert [p.name for p in target.parent.iterdir()] == ["a.json"]


def test_a_write_the_disk_refuses_is_one_line_and_keeps_the_file_there(tmp_path, monkeypatch):
    # a full disk was an OSError traceback from the middle of a run's final files
    import errno
    import os

    from core.errors import WriteError
    from core.io import DiskCache

    target = tmp_path / "a.json"
    atomic_write_json(target, {"old": 1})

    def full(fd: int) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(WriteError) as e:
        atomic_write_json(target, {"new": 2})
    assert str(e.value) == f"{target}: cannot write it (No space left on device)"
    assert isinstance(e.value, OSError)  # the handlers of OSError still take it
    assert json.loads(target.read_text()) == {"old": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["a.json"]  # no temporary file left
    with pytest.raises(WriteError, match="under: cannot write it"):  # a path through a file
        atomic_write_json(target / "under", {})
    # a cache entry that cannot be written warns (it is computed again), never fails a run
    monkeypatch.setenv("TACTILE_GLANCES_CACHE", str(tmp_path / "cache"))
    with pytest.warns(UserWarning, match=r"not cached: .*k\.json: cannot write it"):
        DiskCache("kind", ".json").save_json("k", {"x": 1})
    assert DiskCache("kind", ".json").load("k", lambda p: p.read_text()) is None


def test_content_key_is_stable_and_sensitive():
    a = np.arange(6.0).reshape(2, 3)
    assert content_key(a, {"p": 1}) == content_key(a.copy(), {"p": 1})
    assert content_key(a, {"p": 1}) != content_key(a, {"p": 2})
    assert content_key(a) != content_key(a.astype(np.float32))


def test_the_algorithm_never_imports_mujoco_or_mink():
    # everything in core but the experiment runner (its probes module is the door to sim)
    code = (
        "import sys, importlib, pkgutil, core\n"
        "for m in pkgutil.walk_packages(core.__path__, 'core.'):\n"
        "    if not m.name.startswith(('core.experiments', 'core.commands', 'core.cli')):\n"
        "        try:\n"
        "            importlib.import_module(m.name)\n"
        "        except ModuleNotFoundError as e:  # the train extra's modules, without torch\n"
        "            if e.name not in ('torch', 'onnx'):\n"
        "                raise\n"
        "bad = [m for m in ('mujoco', 'mink') if m in sys.modules]\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"core imported {out.stdout.strip()}"


def test_public_names_are_importable_from_core():
    import core

    names = [
        "Grid", "Belief", "IdealProbe", "PartialTruth", "update_weights", "explore",
        "make_strategy", "STRATEGIES", "jaccard", "best_single", "oracle_weights",
        "upper_bounds", "surface_voxels", "approach_vector", "start_voxel", "traverse",
        "Observation", "Outcome", "Probe", "ObjectMesh", "load_object", "load_mesh",
        "resolve_object", "ground_truth_voxels", "render_depth_view", "generate_hypotheses",
        "save_hypotheses", "load_hypotheses", "prepare",
    ]  # fmt: skip
    missing = [n for n in names if not hasattr(core, n)]
    assert not missing
    assert set(names) <= set(core.__all__)
    with pytest.raises(AttributeError):
        core.no_such_name  # noqa: B018
