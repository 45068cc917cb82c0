"""``tactile-glances run --like FOLDER``: a finished run again, as it ran, with its pictures."""

from __future__ import annotations

import json

import pytest
import trimesh

from core.cli import main
from core.errors import ConfigError
from core.experiments.like import config_like, recorded_config

SMALL = ["--resolution", "16", "--n", "12", "--touches", "3", "--no-bounds", "--quiet"]


@pytest.fixture(scope="module")
def plain_run(tmp_path_factory):
    """A run without pictures and with options away from the defaults."""
    out = tmp_path_factory.mktemp("like") / "first"
    args = ["run", "--object", "box", *SMALL, "--strategy", "entropy", "--warp", "0",
            "--update", "least-change", "--no-plots", "--seed", "3", "--out", str(out)]  # fmt: skip
    assert main(args) == 0
    return out


def _summary(folder):
    return json.loads((folder / "summary.json").read_text())


def _old_run(run, folder, missing):
    """A copy of ``run``'s summary in ``folder`` without the config keys ``missing`` (a run
    from before those options existed); returns the summary written."""
    folder.mkdir()
    s = _summary(run)
    for key in missing:
        s["config"].pop(key)
    (folder / "summary.json").write_text(json.dumps(s))
    return s


def test_like_runs_the_same_run_again_with_its_pictures(plain_run, tmp_path):
    again = tmp_path / "again"
    assert main(["run", "--like", str(plain_run), "--quiet", "--out", str(again)]) == 0
    a, b = _summary(plain_run), _summary(again)
    assert b["jaccard"] == a["jaccard"]  # the same touches: same options, same seed
    changed = {k for k in a["config"] if a["config"][k] != b["config"].get(k)}
    assert changed == {"plots"} and b["config"]["plots"] is True
    assert b["config"]["strategy"] == "entropy" and b["config"]["seed"] == 3
    assert (again / "shape_final.png").is_file() and not (plain_run / "shape_final.png").exists()
    assert (again / "touches.csv").read_text().splitlines()[0] == (
        plain_run / "touches.csv"
    ).read_text().splitlines()[0]


def test_options_given_with_like_change_the_recorded_ones(plain_run, tmp_path):
    out = tmp_path / "changed"
    # --no-plots at its recorded value and --touches 1: the command line wins, at any value
    args = ["run", "--like", str(plain_run), "--touches", "1", "--no-plots", "--quiet",
            "--out", str(out)]  # fmt: skip
    assert main(args) == 0
    s = _summary(out)
    assert len(s["jaccard"]) == 2 and s["config"]["plots"] is False
    assert s["config"]["update"] == "least-change"  # the rest as recorded
    assert s["jaccard"][:2] == _summary(plain_run)["jaccard"][:2]


def test_like_tells_what_is_wrong_in_one_line(plain_run, tmp_path, capsys):
    cases = [
        (["--like", str(tmp_path / "nowhere")], "no finished run there"),
        (["--like", str(plain_run), "--object", "mug"], "not allowed with"),
    ]
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "summary.json").write_text('{"config": 3')
    cases.append((["--like", str(bad)], "not a readable summary"))
    other = tmp_path / "other"
    other.mkdir()
    (other / "summary.json").write_text('{"jaccard": [0.5]}')
    cases.append((["--like", str(other)], "has no 'config' table"))
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    (sweep / "sweep.json").write_text("{}")
    cases.append((["--like", str(sweep)], f"a sweep folder; give one of its runs, {sweep}/runs"))
    unfinished = tmp_path / "unfinished"
    unfinished.mkdir()
    (unfinished / "progress.json").write_text("{}")
    cases.append((["--like", str(unfinished)], "an unfinished run (progress.json, no summary"))
    for args, message in cases:
        out = tmp_path / "out"
        try:
            code = main(["run", *args, "--quiet", "--out", str(out)])
        except SystemExit as exc:  # argparse's own errors
            code = exc.code
        err = capsys.readouterr().err.strip()
        assert code != 0 and message in err, (args, err)
        assert len(err.splitlines()) == 1 and "Traceback" not in err
        assert not (out / "summary.json").exists()


def test_like_refuses_a_mesh_that_changed_since(tmp_path, capsys):
    mesh = tmp_path / "block.stl"
    trimesh.creation.box((0.06, 0.04, 0.05)).export(mesh)
    first = tmp_path / "first"
    assert main(["run", "--mesh", str(mesh), *SMALL, "--no-plots", "--out", str(first)]) == 0
    trimesh.creation.box((0.05, 0.05, 0.05)).export(mesh)  # another object under the same name
    code = main(["run", "--like", str(first), "--quiet", "--out", str(tmp_path / "again")])
    err = capsys.readouterr().err
    assert code != 0 and "is not the one that run used" in err and str(mesh) in err


def test_config_like_reads_what_an_old_run_meant(plain_run, tmp_path):
    # a summary from before --warp and --score existed: their absence meant no warp and the
    # thesis's target rule (core.experiments.results.LEGACY_VALUES), not today's defaults
    old = tmp_path / "old"
    _old_run(plain_run, old, ("warp", "score"))
    assert "warp" not in recorded_config(old)
    config = config_like(old)
    assert config.warp == 0.0 and config.score == "target" and config.plots is True
    assert config.update == "least-change"  # what it recorded
    with pytest.raises(ConfigError, match="no finished run"):
        config_like(tmp_path / "missing")


def test_an_ideal_run_from_before_the_fingertips_speed_option_runs_again(plain_run, tmp_path):
    # without approach_speed / waypoint_spacing a run meant the fingertip's old motion
    # (LEGACY_VALUES); on the ideal probe that motion is unused, and read as an option set
    # away from its default it made `--like` refuse the run as "options it would ignore"
    old = tmp_path / "old"
    s = _old_run(plain_run, old, ("approach_speed", "waypoint_spacing"))
    again = tmp_path / "again"
    assert main(["run", "--like", str(old), "--no-plots", "--out", str(again)]) == 0
    assert _summary(again)["jaccard"] == _summary(plain_run)["jaccard"]
    physical = dict(s, config=dict(s["config"], probe="physical"))
    (old / "summary.json").write_text(json.dumps(physical))
    assert config_like(old).physical.approach_speed == 0.04  # what its absence meant there


def test_a_run_made_like_one_whose_curve_it_does_not_repeat_says_so(plain_run, tmp_path, capsys):
    import shutil

    # a recorded run whose curve today's code does not give (as after a change to the loop)
    changed = tmp_path / "recorded"
    shutil.copytree(plain_run, changed)
    s = _summary(changed)
    s["jaccard"][2] += 0.01
    (changed / "summary.json").write_text(json.dumps(s))
    again = tmp_path / "again"
    capsys.readouterr()
    assert main(["run", "--like", str(changed), "--quiet", "--out", str(again)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "warning" in err[0] and "differs from touch 2 on" in err[0], err
    # the unchanged run repeats its curve: no warning; nor where an option given changes it
    assert main(["run", "--like", str(plain_run), "--quiet", "--out", str(tmp_path / "b")]) == 0
    assert main(["run", "--like", str(changed), "--seed", "4", "--quiet",
                 "--out", str(tmp_path / "c")]) == 0  # fmt: skip
    assert capsys.readouterr().err.strip() == ""
