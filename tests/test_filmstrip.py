"""The film strip (shape_touches.png): the error X-ray's colours by hand, the columns it
shows, and that a run hands it the projected shape of every touch."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from core.cli import main
from core.experiments import plots
from core.experiments.config import RunConfig
from core.experiments.inputs import Resolver
from core.experiments.plots import _FALSE, _MISSED, _RIGHT, error_xray, strip_touches


def test_error_xray_mixes_the_shares_along_each_view():
    g = np.zeros((3, 2, 2), bool)
    p = np.zeros((3, 2, 2), bool)
    g[:, 0, 0] = True  # pixel (0, 0) seen along x: truth on all three voxels
    p[:2, 0, 0] = True  # ... projected on two of them: 2 right, 1 missed
    p[:, 1, 1] = True  # pixel (1, 1): three false voxels, no truth
    img = error_xray(p, g, axis=0)
    assert img.shape == (2, 2, 3)
    np.testing.assert_allclose(img[0, 0], (2 * _RIGHT + _MISSED) / 3)
    np.testing.assert_allclose(img[1, 1], _FALSE)
    np.testing.assert_array_equal(img[0, 1], [1.0, 1.0, 1.0])  # neither shape: white
    np.testing.assert_array_equal(img[1, 0], [1.0, 1.0, 1.0])
    # seen along z, pixel (x, y): one voxel each
    img_z = error_xray(p, g, axis=2)
    assert img_z.shape == (3, 2, 3)
    np.testing.assert_allclose(img_z[2, 0], _MISSED)
    np.testing.assert_allclose(img_z[0, 0], _RIGHT)


def test_strip_touches_shows_every_touch_or_an_even_spread_with_both_ends():
    assert strip_touches(3) == [0, 1, 2, 3]
    assert strip_touches(15) == list(range(16))
    many = strip_touches(100)
    assert len(many) == 16 and many[0] == 0 and many[-1] == 100
    assert np.all(np.diff(many) >= 6) and np.all(np.diff(many) <= 7)


def test_a_run_draws_the_projected_shape_of_every_touch(tmp_path, monkeypatch):
    seen = {}

    def capture(path, truth, shapes, jaccard, lines=None, notes=None, title=""):
        seen.update(path=path, shapes=dict(shapes), jaccard=list(jaccard), lines=dict(lines))
        seen["notes"] = dict(notes)

    monkeypatch.setattr(plots, "touch_strip", capture)
    out = tmp_path / "run"
    code = main(["run", "--object", "box", "--resolution", "16", "--n", "12", "--touches", "4",
                 "--no-bounds", "--quiet", "--out", str(out)])  # fmt: skip
    assert code == 0
    assert seen["path"] == out / "shape_touches.png"
    assert sorted(seen["shapes"]) == [0, 1, 2, 3, 4]
    h = np.load(out / "weights.npz")["weights"]
    # touch 0's shape from the recorded weights (later ones have warped hypotheses)
    inp = Resolver(RunConfig(object="box", resolution=16, n=12)).inputs()
    hyp = np.asarray(inp.hypotheses, dtype=np.float64).reshape(12, -1)
    first = (h[0] @ hyp / h[0].sum() >= 0.5).reshape(16, 16, 16)
    np.testing.assert_array_equal(seen["shapes"][0], first)
    jac = [float(j) for j in seen["jaccard"]]
    g = np.asarray(inp.ground_truth, dtype=bool)
    for t, shape in seen["shapes"].items():  # each column's shape has the curve's Jaccard
        assert np.count_nonzero(shape & g) / np.count_nonzero(shape | g) == pytest.approx(jac[t])
    assert sorted(seen["lines"]) == [1, 2, 3, 4]
    obs = np.load(out / "observations.npz")
    for t, (start, end, contact) in seen["lines"].items():  # what each touch observed
        assert len(start) == 3
        if obs["contact_voxel"][t - 1][0] >= 0:
            assert contact and end == obs["contact_voxel"][t - 1].tolist()
        else:
            assert not contact and end == obs["path_voxels"][obs["path_offsets"][t] - 1].tolist()


def test_a_touch_without_contact_ends_its_line_where_its_path_ended():
    from core.experiments.run import strip_line
    from core.explore import TouchRecord
    from core.observation import Observation

    path = np.array([[5, 0, 3], [5, 1, 3], [5, 2, 3]], dtype=np.int64)
    obs = Observation(path_voxels=path, contact_voxel=None, outcome="obstructed")
    record = TouchRecord(
        touch=1, strategy="variance", probe="physical", outcome="obstructed", target=[5, 9, 3],
        approach=[0.0, 1.0, 0.0], start=[5, 0, 3], contact_voxel=None, n_path_voxels=3,
        jaccard=0.5, global_entropy=1.0, select_s=0.0, probe_s=0.0, update_s=0.0, retries=0,
        conflicts=0, observation=obs,
    )  # fmt: skip
    assert strip_line(record) == ([5, 0, 3], [5, 2, 3], False)
    empty = Observation(path_voxels=np.zeros((0, 3), np.int64), contact_voxel=None,
                        outcome="obstructed")  # fmt: skip
    assert strip_line(replace(record, observation=empty)) == ([5, 0, 3], None, False)


def test_a_line_is_clipped_to_its_panel():
    from core.experiments.plots import _clip_segment

    # from outside the 10 x 10 panel ([-0.5, 9.5]) to a contact inside it
    seg = _clip_segment(np.array([-5.5, 2.0]), np.array([4.5, 2.0]), (10, 10))
    np.testing.assert_allclose(seg, [[-0.5, 2.0], [4.5, 2.0]])
    # a diagonal through a corner region: enters at y = -0.5
    seg = _clip_segment(np.array([0.0, -4.5]), np.array([4.0, 3.5]), (10, 10))
    np.testing.assert_allclose(seg, [[2.0, -0.5], [4.0, 3.5]])
    assert _clip_segment(np.array([12.0, 0.0]), np.array([15.0, 3.0]), (10, 10)) is None
    assert _clip_segment(np.array([3.0, 20.0]), np.array([3.0, 12.0]), (10, 10)) is None


def test_the_strip_drawn_from_the_files_is_the_one_the_run_drew(tmp_path, monkeypatch):
    from core.experiments import replay

    drawn = []

    def capture(path, truth, shapes, jaccard, lines=None, notes=None, title=""):
        drawn.append({"shapes": dict(shapes), "jaccard": list(jaccard), "lines": dict(lines),
                      "notes": dict(notes)})  # fmt: skip

    monkeypatch.setattr(plots, "touch_strip", capture)
    monkeypatch.setattr(replay, "touch_strip", capture)
    out = tmp_path / "run"
    assert main(["run", "--object", "box", "--resolution", "16", "--n", "12", "--touches", "4",
                 "--no-bounds", "--quiet", "--out", str(out)]) == 0  # fmt: skip
    replay.strip_from_files(out, tmp_path / "again.png")
    live, files = drawn
    assert sorted(live["shapes"]) == sorted(files["shapes"]) == [0, 1, 2, 3, 4]
    for t in live["shapes"]:
        np.testing.assert_array_equal(live["shapes"][t], files["shapes"][t])
    assert live["jaccard"] == files["jaccard"]
    assert {t: (list(s), e, c) for t, (s, e, c) in live["lines"].items()} == files["lines"]
    assert live["notes"] == files["notes"]
