"""A run's beliefs rebuilt from its files: the projected shape after every touch has the
run's own Jaccard, exactly, warps included; a folder whose files disagree is one line."""

from __future__ import annotations

import json

import numpy as np
import pytest

from core.cli import main
from core.errors import ResultsError
from core.experiments.replay import projected_shapes, run_beliefs, run_inputs
from core.metrics import jaccard


@pytest.fixture(scope="module")
def warped_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("replay") / "run"
    code = main(["run", "--object", "box", "--resolution", "16", "--n", "12", "--touches", "5",
                 "--no-bounds", "--no-plots", "--quiet", "--out", str(out)])  # fmt: skip
    assert code == 0
    return out


def test_the_replayed_shapes_have_the_runs_jaccard_curve(warped_run):
    s = json.loads((warped_run / "summary.json").read_text())
    assert s["config"]["warp"] > 0  # the default warps: the hypotheses change touch by touch
    g = np.asarray(run_inputs(warped_run).ground_truth)
    shapes = projected_shapes(warped_run)
    assert len(shapes) == len(s["jaccard"]) == 6
    assert [jaccard(p, g) for p in shapes] == s["jaccard"]
    beliefs = list(run_beliefs(warped_run))
    np.testing.assert_array_equal(beliefs[-1].weights, s["final_weights"])
    assert not np.array_equal(beliefs[-1].hypotheses, beliefs[0].hypotheses)  # warped


def test_weights_that_do_not_match_the_touches_are_one_line(warped_run, tmp_path):
    import shutil

    broken = tmp_path / "broken"
    shutil.copytree(warped_run, broken)
    w = np.load(broken / "weights.npz")["weights"]
    np.savez(broken / "weights.npz", weights=w[:-1])
    with pytest.raises(
        ResultsError, match=r"5 rows of weights \(weights.npz\) for 5 touches \(touches.csv\)"
    ):
        projected_shapes(broken)


def test_a_strip_from_files_refuses_a_run_its_files_do_not_rebuild(warped_run, tmp_path):
    import shutil

    from core.experiments.replay import strip_from_files

    assert strip_from_files(warped_run, tmp_path / "ok.png").read_bytes()[:4] == b"\x89PNG"
    changed = tmp_path / "changed"
    shutil.copytree(warped_run, changed)
    s = json.loads((changed / "summary.json").read_text())
    s["jaccard"][3] += 0.01  # a curve these weights and warps do not give
    (changed / "summary.json").write_text(json.dumps(s))
    with pytest.raises(ResultsError, match=r"does not rebuild this run.*after touch 3"):
        strip_from_files(changed, tmp_path / "no.png")
    assert not (tmp_path / "no.png").exists()
    # the beliefs themselves are checked: touches 0-2 are given, touch 3 is refused
    beliefs = run_beliefs(changed)
    assert len([next(beliefs) for _ in range(3)]) == 3
    with pytest.raises(ResultsError, match=r"does not rebuild this run.*after touch 3"):
        next(beliefs)
    with pytest.raises(ResultsError, match=r"after touch 3"):
        projected_shapes(changed)


def test_a_warped_run_written_before_the_warp_column_is_replayed_the_same(warped_run, tmp_path):
    # runs made before touches.csv had `warped_hypotheses` (the studies' folders of 2026-12-22)
    # warped on every contact whose update ran; without that column the replay once applied
    # no warp at all and gave other shapes without a word
    import csv
    import shutil

    old = tmp_path / "old"
    shutil.copytree(warped_run, old)
    with (old / "touches.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert any(r["warped_hypotheses"] for r in rows)
    columns = [c for c in rows[0] if c != "warped_hypotheses"]
    with (old / "touches.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=columns, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    g = np.asarray(run_inputs(old).ground_truth)
    s = json.loads((old / "summary.json").read_text())
    assert [jaccard(p, g) for p in projected_shapes(old)] == s["jaccard"]
    new_end = list(run_beliefs(warped_run))[-1].hypotheses
    np.testing.assert_array_equal(list(run_beliefs(old))[-1].hypotheses, new_end)


def _spoil(name, how, folder):
    path = folder / name
    if how == "bytes":
        path.write_bytes(b"\x00\xff not a results file")
    elif how == "missing":
        path.unlink()
    elif how == "npy":
        np.save(folder / "x.npy", np.zeros(3))
        (folder / "x.npy").rename(path)
    elif how == "no key":
        np.savez(path, other=np.zeros(3))
    elif how == "short row":
        lines = path.read_text().splitlines()
        path.write_text("\n".join([*lines[:2], "1,2", *lines[3:]]) + "\n")
    elif how == "renamed column":
        path.write_text(path.read_text().replace("contact_voxel", "contact", 1))


@pytest.mark.parametrize(
    ("name", "how", "said"),
    [
        ("touches.csv", "bytes", r"touches.csv: unreadable results file \('utf-8' codec"),
        ("touches.csv", "short row", r"touches.csv: row 3 has 2 cells, expected \d+$"),
        ("touches.csv", "renamed column", r"touches.csv: no column contact_voxel"),
        ("weights.npz", "bytes", r"weights.npz: unreadable weights \(not an .npz file\)$"),
        ("weights.npz", "missing", r"weights.npz: no such file \(the run's weights\)$"),
        ("weights.npz", "npy", r"weights.npz: unreadable weights \(an .npy array, not an .npz\)"),
        ("weights.npz", "no key", r"weights.npz: unreadable weights \(no weights in it\)$"),
        ("observations.npz", "bytes", r"observations.npz: unreadable observations \(not an"),
        ("observations.npz", "no key", r"observations.npz: unreadable observations \(no path_"),
    ],
)
def test_a_spoilt_run_file_is_one_line_naming_it(warped_run, tmp_path, name, how, said):
    # each was a traceback (UnicodeDecodeError, AttributeError, numpy's "pickled data"
    # advice) from report --looks --from-files and bench/look_at_run.py
    import shutil

    from core.experiments.replay import strip_from_files

    spoilt = tmp_path / "spoilt"
    shutil.copytree(warped_run, spoilt)
    _spoil(name, how, spoilt)
    with pytest.raises(ResultsError, match=said) as e:
        strip_from_files(spoilt, tmp_path / "no.png")
    assert "\n" not in str(e.value) and not (tmp_path / "no.png").exists()
