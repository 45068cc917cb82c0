"""Bad input: every kind of mistake is a one-line error naming the value, exit code 2, and
nothing already in the output folder changes (issue: bad input never crashes, lies or
overwrites). Options are checked before any work, on the command line and in TOML alike."""

from __future__ import annotations

import json
import os
import platform

import numpy as np
import pytest

from core.cli import main
from core.errors import ConfigError

SMALL = ["--resolution", "16", "--n", "8", "--touches", "1", "--no-plots", "--quiet"]

RUN_CASES = [
    # non-finite and out-of-range numbers (one per kind of option)
    (["--probe", "physical", "--base-yaw", "nan"], "--base-yaw"),
    (["--probe", "physical", "--base-yaw", "inf"], "--base-yaw"),
    (["--probe", "physical", "--fk-offset-mm", "inf"], "--fk-offset-mm"),
    (["--probe", "physical", "--fk-offset-mm", "1e6"], "--fk-offset-mm"),
    (["--probe", "physical", "--encoder-noise-deg", "inf"], "--encoder-noise-deg"),
    (["--probe", "physical", "--force-noise", "inf"], "--force-noise"),
    (["--probe", "physical", "--force-threshold", "inf"], "--force-threshold"),
    (["--probe", "physical", "--cusum-drift", "inf"], "--cusum-drift"),
    (["--probe", "physical", "--latency-steps", "100000000"], "--latency-steps"),
    (["--hypotheses-seed", "-1"], "--hypotheses-seed"),
    (["--seed", "-3"], "--seed"),
    (["--step-size", "nan"], "--step-size"),
    (["--tip-radius", "-0.01"], "--tip-radius"),
    (["--patch-radius", "inf"], "--patch-radius"),
    (["--coacd-timeout", "nan"], "--coacd-timeout"),
    # accepted before, then a run that never ends (a µm/s approach, a nanometre waypoint
    # step) or an error in the simulator's own words (a 1 nm fingertip, no parts at all)
    (["--probe", "physical", "--approach-speed", "1e-6"], "--approach-speed: got 1e-06"),
    (["--probe", "physical", "--waypoint-spacing", "1e-9"], "--waypoint-spacing: got 1e-09"),
    (["--probe", "physical", "--tip-radius", "1e-9"], "--tip-radius: got 1e-09"),
    (["--probe", "physical", "--coacd-max-hulls", "0"], "--coacd-max-hulls: got 0"),
    (["--warp-cap", "3.3"], "must lie in (0, 3.297) voxels at --warp 2"),
    # sizes that cannot fit
    (["--n", "100000000"], "--n"),
    (["--resolution", "100000"], "--resolution"),
    (["--strategy", "entropy", "--bins", "1000000"], "--bins"),
]


@pytest.mark.parametrize("args, named", RUN_CASES)
def test_run_options_out_of_range_are_one_line_errors(args, named, tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("the user's own file")
    argv = ["run", "--object", "box", *SMALL, *args, "--out", str(out)]
    # later flags win in argparse: the bad value is the one given last
    code = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and named in err[0], err
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]
    assert (out / "notes.txt").read_text() == "the user's own file"


def test_memory_check_says_what_fits():
    from core.errors import ConfigError
    from core.experiments.config import RunConfig, memory_bytes

    n = 10_000
    r = 160
    config = RunConfig(object="box", n=n, resolution=r)
    if n * r**3 * config.bytes_per_hypothesis_voxel() <= memory_bytes():
        pytest.skip("this machine has room for the largest allowed run")
    with pytest.raises(ConfigError, match=r"--n 10000 at --resolution 160.*at most --n \d+ fits"):
        config.validate()
    # the entropy strategy's tables grow with its bins: 16 bins need 60 more bytes a voxel
    per3 = RunConfig(object="box", strategy="entropy").bytes_per_hypothesis_voxel()
    per16 = RunConfig(object="box", strategy="entropy", bins=16).bytes_per_hypothesis_voxel()
    assert per16 - per3 == 4 * (16 - 1) + 8 - 4 * (3 - 1)
    fits = memory_bytes() // (40**3 * per16)
    big = RunConfig(object="box", strategy="entropy", bins=16, n=min(10_000, fits + 1))
    if fits + 1 <= 10_000:
        with pytest.raises(ConfigError, match=r"with --bins 16.*at most --n"):
            big.validate()


def test_hypotheses_command_checks_its_numbers(tmp_path, capsys):
    code = main(["hypotheses", "--object", "box", "--seed", "-1", "--out", str(tmp_path / "h.npz")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--seed" in err[0]
    assert not (tmp_path / "h.npz").exists()


TOML_CASES = [
    ("touches = 2.7\n", "--touches"),
    ('touches = "two"\n', "--touches"),
    ("n = true\n", "--n"),
    ("resolution = {value = 20}\n", "--resolution"),
    ("strategies = []\n", "--strategies"),
    ('objects = ["box", "box"]\n', "--objects"),
    ("seeds = [0, 0]\n", "--seeds"),
    ("no-plots = 3\n", "no-plots"),
]


@pytest.mark.parametrize("text, named", TOML_CASES)
def test_sweep_toml_of_the_wrong_type_is_a_one_line_error(text, named, tmp_path, capsys):
    cfg = tmp_path / "s.toml"
    key = text.split("=")[0].strip()
    defaults = {"objects": '["box"]', "resolution": "16", "n": "8", "touches": "1"}
    body = text + "".join(f"{k} = {v}\n" for k, v in defaults.items() if k != key)
    cfg.write_text(body)
    out = tmp_path / "sweep"
    code = main(["sweep", "--config", str(cfg), "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and named in err[0], err
    assert not (out / "runs").exists()


def test_toml_switches_work_by_their_flag_name(tmp_path, capsys):
    cfg = tmp_path / "s.toml"
    cfg.write_text('objects = ["box"]\nresolution = 16\nn = 8\ntouches = 1\nno-plots = true\n'
                   'progress = false\nbounds = false\n')  # fmt: skip
    out = tmp_path / "sweep"
    assert main(["sweep", "--config", str(cfg), "--out", str(out)]) == 0
    runs = list((out / "runs").iterdir())
    assert len(runs) == 1 and not list(runs[0].glob("*.png"))  # no-plots = true took effect


# ---------------------------------------------------------------------- output folders
def _err_line(capsys):
    return capsys.readouterr().err.strip().splitlines()


def test_a_folder_of_the_users_own_files_is_refused_untouched(tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "touches.csv").write_text("my own table\n")
    (out / "weights.npz").write_bytes(b"my own weights")
    code = main(["run", "--object", "box", *SMALL, "--out", str(out)])
    err = _err_line(capsys)
    assert code == 2 and len(err) == 1 and "not a run's" in err[0]
    assert (out / "touches.csv").read_text() == "my own table\n"
    assert (out / "weights.npz").read_bytes() == b"my own weights"
    assert sorted(p.name for p in out.iterdir()) == ["touches.csv", "weights.npz"]


@pytest.mark.parametrize("kind", ["under a file", "name too long"])
def test_unwritable_output_folders_are_one_line_errors(kind, tmp_path, capsys):
    if kind == "under a file":
        (tmp_path / "f").write_text("x")
        out = tmp_path / "f" / "run"
    else:
        out = tmp_path / ("r" * 300)
    code = main(["run", "--object", "box", *SMALL, "--out", str(out)])
    err = _err_line(capsys)
    assert code == 2 and len(err) == 1 and "cannot write" in err[0] or "not a folder" in err[0]


def test_run_and_sweep_folders_are_not_interchangeable(tmp_path, capsys):
    sweep = tmp_path / "sweep"
    args = ["--resolution", "16", "--n", "8", "--touches", "1", "--no-plots", "--no-bounds"]
    assert main(["sweep", "--objects", "box", *args, "--out", str(sweep), "--no-progress"]) == 0
    capsys.readouterr()
    assert main(["run", "--object", "box", *SMALL, "--out", str(sweep)]) == 2
    assert "sweep folder" in _err_line(capsys)[0]
    run = tmp_path / "run"
    assert main(["run", "--object", "box", *SMALL, "--out", str(run)]) == 0
    capsys.readouterr()
    assert main(["sweep", "--objects", "box", *args, "--out", str(run), "--no-progress"]) == 2
    err = _err_line(capsys)
    assert len(err) == 1 and "run folder" in err[0]
    assert not (run / "runs").exists() and not (run / "sweep.json").exists()
    # a user's runs.csv in a folder with no sweep.json was replaced by the sweep's index
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "runs.csv").write_text("my,own\n")
    assert main(["sweep", "--objects", "box", *args, "--out", str(mine), "--no-progress"]) == 2
    assert _err_line(capsys) == [
        f"tactile-glances sweep: error: {mine / 'runs.csv'}: not a sweep's index (no "
        "sweep.json beside it); not overwriting it: choose another --out or move it away"
    ]
    assert (mine / "runs.csv").read_text() == "my,own\n" and not (mine / "runs").exists()
    assert main(["sweep", "--objects", "box", *args, "--out", str(sweep), "--no-progress"]) == 0


def test_two_runs_into_one_folder_at_once(tmp_path):
    import subprocess
    import sys
    import time

    out = tmp_path / "both"
    cmd = [sys.executable, "-m", "core.cli", "run", "--object", "box", "--resolution", "16",
           "--n", "8", "--touches", "4", "--no-plots", "--quiet", "--out", str(out)]  # fmt: skip
    first = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while not (out / ".claim").exists() and first.poll() is None and time.time() < deadline:
        time.sleep(0.01)
    second = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    first_out, _ = first.communicate(timeout=300)
    assert first.returncode == 0 and "run done" in first_out
    if (out / "summary.json").is_file() and second.returncode == 0:
        # the first had finished before the second looked: it found the run already done
        assert "already done" in second.stdout
    else:
        lines = second.stderr.strip().splitlines()
        assert second.returncode == 2 and len(lines) == 1 and "in use by another run" in lines[0]
    assert json.loads((out / "summary.json").read_text())["config"]["touches"] == 4
    assert not (out / ".claim").exists()


def test_a_finished_run_folder_with_a_report_in_it_is_still_a_run_folder(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "--object", "box", *SMALL, "--out", str(out)]) == 0
    (out / "report.md").write_text("the user's notes")
    assert main(["run", "--object", "box", *SMALL, "--out", str(out)]) == 0
    assert "already done" in capsys.readouterr().out
    assert main(["run", "--object", "box", *SMALL, "--force", "--out", str(out)]) == 0
    assert (out / "report.md").read_text() == "the user's notes"


def test_a_stale_claim_is_taken_over(tmp_path):
    out = tmp_path / "stale"
    out.mkdir()
    (out / ".claim").write_text(json.dumps({"pid": 2**22 + 12345, "host": platform.node()}))
    assert main(["run", "--object", "box", *SMALL, "--out", str(out)]) == 0
    assert (out / "summary.json").is_file() and not (out / ".claim").exists()


def test_results_files_follow_the_umask(tmp_path):
    import os

    old = os.umask(0o022)
    try:
        out = tmp_path / "modes"
        assert main(["run", "--object", "box", *SMALL, "--out", str(out)]) == 0
    finally:
        os.umask(old)
    for name in ("summary.json", "touches.csv", "weights.npz"):
        assert (out / name).stat().st_mode & 0o777 == 0o644, name


# ---------------------------------------------------------------------- inputs
def _box_obj() -> str:
    import trimesh

    return trimesh.creation.box((0.05, 0.05, 0.05)).export(file_type="obj")


def test_a_mesh_with_a_nan_vertex_is_refused_naming_the_file_and_line(tmp_path, capsys):
    lines = _box_obj().splitlines()
    first_v = next(i for i, x in enumerate(lines) if x.startswith("v "))
    lines[first_v] = "v nan 0.025 0.025"
    path = tmp_path / "broken.obj"
    path.write_text("\n".join(lines) + "\n")
    code = main(["run", "--mesh", str(path), *SMALL, "--out", str(tmp_path / "out")])
    err = _err_line(capsys)
    assert code == 2 and len(err) == 1
    assert "broken.obj" in err[0] and f"line {first_v + 1}" in err[0] and "nan" in err[0]
    assert not (tmp_path / "out").exists()


def test_bytes_that_do_not_match_the_extension_say_what_they_look_like(tmp_path, capsys):
    import trimesh

    path = tmp_path / "box.obj"
    path.write_bytes(trimesh.creation.box((0.05, 0.05, 0.05)).export(file_type="stl"))
    code = main(["run", "--mesh", str(path), *SMALL, "--out", str(tmp_path / "out")])
    err = _err_line(capsys)
    assert code == 2 and len(err) == 1 and "box.obj" in err[0] and "look like STL" in err[0]


def test_a_hypotheses_grid_orders_of_magnitude_off_is_refused(tmp_path, capsys):
    import numpy as np

    h = tmp_path / "h.npz"
    assert main(["hypotheses", "--object", "box", "--n", "4", "--resolution", "12",
                 "--out", str(h)]) == 0  # fmt: skip
    data = dict(np.load(h))
    data["pitch"] = np.asarray(1000.0)  # 1 km voxels
    km = tmp_path / "km.npz"
    np.savez(km, **data)
    capsys.readouterr()
    code = main(["run", "--object", "box", "--hypotheses", str(km), "--touches", "1",
                 "--no-plots", "--out", str(tmp_path / "out")])  # fmt: skip
    err = _err_line(capsys)
    assert code == 2 and len(err) == 1 and "km.npz" in err[0] and "1000 m" in err[0]


@pytest.mark.parametrize(
    "args, named",
    [
        (["--sensing", "wrench", "--force-noise", "0.1"], "--force-noise"),
        (["--video"], "--video"),
        (["--fingertip", "floating"], "--fingertip"),
        (["--probe", "physical", "--track-object"], "--track-object"),
        (["--probe", "physical", "--cusum-drift", "0.2"], "--cusum-drift"),
        (["--patch-radius", "0.01"], "--patch-radius"),
    ],
)
def test_options_that_do_not_apply_are_refused(args, named, tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["run", "--object", "box", *SMALL, *args, "--out", str(out)])
    err = _err_line(capsys)
    assert code == 2 and len(err) == 1 and named in err[0] and "ignore" in err[0]
    assert not out.exists()


def test_the_report_never_lists_an_option_for_runs_it_did_not_apply_to():
    from core.experiments.config import DEFAULTS, options_note

    ideal = dict(DEFAULTS, object="box", probe="ideal", sensing="wrench", fingertip="floating")
    assert options_note([ideal]) == ""
    physical = dict(ideal, probe="physical")
    assert options_note([ideal, physical]) == "fingertip=floating, sensing=wrench"


def test_an_empty_out_and_a_bad_choice_are_one_line_errors(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for argv in (["run", "--object", "box", "--out", ""],
                 ["sweep", "--objects", "box", "--out", " "],
                 ["run", "--object", "box", "--strategy", "bogus", "--out", "x"],
                 ["report", ""], ["report", ".", "--looks", " "]):  # fmt: skip
        with pytest.raises(SystemExit) as exc:
            main(argv)
        err = _err_line(capsys)
        assert exc.value.code == 2 and len(err) == 1 and "error" in err[0], err
    assert list(tmp_path.iterdir()) == []  # nothing written into the current folder


def test_a_folder_that_cannot_be_written_is_one_line_before_any_work(tmp_path, capsys, monkeypatch):
    # as root a read-only folder is still writable, so the refusal of the OS is simulated
    import os

    real_open = os.open

    def refuse(path, flags, *args, **kwargs):
        if str(path).endswith(".claim"):
            raise PermissionError(13, "Permission denied", str(path))
        return real_open(path, flags, *args, **kwargs)

    monkeypatch.setattr(os, "open", refuse)
    out = tmp_path / "ro"
    code = main(["run", "--object", "box", *SMALL, "--out", str(out)])
    err = _err_line(capsys)
    assert code == 2 and len(err) == 1 and "cannot write" in err[0] and "Permission" in err[0]
    assert not any(out.iterdir())  # refused before the first touch: nothing written


@pytest.mark.parametrize("where", ["under a file", "a folder"])
def test_a_hypotheses_out_that_cannot_be_a_file_is_one_line_before_sampling(
    where, tmp_path, capsys, monkeypatch
):
    import core.hypotheses

    def no_sampling(*args, **kwargs):
        raise AssertionError("sampled before checking --out")

    monkeypatch.setattr(core.hypotheses, "prepare", no_sampling)
    if where == "under a file":
        (tmp_path / "f").write_text("mine")
        out, named = tmp_path / "f" / "sub" / "h.npz", "is a file, not a folder"
    else:
        (tmp_path / "h.npz").mkdir()
        out, named = tmp_path / "h.npz", "is a folder"
    code = main(["hypotheses", "--object", "box", "--n", "4", "--resolution", "16",
                 "--out", str(out)])  # fmt: skip
    err = _err_line(capsys)
    assert code == 2 and len(err) == 1 and named in err[0] and str(out) in err[0], err
    if where == "under a file":
        assert (tmp_path / "f").read_text() == "mine"  # the user's file as it was
    else:
        assert not any(out.iterdir())  # the folder as it was: empty


@pytest.mark.parametrize(
    "address, named",
    [("nonsense", "expected HOST:PORT"), ("127.0.0.1:0", "expected HOST:PORT"),
     ("ray://host", "expected HOST:PORT")],
)  # fmt: skip
def test_a_malformed_ray_address_is_one_line(address, named):
    from core.experiments.cluster import check_ray_address

    with pytest.raises(ConfigError, match=named):
        check_ray_address(address)


def test_a_ray_address_where_nothing_listens_fails_at_once(tmp_path, capsys):
    import socket

    from core.experiments.cluster import check_ray_address, ray_host_port

    with socket.socket() as s:  # a port that was free a moment ago, now closed
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(ConfigError, match=r"no Ray head answers there"):
        check_ray_address(f"127.0.0.1:{port}", timeout_s=2.0)
    assert ray_host_port("ray://[::1]:10001") == ("::1", 10001)
    assert ray_host_port("auto") is None and ray_host_port("local") is None
    with socket.socket() as s:  # something listening: no error (Ray may still refuse later)
        s.bind(("127.0.0.1", 0))
        s.listen()
        check_ray_address(f"127.0.0.1:{s.getsockname()[1]}", timeout_s=2.0)
    out = tmp_path / "sweep"
    code = main(["sweep", "--objects", "box", "--resolution", "16", "--n", "8", "--touches", "1",
                 "--no-plots", "--no-bounds", "--no-progress", "--ray", f"127.0.0.1:{port}",
                 "--out", str(out)])  # fmt: skip
    err = _err_line(capsys)
    assert code == 2 and len(err) == 1 and "no Ray head answers" in err[0], err


@pytest.mark.parametrize("out", ["", " ", ".", "..", "/", "sub/"])
def test_a_hypotheses_out_that_names_no_file_is_one_line(out, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code = main(["hypotheses", "--object", "box", "--n", "4", "--resolution", "16",
                 "--out", out])  # fmt: skip
    err = _err_line(capsys)
    assert code == 2 and len(err) == 1 and ("folder" in err[0] or "empty" in err[0]), err
    assert list(tmp_path.iterdir()) == []  # nothing written, no folder made


def test_a_hypotheses_file_named_as_written_without_npz_says_which_file_exists(
    tmp_path, capsys, monkeypatch
):
    # `hypotheses --out h.txt` writes h.txt.npz (and says so); `run --hypotheses h.txt` then
    # names the file that exists instead of only saying there is none
    monkeypatch.chdir(tmp_path)
    assert main(["hypotheses", "--object", "box", "--n", "4", "--resolution", "12",
                 "--out", "h.txt"]) == 0  # fmt: skip
    assert (tmp_path / "h.txt.npz").is_file() and not (tmp_path / "h.txt").exists()
    capsys.readouterr()
    code = main(["run", "--object", "box", "--hypotheses", "h.txt", "--touches", "1",
                 "--no-plots", "--out", "out"])  # fmt: skip
    err = _err_line(capsys)
    assert code == 2 and len(err) == 1 and err[0].endswith("did you mean h.txt.npz?"), err
    code = main(["run", "--object", "box", "--hypotheses", "none.npz", "--touches", "1",
                 "--no-plots", "--out", "out"])  # fmt: skip
    err = _err_line(capsys)
    assert code == 2 and len(err) == 1 and "did you mean" not in err[0], err
    assert not (tmp_path / "out").exists()


def test_a_cache_folder_that_is_a_file_is_one_line(tmp_path, capsys, monkeypatch):
    cache = tmp_path / "cache"
    cache.write_text("not a folder")
    monkeypatch.setenv("TACTILE_GLANCES_CACHE", str(cache))
    argv = ["run", "--object", "box", *SMALL, "--out", str(tmp_path / "out")]
    assert main(argv) == 2  # was a FileExistsError traceback
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        f"tactile-glances run: error: TACTILE_GLANCES_CACHE={cache}: is a file, expected a "
        "folder it can write (set TACTILE_GLANCES_CACHE to one)"
    ]
    assert cache.read_text() == "not a folder"


def test_a_cache_folder_with_a_tilde_or_relative_is_the_one_meant(tmp_path, monkeypatch):
    # "~/cache" in quotes made a folder named "~" here; a relative path moved with the cwd
    from core.io import cache_dir

    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("TACTILE_GLANCES_CACHE", "~/cache")
    assert cache_dir() == tmp_path / "home" / "cache" and cache_dir().is_dir()
    assert not (tmp_path / "~").exists()
    monkeypatch.setenv("TACTILE_GLANCES_CACHE", "rel")
    monkeypatch.chdir(tmp_path / "home")
    assert cache_dir() == tmp_path / "home" / "rel" and cache_dir().is_absolute()


def test_hypotheses_out_replaces_a_hypothesis_file_but_never_another_file(tmp_path, capsys):
    small = ["--n", "4", "--resolution", "12"]
    mine = tmp_path / "mine.npz"
    mine.write_text("the user's own data")
    np.savez(tmp_path / "arrays.npz", a=np.arange(3))
    for path in (mine, tmp_path / "arrays.npz"):
        before = path.read_bytes()
        assert main(["hypotheses", "--object", "box", *small, "--out", str(path)]) == 2
        assert _err_line(capsys) == [
            f"tactile-glances hypotheses: error: {path}: holds a file that is not a hypothesis "
            "file; not overwriting it: remove it or choose another --out"
        ]
        assert path.read_bytes() == before
    ours = tmp_path / "h.npz"  # a hypothesis file is replaced, as --help says
    assert main(["hypotheses", "--object", "box", *small, "--out", str(ours)]) == 0
    assert main(["hypotheses", "--object", "mug", *small, "--out", str(ours)]) == 0
    assert np.load(ours)["hypotheses"].shape[0] == 4


def test_hypotheses_whose_view_shows_another_object_are_refused(tmp_path, capsys):
    # the mug's hypotheses on the bundled can: the can's volume lies mostly inside the mug's
    # grid, so the grid check passed and the run measured the mug's prior against a can
    small = ["--n", "4", "--resolution", "16"]
    mug = tmp_path / "mug.npz"
    assert main(["hypotheses", "--object", "mug", *small, "--out", str(mug)]) == 0
    capsys.readouterr()
    run = ["run", "--hypotheses", str(mug), "--touches", "1", "--no-bounds", "--no-plots"]
    assert main([*run, "--object", "can", "--out", str(tmp_path / "can")]) == 2
    (err,) = _err_line(capsys)
    assert f"--hypotheses {mug}: its view does not show can where it stands" in err
    assert "hypotheses of another object, or another pose?" in err
    assert not (tmp_path / "can").exists()
    assert main([*run, "--object", "mug", "--quiet", "--out", str(tmp_path / "mug")]) == 0
    # a file without view masks says nothing about what was seen: not checked
    d = np.load(mug)
    bare = tmp_path / "bare.npz"
    np.savez(bare, hypotheses=d["hypotheses"], origin=d["origin"], pitch=d["pitch"])
    run[2] = str(bare)
    assert main([*run, "--object", "can", "--quiet", "--out", str(tmp_path / "bare")]) == 0


def test_a_mujoco_gl_that_mujoco_refuses_is_one_line_before_it_is_imported(tmp_path):
    import subprocess
    import sys

    from core.errors import ProbeError
    from sim.gl_setting import check_mujoco_gl, valid_mujoco_gl

    for ok in ("", "egl", " EGL ", "osmesa", "glfw", "off", "0"):
        check_mujoco_gl({"MUJOCO_GL": ok}, system="Linux")
    check_mujoco_gl({}, system="Linux")
    assert "cgl" in valid_mujoco_gl("Darwin") and "egl" not in valid_mujoco_gl("Darwin")
    with pytest.raises(ProbeError, match=r"MUJOCO_GL='elg' is not a value MuJoCo knows"):
        check_mujoco_gl({"MUJOCO_GL": "elg"}, system="Linux")
    # what `import mujoco` itself did with such a value: a RuntimeError traceback
    env = {**os.environ, "MUJOCO_GL": "elg"}
    code = ("from core.cli import main; raise SystemExit(main(['run', '--object', 'box', "
            f"'--touches', '1', '--no-bounds', '--no-plots', '--out', {str(tmp_path / 'o')!r}]))")  # fmt: skip
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert platform.system() != "Linux" or done.stderr.strip().splitlines() == [
        "tactile-glances run: error: MUJOCO_GL='elg' is not a value MuJoCo knows; expected one "
        "of glx, egl, osmesa, glfw or unset (egl renders offscreen without a display)"
    ]


def test_a_sweep_toml_path_may_start_with_a_tilde_and_a_refused_sweep_leaves_no_folder(
    tmp_path, monkeypatch, capsys
):
    # "~/meshes/box.stl" in a TOML was "no such mesh file" (no shell expands it), and a
    # sweep refused on its meshes left its out folder behind, holding only the TOML's copy
    import trimesh

    home = tmp_path / "home"
    (home / "meshes").mkdir(parents=True)
    trimesh.creation.box((0.06, 0.05, 0.08)).export(home / "meshes" / "box.stl")
    monkeypatch.setenv("HOME", str(home))
    monkeypatch.chdir(tmp_path)
    small = "touches = 1\nresolution = 12\nn = 4\nbounds = false\nplots = false\nworkers = 1\n"
    bad = tmp_path / "bad.toml"
    bad.write_text(f'meshes = ["~/meshes/box.stl", "~/meshes/none.stl"]\nout = "~/out"\n{small}')
    assert main(["sweep", "--config", str(bad), "--no-progress"]) == 2
    assert f"{home}/meshes/none.stl: no such mesh file" in capsys.readouterr().err
    assert not (home / "out").exists() and not (tmp_path / "~").exists()
    good = tmp_path / "good.toml"
    good.write_text(f'meshes = ["~/meshes/box.stl"]\nout = "~/out"\n{small}')
    assert main(["sweep", "--config", str(good), "--no-progress"]) == 0
    assert (home / "out" / "good.toml").read_bytes() == good.read_bytes()
    assert len(list((home / "out" / "runs").iterdir())) == 1


def test_a_full_disk_is_one_line(tmp_path, capsys, monkeypatch):
    import errno
    import os
    import warnings

    def full(fd: int) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)
    out = tmp_path / "out"
    with warnings.catch_warnings():  # cache entries not written are warnings
        warnings.simplefilter("ignore", UserWarning)
        code = main(["run", "--object", "box", *SMALL, "--out", str(out)])
    err = _err_line(capsys)
    assert code == 2 and len(err) == 1, err
    assert err[0].startswith(f"tactile-glances run: error: {out}/")
    assert err[0].endswith(": cannot write it (No space left on device)")
