"""Hypothesis files: round trip and validation with clear errors."""

from __future__ import annotations

import numpy as np
import pytest

from core.errors import GridError, HypothesisError
from core.grid import Grid
from core.hypotheses import HypothesisSet, load_hypotheses, save_hypotheses
from core.view import DepthView, default_camera

G = Grid.cube(6, (0.01, -0.02, 0.03), 0.005)


def _h(n=3, seed=0):
    return np.random.default_rng(seed).random((n, 6, 6, 6)).astype(np.float32)


def _view():
    occ = np.zeros(G.shape, bool)
    occ[2, 2, 2] = True
    free = np.zeros(G.shape, bool)
    free[0] = True
    cam = default_camera(G.bounds)
    return DepthView(cam, np.full((4, 4), np.nan), np.zeros((0, 3)), occ, free)


def test_round_trip_with_view(tmp_path):
    h = _h()
    path = save_hypotheses(tmp_path / "h.npz", h, G, _view())
    hs = load_hypotheses(path, grid=G)
    assert isinstance(hs, HypothesisSet) and hs.n == 3
    assert np.array_equal(hs.hypotheses, h) and hs.hypotheses.dtype == np.float32
    assert hs.grid.is_close(G)
    assert hs.view_occupied[2, 2, 2] and hs.view_occupied.sum() == 1
    assert hs.view_free.sum() == 36
    with np.load(path) as d:
        assert np.allclose(d["origin"], G.origin) and float(d["pitch"]) == G.pitch
    # the grid comes from the file when none is expected
    assert load_hypotheses(path).grid.is_close(G)


def test_suffix_added_and_npy_needs_a_grid(tmp_path):
    assert save_hypotheses(tmp_path / "h", _h(), G).name == "h.npz"
    np.save(tmp_path / "raw.npy", _h(2))
    with pytest.raises(GridError, match=r"raw.npy: a .npy file holds no grid; save the hyp"):
        load_hypotheses(tmp_path / "raw.npy")  # the command line has no way to give one
    hs = load_hypotheses(tmp_path / "raw.npy", grid=G)
    assert hs.n == 2 and hs.view_occupied is None
    np.save(tmp_path / "bool.npy", _h(2) > 0.5)
    assert load_hypotheses(tmp_path / "bool.npy", grid=G).hypotheses.dtype == np.float32


def test_missing_unreadable_and_missing_keys(tmp_path):
    with pytest.raises(HypothesisError, match="nope.npz: no such"):
        load_hypotheses(tmp_path / "nope.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip file")
    with pytest.raises(HypothesisError, match="junk.npz: not an .npz or .npy file"):
        load_hypotheses(tmp_path / "junk.npz")
    np.savez(tmp_path / "nokeys.npz", hypotheses=_h())
    with pytest.raises(HypothesisError, match="missing key.*origin"):
        load_hypotheses(tmp_path / "nokeys.npz")


@pytest.mark.parametrize(
    ("array", "match"),
    [
        (np.zeros((6, 6, 6), np.float32), "N, R, R, R"),
        (np.full((2, 6, 6, 6), np.nan, np.float32), "NaN"),
        (np.full((2, 6, 6, 6), 1.5, np.float32), r"\[0, 1\]"),
        (np.full((2, 6, 6, 6), -0.1, np.float64), r"\[0, 1\]"),
        (np.zeros((2, 6, 6, 6), np.complex64), "dtype"),
    ],
)
def test_bad_contents(tmp_path, array, match):
    np.savez(tmp_path / "bad.npz", hypotheses=array, origin=np.zeros(3), pitch=0.01)
    with pytest.raises(HypothesisError, match=match) as e:
        load_hypotheses(tmp_path / "bad.npz")
    assert "bad.npz" in str(e.value)
    with pytest.raises((HypothesisError, GridError)):
        save_hypotheses(tmp_path / "out.npz", array, G)


def test_grid_mismatch(tmp_path):
    path = save_hypotheses(tmp_path / "h.npz", _h(), G)
    other = Grid.cube(6, (0.01, -0.02, 0.03), 0.006)
    with pytest.raises(GridError, match="h.npz.*pitch"):
        load_hypotheses(path, grid=other)
    with pytest.raises(GridError, match=r"expected shape \(7, 7, 7\)"):
        load_hypotheses(path, grid=Grid.cube(7, G.origin, G.pitch))
    np.save(tmp_path / "small.npy", _h(2))
    with pytest.raises(GridError, match="small.npy"):
        load_hypotheses(tmp_path / "small.npy", grid=Grid.cube(8, G.origin, G.pitch))
    np.savez(tmp_path / "badgrid.npz", hypotheses=_h(), origin=np.zeros(2), pitch=0.01)
    with pytest.raises(HypothesisError, match="origin"):
        load_hypotheses(tmp_path / "badgrid.npz")
    np.savez(tmp_path / "neg.npz", hypotheses=_h(), origin=np.zeros(3), pitch=-0.01)
    with pytest.raises(GridError, match="neg.npz"):
        load_hypotheses(tmp_path / "neg.npz")


@pytest.mark.parametrize(
    ("key", "value", "held"),
    [
        ("pitch", np.array("abc"), "<U3"),
        ("pitch", np.complex128(0.01 + 1j), "complex128"),  # not silently 0.01
        ("origin", np.array(["0", "0", "0"]), "<U1"),
        ("view_occupied", np.full(G.shape, "x"), "<U1"),
    ],
)
def test_a_grid_or_view_that_holds_no_numbers_is_a_one_line_error(tmp_path, key, value, held):
    members = {"hypotheses": _h(), "origin": np.zeros(3), "pitch": 0.01, key: value}
    np.savez(tmp_path / "text.npz", **members)
    with pytest.raises(HypothesisError) as e:
        load_hypotheses(tmp_path / "text.npz")
    assert str(
        e.value
    ) == f"{tmp_path / 'text.npz'}: {key} holds {held} values, expected numbers " + (
        "() metres" if key == "pitch" else "(3,) metres" if key == "origin" else "(R, R, R) bool"
    )


def test_pickled_object_arrays_are_a_one_line_error(tmp_path):
    objects = np.empty(2, dtype=object)
    objects[:] = [np.zeros((2, 2, 2)), "not a hypothesis"]
    np.savez(tmp_path / "pickled.npz", hypotheses=objects, origin=np.zeros(3), pitch=0.01)
    with pytest.raises(HypothesisError, match=r"pickled.npz: 'hypotheses' holds pickled Python"):
        load_hypotheses(tmp_path / "pickled.npz")
    np.save(tmp_path / "pickled.npy", objects, allow_pickle=True)
    with pytest.raises(HypothesisError, match=r"pickled.npy: holds pickled Python objects"):
        load_hypotheses(tmp_path / "pickled.npy", grid=G)
    # the message is one line and names what was expected
    try:
        load_hypotheses(tmp_path / "pickled.npz")
    except HypothesisError as exc:
        assert "\n" not in str(exc) and "numeric" in str(exc)


def test_a_file_that_is_neither_npz_nor_npy_is_named_for_what_it_is(tmp_path):
    # numpy calls any file without a zip or NPY header "pickled (object) data"; the
    # message says what the file is not instead
    (tmp_path / "text.npz").write_text("hypotheses = [0, 1]\n")
    (tmp_path / "empty.npy").write_bytes(b"")
    for name in ("text.npz", "empty.npy"):
        with pytest.raises(HypothesisError, match=rf"{name}: not an .npz or .npy file") as err:
            load_hypotheses(tmp_path / name, grid=G)
        assert "\n" not in str(err.value) and "pickled" not in str(err.value)
    # a truncated archive still has the zip header: numpy's own reason, on one line
    good = tmp_path / "good.npz"
    np.savez(good, hypotheses=_h(), origin=np.zeros(3), pitch=0.01)
    (tmp_path / "cut.npz").write_bytes(good.read_bytes()[:40])
    with pytest.raises(HypothesisError, match=r"cut.npz: unreadable as .npz/.npy"):
        load_hypotheses(tmp_path / "cut.npz")
